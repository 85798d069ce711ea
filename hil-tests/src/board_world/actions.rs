//! What a step's blade pass decided must happen to the pieces, applied
//! after the pass in a fixed order: stuck groups freed, then rolls and
//! slips, then splits (highest index first, so the lower stay valid).

use super::cutting::Displacement;
use super::{BladeContact, BoardWorld, SETTLE_STEPS};

/// One thing the pass decided must happen to a piece or a group.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Action {
    /// Cut piece `index` along a local line.
    Split {
        index: usize,
        point_local: [f64; 2],
        angle_local: f64,
    },
    /// Roll piece `index` out from under the blade.
    Displace {
        index: usize,
        displacement: Displacement,
    },
    /// Slip piece `index` along a wall.
    Slip {
        index: usize,
        displacement: Displacement,
    },
    /// Free a stuck group; `exclude_touching` keeps the blade out of the
    /// contacts of its pieces until it leaves them.
    Separate { group: u32, exclude_touching: bool },
}

impl BoardWorld {
    /// Apply the pass's actions (see the module docs for the order).
    pub(super) fn apply_actions(&mut self, actions: Vec<Action>, out: &mut BladeContact) {
        if actions.is_empty() {
            return;
        }
        self.settle_steps = SETTLE_STEPS;
        let mut separated: Vec<u32> = Vec::new();
        for a in &actions {
            if let Action::Separate {
                group,
                exclude_touching,
            } = *a
                && !separated.contains(&group)
            {
                separated.push(group);
                self.separate_group(group, exclude_touching, out);
            }
        }
        for a in &actions {
            match *a {
                Action::Displace {
                    index,
                    displacement,
                } => self.displace(index, displacement, true, out),
                Action::Slip {
                    index,
                    displacement,
                } => self.displace(index, displacement, false, out),
                _ => {}
            }
        }
        let mut splits: Vec<(usize, [f64; 2], f64)> = actions
            .iter()
            .filter_map(|a| match *a {
                Action::Split {
                    index,
                    point_local,
                    angle_local,
                } => Some((index, point_local, angle_local)),
                _ => None,
            })
            .collect();
        // Highest index first, so that inserting children keeps the lower indices valid.
        splits.sort_by_key(|s| core::cmp::Reverse(s.0));
        let mut events = Vec::new();
        for (index, p, a) in splits {
            if let Some(ev) = self.split(index, p, a) {
                events.push(ev);
            }
        }
        events.reverse();
        out.cuts.extend(events);
    }
}
