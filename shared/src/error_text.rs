//! An error and its causes as one line, for a binary's last word.
//!
//! Library errors often say their cause in their own message too
//! ("cannot read scene file X: No such file ..."), so printing the whole
//! chain repeats it. This prints each cause once: a cause whose text the
//! line already holds is left out.

use std::error::Error;
use std::string::{String, ToString};

/// `error: cause: cause ...`, each text once.
pub fn chain_text(error: &(dyn Error + 'static)) -> String {
    let mut line = String::new();
    let mut next = Some(error);
    while let Some(e) = next {
        let text = e.to_string();
        if !line.contains(text.as_str()) {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
        next = e.source();
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot read scene file s.toml: {source}")]
    struct Outer {
        #[source]
        source: std::io::Error,
    }

    #[test]
    fn a_cause_already_said_is_not_repeated() {
        let e = Outer {
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        };
        assert_eq!(
            chain_text(&e),
            "cannot read scene file s.toml: no such file"
        );
    }

    #[test]
    fn a_new_cause_is_added() {
        #[derive(Debug, thiserror::Error)]
        #[error("loading the plant")]
        struct Top(#[source] Outer);
        let e = Top(Outer {
            source: std::io::Error::other("denied"),
        });
        assert_eq!(
            chain_text(&e),
            "loading the plant: cannot read scene file s.toml: denied"
        );
    }
}
