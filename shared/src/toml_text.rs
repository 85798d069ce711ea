//! Where in a TOML file a problem is, for one-line error messages: every
//! loader (cell, controller, chop loop, vision) names the file, the line
//! and the field the same way.

use std::format;
use std::string::{String, ToString};

/// The 1-based line holding byte `offset` of `text`.
pub fn line_at(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The 1-based line where the dotted `field` (`table.key`,
/// `table.sub.key[i]`) is written, if it is.
pub fn line_of(text: &str, field: &str) -> Option<usize> {
    let field = field.split('[').next().unwrap_or(field);
    let (table, key) = field.rsplit_once('.').unwrap_or(("", field));
    let mut current = String::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some(header) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            current = header.trim().to_string();
            continue;
        }
        let Some((k, _)) = line.split_once('=') else {
            continue;
        };
        let k = k.trim();
        let full = if current.is_empty() {
            k.to_string()
        } else {
            format!("{current}.{k}")
        };
        if full == field || (current == table && k == key) {
            return Some(i + 1);
        }
    }
    None
}

/// toml's parse error as one line: `line N: what` (toml's own message
/// spans several lines with a drawing of the spot).
pub fn parse_error(text: &str, error: &toml::de::Error) -> String {
    let what = error.message().trim().replace('\n', " ");
    match error.span() {
        Some(span) => format!("line {}: {what}", line_at(text, span.start)),
        None => what,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_and_errors_are_found_by_line() {
        let text = "a = 1\n[gains]\nk = 2\n[gains.sub]\nv = [1, 2]\n";
        assert_eq!(line_of(text, "a"), Some(1));
        assert_eq!(line_of(text, "gains.k"), Some(3));
        assert_eq!(line_of(text, "gains.sub.v[1]"), Some(5));
        assert_eq!(line_of(text, "gains.missing"), None);
        let bad = "a = 1\nb = \n";
        let e = toml::from_str::<toml::Table>(bad).expect_err("bad TOML");
        let line = parse_error(bad, &e);
        assert!(line.starts_with("line 2: "), "{line}");
        assert!(!line.contains('\n'), "{line}");
    }
}
