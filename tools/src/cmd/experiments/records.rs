//! `--records`: each trial's run record and the plant's truth at every
//! look, in the files a demo's run folder holds (`run_record.jsonl`,
//! `truth.jsonl`), so that a failure can be read without replaying it.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::Path;

use anyhow::{Context, Result};
use robochop_rt::planner::run_record::{JsonLinesSink, RecordSink, RunEvent};

use super::probe::Snapshot;
use crate::run_folder::TRUTH_FILE;

/// The run record's file name in a trial's folder (as in a demo's).
pub(super) const RECORD_FILE: &str = "run_record.jsonl";

/// With `--records` (`dir` set), writes one trial's `events` and
/// `snapshots` (the truth at each observation, by frame sequence) into
/// `dir/name/`; without, nothing.
pub(super) fn keep(
    dir: Option<&Path>,
    name: &str,
    events: &[RunEvent],
    snapshots: &BTreeMap<u64, Snapshot>,
) -> Result<()> {
    dir.map_or(Ok(()), |dir| write(dir, name, events, snapshots))
}

/// Writes one trial's `events` and `snapshots` into `dir/name/`.
fn write(
    dir: &Path,
    name: &str,
    events: &[RunEvent],
    snapshots: &BTreeMap<u64, Snapshot>,
) -> Result<()> {
    let trial_dir = dir.join(name);
    std::fs::create_dir_all(&trial_dir)
        .with_context(|| format!("creating {}", trial_dir.display()))?;
    let record_path = trial_dir.join(RECORD_FILE);
    let file = File::create(&record_path)
        .with_context(|| format!("creating {}", record_path.display()))?;
    let mut sink = JsonLinesSink::new(BufWriter::new(file));
    for event in events {
        sink.record(event)
            .with_context(|| format!("writing {}", record_path.display()))?;
    }
    let truth_path = trial_dir.join(TRUTH_FILE);
    let file =
        File::create(&truth_path).with_context(|| format!("creating {}", truth_path.display()))?;
    let mut truth = BufWriter::new(file);
    // Numbered as a demo numbers its observations: from 1, in order.
    for (k, snapshot) in snapshots.values().enumerate() {
        let line = serde_json::json!({ "observation": k + 1, "truth": snapshot.truth });
        writeln!(truth, "{line}").with_context(|| format!("writing {}", truth_path.display()))?;
    }
    truth
        .flush()
        .with_context(|| format!("writing {}", truth_path.display()))
}
