//! Which received messages are new: per stream, the newest sequence
//! published from the sender's current boot.
//!
//! The link is ordered (TCP), so anything at or below the newest sequence
//! is a duplicate or a replay and is dropped; a jump counts the skipped
//! numbers as lost. A new boot id means the sender restarted: its stream
//! starts again, and nothing of the old boot is expected any more.

/// What to do with a received message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Newer than anything published: publish it. `lost` sequence numbers
    /// were skipped since the last one published from this boot.
    New {
        /// Skipped sequence numbers.
        lost: u64,
    },
    /// At or below the newest published sequence of this boot: drop it.
    Duplicate,
}

/// The newest (boot id, sequence) published on one stream.
#[derive(Debug, Clone, Copy, Default)]
pub struct SequenceFilter {
    newest: Option<(u64, u64)>,
}

impl SequenceFilter {
    /// Judges a message without taking it in: call [`Self::accept`] once it
    /// has been validated and published, so a refused payload does not
    /// move the stream on.
    pub fn judge(&self, boot_id: u64, sequence: u64) -> Verdict {
        match self.newest {
            Some((boot, newest)) if boot == boot_id => {
                if sequence <= newest {
                    Verdict::Duplicate
                } else {
                    Verdict::New {
                        lost: sequence - newest - 1,
                    }
                }
            }
            // First message, or the sender restarted: nothing to compare.
            _ => Verdict::New { lost: 0 },
        }
    }

    /// Records `sequence` of `boot_id` as the newest published.
    pub fn accept(&mut self, boot_id: u64, sequence: u64) {
        self.newest = Some((boot_id, sequence));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table() {
        let mut f = SequenceFilter::default();
        // (boot, seq, verdict, accepted)
        let steps = [
            (7, 5, Verdict::New { lost: 0 }, true), // first: whatever it is
            (7, 6, Verdict::New { lost: 0 }, true), // next in line
            (7, 6, Verdict::Duplicate, false),      // the same again
            (7, 4, Verdict::Duplicate, false),      // older
            (7, 9, Verdict::New { lost: 2 }, true), // 7 and 8 never came
            (8, 1, Verdict::New { lost: 0 }, true), // the sender restarted
            (8, 2, Verdict::New { lost: 0 }, false), // judged, refused later
            (8, 2, Verdict::New { lost: 0 }, true), // so it is still new
        ];
        for (boot, seq, verdict, accepted) in steps {
            assert_eq!(f.judge(boot, seq), verdict, "boot {boot} seq {seq}");
            if accepted {
                f.accept(boot, seq);
            }
        }
    }
}
