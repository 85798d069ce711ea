//! The foods the system knows, shared by vision, planner and plant.

use serde::{Deserialize, Serialize};

/// A kind of produce on the board.
///
/// Messages carry the class as its `u8` id (see [`FoodClass::id`]) so that a
/// corrupt byte in shared memory can never become an invalid enum value.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, Default,
)]
#[repr(u8)]
pub enum FoodClass {
    /// An apple or a piece of one.
    #[default]
    Apple = 0,
    /// A cucumber or a piece of one.
    Cucumber = 1,
    /// A carrot or a piece of one.
    Carrot = 2,
}

impl FoodClass {
    /// Every class, in class-id order.
    pub const ALL: [FoodClass; 3] = [FoodClass::Apple, FoodClass::Cucumber, FoodClass::Carrot];

    /// Lower-case name as used in prompts, scene files and model metadata.
    pub const fn name(self) -> &'static str {
        match self {
            FoodClass::Apple => "apple",
            FoodClass::Cucumber => "cucumber",
            FoodClass::Carrot => "carrot",
        }
    }

    /// Class id (index in [`FoodClass::ALL`]).
    pub const fn id(self) -> u8 {
        self as u8
    }

    /// Class for an id, if it is one.
    pub const fn from_id(id: u8) -> Option<FoodClass> {
        match id {
            0 => Some(FoodClass::Apple),
            1 => Some(FoodClass::Cucumber),
            2 => Some(FoodClass::Carrot),
            _ => None,
        }
    }

    /// Class for a name, case-insensitive, singular or plural.
    pub fn from_name(name: &str) -> Option<FoodClass> {
        let word = name.trim();
        FoodClass::ALL.into_iter().find(|c| {
            let n = c.name();
            // `get` rather than slicing: a multi-byte character at the cut
            // must not panic (names come from users).
            word.eq_ignore_ascii_case(n)
                || (word.len() == n.len() + 1
                    && word
                        .get(..n.len())
                        .is_some_and(|w| w.eq_ignore_ascii_case(n))
                    && word
                        .get(n.len()..)
                        .is_some_and(|s| s.eq_ignore_ascii_case("s")))
        })
    }
}

impl core::fmt::Display for FoodClass {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for c in FoodClass::ALL {
            assert_eq!(FoodClass::from_name(c.name()), Some(c));
            assert_eq!(FoodClass::from_id(c.id()), Some(c));
        }
        assert_eq!(FoodClass::from_name("Cucumbers"), Some(FoodClass::Cucumber));
        assert_eq!(FoodClass::from_name("banana"), None);
        assert_eq!(FoodClass::from_id(7), None);
        // Multi-byte characters where a plural 's' would be: no panic.
        assert_eq!(FoodClass::from_name("appl\u{e9}"), None);
        assert_eq!(FoodClass::from_name("apple\u{e9}"), None);
    }
}
