//! `--records`: each trial's run record and the plant's truth at every
//! look, in the files a demo's run folder holds (`run_record.jsonl`,
//! `truth.jsonl`), so that a failure can be read without replaying it.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use robochop_rt::planner::run_record::{JsonLinesSink, RecordSink, RunEvent};

use super::ExperimentsArgs;
use super::probe::{Probe, Snapshot};
use crate::run_folder::TRUTH_FILE;

/// The run record's file name in a trial's folder (as in a demo's).
pub(super) const RECORD_FILE: &str = "run_record.jsonl";

/// Where `--records` keeps a suite's trials; without it, nothing is kept.
pub(super) struct TrialRecords {
    dir: Option<PathBuf>,
}

impl TrialRecords {
    /// `suite`'s records under the output folder `out`, with `--records`
    /// (`<suite>-records/`).
    pub(super) fn new(args: &ExperimentsArgs, out: &Path, suite: &str) -> Self {
        Self {
            dir: args.records.then(|| out.join(format!("{suite}-records"))),
        }
    }

    /// Keeps the trial `name`: its `events` and the truth `probe` took at
    /// each observation.
    pub(super) fn keep(&self, name: &str, events: &[RunEvent], probe: &Probe<'_>) -> Result<()> {
        self.dir
            .as_deref()
            .map_or(Ok(()), |dir| write(dir, name, events, &probe.snapshots))
    }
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
