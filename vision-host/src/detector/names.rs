//! Class names from an Ultralytics export's `names` metadata.
//!
//! The value is a Python literal written by `str(dict)`, e.g.
//! `{0: 'apple', 1: "farmer's carrot", 2: 'a, b'}`; older exports write a
//! list (`['apple', 'cucumber']`). Python picks the quote per string (double
//! quotes when the name holds a single quote) and escapes with backslashes,
//! so splitting on commas or colons breaks on real names: this is a small
//! recursive-descent parser of exactly that subset of Python literals.

use std::collections::BTreeMap;

/// Why a `names` value could not be parsed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("cannot parse `names` metadata at character {position}: {message}")]
pub struct NamesError {
    /// 0-based character offset of the problem.
    pub position: usize,
    /// What was expected or found.
    pub message: String,
}

/// Class names by id.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ClassNames {
    names: BTreeMap<u32, String>,
}

impl ClassNames {
    /// Parses a `names` value (a Python dict `{int: str}` or list of `str`).
    pub fn parse(text: &str) -> Result<ClassNames, NamesError> {
        let mut p = Parser {
            chars: text.chars().collect(),
            pos: 0,
        };
        let names = p.value()?;
        p.skip_ws();
        if p.pos != p.chars.len() {
            return Err(p.error("unexpected text after the closing bracket"));
        }
        Ok(ClassNames { names })
    }

    /// Names from a list, ids 0, 1, ...
    pub fn from_list<S: AsRef<str>>(names: &[S]) -> ClassNames {
        ClassNames {
            names: names
                .iter()
                .enumerate()
                .map(|(i, n)| (i as u32, n.as_ref().to_string()))
                .collect(),
        }
    }

    /// The name of class `id`, if the model has one.
    pub fn get(&self, id: u32) -> Option<&str> {
        self.names.get(&id).map(String::as_str)
    }

    /// The name of class `id`, or `class{id}` when the model names none.
    pub fn name_or_id(&self, id: u32) -> String {
        self.get(id)
            .map_or_else(|| format!("class{id}"), ToString::to_string)
    }

    /// Number of named classes.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// True when no class is named.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// (id, name) pairs in id order.
    pub fn iter(&self) -> impl Iterator<Item = (u32, &str)> {
        self.names.iter().map(|(k, v)| (*k, v.as_str()))
    }

    /// The id of a name (exact match), if any.
    pub fn id_of(&self, name: &str) -> Option<u32> {
        self.names.iter().find(|(_, v)| *v == name).map(|(k, _)| *k)
    }
}

struct Parser {
    chars: Vec<char>,
    pos: usize,
}

impl Parser {
    fn error(&self, message: &str) -> NamesError {
        NamesError {
            position: self.pos,
            message: message.to_string(),
        }
    }

    fn peek(&self) -> Option<char> {
        self.chars.get(self.pos).copied()
    }

    fn skip_ws(&mut self) {
        while self.peek().is_some_and(char::is_whitespace) {
            self.pos += 1;
        }
    }

    fn expect(&mut self, c: char) -> Result<(), NamesError> {
        self.skip_ws();
        if self.peek() == Some(c) {
            self.pos += 1;
            Ok(())
        } else {
            Err(self.error(&format!("expected `{c}`")))
        }
    }

    /// `{k: v, ...}` or `[v, ...]`.
    fn value(&mut self) -> Result<BTreeMap<u32, String>, NamesError> {
        self.skip_ws();
        match self.peek() {
            Some('{') => self.dict(),
            Some('[') => self.list(),
            _ => Err(self.error("expected `{` or `[`")),
        }
    }

    fn dict(&mut self) -> Result<BTreeMap<u32, String>, NamesError> {
        self.expect('{')?;
        let mut out = BTreeMap::new();
        loop {
            self.skip_ws();
            if self.peek() == Some('}') {
                self.pos += 1;
                return Ok(out);
            }
            let at = self.pos;
            let key = self.integer()?;
            self.expect(':')?;
            let name = self.string()?;
            if out.insert(key, name).is_some() {
                return Err(NamesError {
                    position: at,
                    message: format!("class id {key} appears twice"),
                });
            }
            self.skip_ws();
            match self.peek() {
                Some(',') => self.pos += 1,
                Some('}') => {}
                _ => return Err(self.error("expected `,` or `}`")),
            }
        }
    }

    fn list(&mut self) -> Result<BTreeMap<u32, String>, NamesError> {
        self.expect('[')?;
        let mut out = BTreeMap::new();
        loop {
            self.skip_ws();
            if self.peek() == Some(']') {
                self.pos += 1;
                return Ok(out);
            }
            let name = self.string()?;
            out.insert(out.len() as u32, name);
            self.skip_ws();
            match self.peek() {
                Some(',') => self.pos += 1,
                Some(']') => {}
                _ => return Err(self.error("expected `,` or `]`")),
            }
        }
    }

    /// A non-negative decimal integer that fits a `u32`.
    fn integer(&mut self) -> Result<u32, NamesError> {
        self.skip_ws();
        let start = self.pos;
        while self.peek().is_some_and(|c| c.is_ascii_digit()) {
            self.pos += 1;
        }
        if start == self.pos {
            return Err(self.error("expected a class id (an integer)"));
        }
        let digits: String = self.chars[start..self.pos].iter().collect();
        digits.parse().map_err(|_| NamesError {
            position: start,
            message: format!("class id {digits} is too large"),
        })
    }

