//! An error and its causes as one line, for a binary's last word.
//!
//! Library errors often say their cause in their own message too
//! ("cannot read scene file X: No such file ..."), so printing the whole
//! chain repeats it. This prints each cause once: a cause whose text the
//! line already holds is left out.
//!
//! It also holds the exit-code rule every binary follows: 0 success, 2 for
//! input the user can fix (an option, a file, a goal: [`BadInput`] or an
//! error type the binary names), 1 for everything else.

use std::error::Error;
use std::string::{String, ToString};

/// Input the process cannot work with: a bad option, file or goal. The
/// binaries exit with code 2 when it is anywhere in an error's chain.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// The exit code for an error: 2 when [`BadInput`], or an error for which
/// `also_bad_input` says yes, is anywhere in the chain; 1 otherwise.
pub fn exit_code(
    error: &(dyn Error + 'static),
    also_bad_input: impl Fn(&(dyn Error + 'static)) -> bool,
) -> u8 {
    let mut next = Some(error);
    while let Some(e) = next {
        if e.is::<BadInput>() || also_bad_input(e) {
            return 2;
        }
        next = e.source();
    }
    1
}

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
    fn bad_input_anywhere_in_the_chain_is_exit_code_2() {
        #[derive(Debug, thiserror::Error)]
        #[error("loading")]
        struct Top(#[source] BadInput);
        let e = Top(BadInput("--seconds nan".into()));
        assert_eq!(exit_code(&e, |_| false), 2);
        let io = std::io::Error::other("disk full");
        assert_eq!(exit_code(&io, |_| false), 1);
        assert_eq!(exit_code(&io, |e| e.is::<std::io::Error>()), 2);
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
