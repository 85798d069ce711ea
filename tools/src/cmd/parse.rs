//! `robochop parse TEXT`: show how a one-line goal is understood.
//!
//! Prints `{"goals": [{"food": "apple", "pieces": 4, "style": "even"}]}` as
//! one JSON document on the last line of stdout (a readable summary goes to
//! stderr). A goal that cannot be understood is bad input: the message goes
//! to stderr and the exit code is 2.

use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use robochop_rt::planner::goals::{Goal, parse_goals};
use serde::Serialize;

use crate::output::{BadInput, print_json};

/// Arguments of `robochop parse`.
#[derive(Debug, Args)]
pub struct ParseArgs {
    /// The goal, e.g. `cut the apple into 4 even slices`. Several words are
    /// joined with spaces, so quoting is optional.
    // Not `required`: an empty goal gets the parser's own message (what to
    // say) rather than clap's generic one; both exit 2.
    #[arg(
        value_name = "TEXT",
        trailing_var_arg = true,
        allow_hyphen_values = true
    )]
    text: Vec<String>,
}

/// The JSON printed on success.
#[derive(Debug, Serialize)]
struct Parsed {
    goals: Vec<Goal>,
}

/// Run `robochop parse`.
pub fn run(args: &ParseArgs) -> Result<ExitCode> {
    let text = args.text.join(" ");
    let goals = parse_goals(&text).map_err(|e| BadInput(e.to_string()))?;
    for g in &goals {
        eprintln!("{}: {} pieces, {}", g.food, g.pieces, g.style.name());
    }
    print_json(&Parsed { goals })?;
    Ok(ExitCode::SUCCESS)
}