    /// A Python string literal in single or double quotes, with Python's
    /// backslash escapes; adjacent literals concatenate as in Python.
    fn string(&mut self) -> Result<String, NamesError> {
        self.skip_ws();
        let mut out = self.one_string()?;
        loop {
            let save = self.pos;
            self.skip_ws();
            if matches!(self.peek(), Some('\'' | '"')) {
                out.push_str(&self.one_string()?);
            } else {
                self.pos = save;
                return Ok(out);
            }
        }
    }

    fn one_string(&mut self) -> Result<String, NamesError> {
        let quote = match self.peek() {
            Some(q @ ('\'' | '"')) => q,
            _ => return Err(self.error("expected a quoted class name")),
        };
        let start = self.pos;
        self.pos += 1;
        let mut out = String::new();
        loop {
            let Some(c) = self.peek() else {
                return Err(NamesError {
                    position: start,
                    message: "unterminated string".to_string(),
                });
            };
            self.pos += 1;
            if c == quote {
                return Ok(out);
            }
            if c != '\\' {
                out.push(c);
                continue;
            }
            let Some(e) = self.peek() else {
                return Err(self.error("a backslash ends the text"));
            };
            self.pos += 1;
            match e {
                '\\' => out.push('\\'),
                '\'' => out.push('\''),
                '"' => out.push('"'),
                'n' => out.push('\n'),
                't' => out.push('\t'),
                'r' => out.push('\r'),
                '0' => out.push('\0'),
                'x' => out.push(self.hex_escape(2)?),
                'u' => out.push(self.hex_escape(4)?),
                'U' => out.push(self.hex_escape(8)?),
                // Python keeps unknown escapes as written.
                other => {
                    out.push('\\');
                    out.push(other);
                }
            }
        }
    }

    fn hex_escape(&mut self, digits: usize) -> Result<char, NamesError> {
        let start = self.pos;
        let end = start + digits;
        if end > self.chars.len() {
            return Err(self.error("truncated hex escape"));
        }
        let hex: String = self.chars[start..end].iter().collect();
        let code = u32::from_str_radix(&hex, 16).map_err(|_| NamesError {
            position: start,
            message: format!("`{hex}` is not a hex escape"),
        })?;
        self.pos = end;
        char::from_u32(code).ok_or_else(|| NamesError {
            position: start,
            message: format!("U+{code:X} is not a character"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ultralytics_dict() {
        let n = ClassNames::parse("{0: 'apple', 1: 'cucumber', 2: 'carrot'}").expect("parses");
        assert_eq!(n.len(), 3);
        assert_eq!(n.get(0), Some("apple"));
        assert_eq!(n.get(2), Some("carrot"));
        assert_eq!(n.get(3), None);
        assert_eq!(n.name_or_id(7), "class7");
        assert_eq!(n.id_of("cucumber"), Some(1));
    }

    #[test]
    fn commas_colons_and_quotes_inside_names() {
        let text = r#"{0: 'a, b', 1: "farmer's carrot", 2: 'say "hi": now', 3: 'back\\slash', 4: 'it\'s'}"#;
        let n = ClassNames::parse(text).expect("parses");
        assert_eq!(n.get(0), Some("a, b"));
        assert_eq!(n.get(1), Some("farmer's carrot"));
        assert_eq!(n.get(2), Some("say \"hi\": now"));
        assert_eq!(n.get(3), Some("back\\slash"));
        assert_eq!(n.get(4), Some("it's"));
    }

    #[test]
    fn escapes_unicode_and_layout() {
        let n =
            ClassNames::parse("{\n  10: 'caf\\xe9',\n  2 : 'pom\\u00e8' 'me',\n}").expect("parses");
        assert_eq!(n.get(10), Some("café"));
        assert_eq!(n.get(2), Some("pomème"));
        assert_eq!(n.iter().map(|(k, _)| k).collect::<Vec<_>>(), vec![2, 10]);
        let n = ClassNames::parse("{0: 'épée'}").expect("parses");
        assert_eq!(n.get(0), Some("épée"));
        assert!(ClassNames::parse("{}").expect("empty").is_empty());
    }

    #[test]
    fn lists() {
        let n = ClassNames::parse("['apple', \"cu,cumber\"]").expect("parses");
        assert_eq!(n.get(1), Some("cu,cumber"));
        assert_eq!(ClassNames::from_list(&["x", "y"]).get(1), Some("y"));
    }

    #[test]
    fn errors_say_where() {
        for bad in [
            "",
            "{0: 'apple'",
            "{0: apple}",
            "{'a': 'apple'}",
            "{0: 'apple' 1: 'b'}",
            "{0: 'a', 0: 'b'}",
            "{0: 'unterminated}",
            "{99999999999: 'x'}",
            "{0: 'a'} trailing",
            "{0: '\\xZZ'}",
        ] {
            let e = ClassNames::parse(bad).expect_err(bad);
            assert!(e.position <= bad.chars().count(), "{bad}: {e}");
        }
        let e = ClassNames::parse("{0: 'a', 0: 'b'}").expect_err("dup");
        assert!(e.message.contains("twice"), "{e}");
    }
}
