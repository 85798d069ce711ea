//! Goals from text: "cut the apple into 4 even slices and the cucumbers into
//! 6 long pieces" becomes one [`Goal`] per food.
//!
//! The parser is deliberately strict: every word must be one it knows
//! (a food, a number, a fraction, a style or a harmless filler such as
//! "cut", "the", "into", "pieces"). A robot with a knife should refuse a
//! goal it half understood ("cut the apple but not the carrot") rather than
//! act on the half it did.
//!
//! # How phrases are read
//!
//! - The text is split into parts at commas, semicolons and "and"; each part
//!   names one food (apple(s), cucumber(s), carrot(s)).
//! - [`Goal::pieces`] is the number of pieces of that food wanted on the
//!   board when the task is done, over all items of that food.
//! - A number (digits, one..twenty, or "a"/"an") directly followed by the
//!   food is how many of that food there are: "two apples", "an apple".
//!   Any other number is a piece count: "into 4", "4 slices of apple".
//! - A bare piece count is the total: "two apples into 4 pieces" is 4
//!   pieces in all (each apple halved), "the cucumbers into 6" is 6. With
//!   "each" it is per item: "two apples into 4 pieces each" is 8.
//! - Fractions are per item: "halve", "in half", "halves" = 2, "thirds" = 3,
//!   "quarters" = 4, "eighths" = 8, multiplied by the number of items:
//!   "slice two apples into quarters" is 8 apple pieces. A fraction (or
//!   "each") on a plural food without a number ("the apples in half") is an
//!   error, because the total cannot be known.
//! - A part that names a food but no target takes the target of the next
//!   part: "cut the apple and the carrot in half" halves both. A target is
//!   never carried backwards to an earlier part ("halve the carrot and the
//!   apple" is an error for the apple).
//! - Styles: [`CutStyle::Even`] (the default; "even", "evenly", "slices",
//!   "rounds", "coins") or [`CutStyle::Long`] ("long", "lengthwise",
//!   "strips", "sticks"). The verb "slice" is not a style, so "slice the
//!   cucumber into strips" is long.
//! - The same food named twice must ask for the same target; two different
//!   ones (or one "apple into 4" and one "apple into 6") are an error rather
//!   than a guess at which one was meant.

use robochop_shared::food::FoodClass;
use serde::{Deserialize, Serialize};

/// The most pieces a goal may ask of one food. Beyond this the pieces are
/// too small to detect and cut reliably (and a typo like "40" for "4" is
/// more likely than a real wish).
pub const MAX_PIECES: u32 = 64;

/// How the pieces should be cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CutStyle {
    /// Cuts across the longest diameter: slices, rounds, coins.
    #[default]
    Even,
    /// Cuts along the longest diameter: strips, sticks.
    Long,
}

impl CutStyle {
    /// Lower-case name, as in the JSON.
    pub const fn name(self) -> &'static str {
        match self {
            CutStyle::Even => "even",
            CutStyle::Long => "long",
        }
    }
}

/// What is wanted of one food when the task is done.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Goal {
    /// The food.
    #[serde(with = "food_name")]
    pub food: FoodClass,
    /// Pieces of that food wanted on the board in all (1..=[`MAX_PIECES`]).
    pub pieces: u32,
    /// How to cut.
    pub style: CutStyle,
}

/// `FoodClass` serialises as its variant name ("Apple"); goals use the
/// lower-case prompt name ("apple") so the JSON reads like the prompt.
pub(crate) mod food_name {
    use robochop_shared::food::FoodClass;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(food: &FoodClass, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(food.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<FoodClass, D::Error> {
        let name = String::deserialize(d)?;
        FoodClass::from_name(&name)
            .ok_or_else(|| serde::de::Error::custom(format!("unknown food '{name}'")))
    }
}

/// The foods, for messages.
const FOODS: &str = "apple, cucumber, carrot";

/// Everything the parser accepts, for messages.
const ACCEPTED: &str = "foods (apple, cucumber, carrot, singular or plural), \
numbers (digits, one to twenty, a/an), fractions (halve, in half, halves, thirds, \
quarters, eighths), even styles (even, evenly, slices, rounds, coins), long styles \
(long, lengthwise, strips, sticks), 'each', and words such as cut, slice, chop, the, \
into, in, pieces, of; join foods with 'and' or commas";

/// A goal text that could not be understood. Each message says what was
/// not understood and what is accepted.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GoalError {
    /// Nothing (or only separators) was given.
    #[error("the goal is empty; say what to cut, e.g. 'cut the apple into 4 even slices'")]
    Empty,
    /// A word that should be a food is not one of the known foods.
    #[error("'{word}' is not a food I know; accepted: {FOODS}")]
    UnknownFood {
        /// The word taken for a food.
        word: String,
    },
    /// A word the parser does not know, in a part that names a food.
    #[error("did not understand '{word}' in '{part}'; accepted: {ACCEPTED}")]
    UnknownWord {
        /// The word.
        word: String,
        /// The part of the goal it is in.
        part: String,
    },
    /// A part of the goal names no food.
    #[error("no food named in '{part}'; accepted: {FOODS}")]
    NoFood {
        /// The part of the goal.
        part: String,
    },
    /// Two foods in one part, not joined by "and" or a comma.
    #[error("'{first}' and '{second}' in one part '{part}'; join foods with 'and' or a comma")]
    TwoFoods {
        /// The first food word.
        first: String,
        /// The second food word.
        second: String,
        /// The part of the goal.
        part: String,
    },
    /// A food without a number of pieces.
    #[error(
        "no number of pieces for {food} in '{part}'; say e.g. 'into 4', 'in half' or 'into quarters'"
    )]
    NoNumber {
        /// The food.
        food: FoodClass,
        /// The part of the goal.
        part: String,
    },
    /// A per-item target on a plural food whose count is not given.
    #[error(
        "how many {food}s? '{part}' asks for pieces per {food} but does not say how many; \
         say e.g. 'two {food}s in half', or a total such as 'the {food}s into 4 pieces'"
    )]
    HowMany {
        /// The food.
        food: FoodClass,
        /// The part of the goal.
        part: String,
    },
    /// Both an even and a long style for one food.
    #[error(
        "{food} is asked to be cut both even ('{even}') and long ('{long}') in '{part}'; \
         pick one: even (even, evenly, slices, rounds, coins) or long (long, lengthwise, strips, sticks)"
    )]
    TwoStyles {
        /// The food.
        food: FoodClass,
        /// The word that asked for even.
        even: String,
        /// The word that asked for long.
        long: String,
        /// The part of the goal.
        part: String,
    },
    /// Two different targets for one food (in one part or in two).
    #[error("{food} is asked for twice with different targets: {first} and {second}; give one")]
    ConflictingTargets {
        /// The food.
        food: FoodClass,
        /// The first target, e.g. "4 even".
        first: String,
        /// The second target.
        second: String,
    },
    /// A piece count of 0 or above [`MAX_PIECES`].
    #[error("{pieces} pieces of {food} is out of range; accepted: 1 to {MAX_PIECES}")]
    PieceCount {
        /// The food.
        food: FoodClass,
        /// The count asked for (saturated at `u64::MAX`).
        pieces: u64,
    },
}

/// Parse a one-line goal into one [`Goal`] per food, in the order the foods
/// are first named. See the [module documentation](self) for how phrases
/// are read; notably, "slice two apples into quarters" is 8 apple pieces
/// (fractions are per item, [`Goal::pieces`] is the total on the board).
pub fn parse_goals(text: &str) -> Result<Vec<Goal>, GoalError> {
    let parts = split_parts(text);
    if parts.is_empty() {
        return Err(GoalError::Empty);
    }
    let parsed = parts
        .iter()
        .map(|p| parse_part(p))
        .collect::<Result<Vec<_>, _>>()?;

    // Resolve from the end so that a food-only part takes the target of the
    // next part ("the apple and the carrot in half").
    let mut resolved = Vec::with_capacity(parsed.len());
    let mut next_target: Option<Target> = None;
    for part in parsed.iter().rev() {
        let target = match (&part.target, &next_target) {
            (Some(t), _) => t.clone(),
            (None, Some(shared)) => shared.clone(),
            (None, None) => {
                return Err(GoalError::NoNumber {
                    food: part.food,
                    part: part.text.clone(),
                });
            }
        };
        if part.target.is_some() {
            next_target = Some(target.clone());
        }
        // A part's own style wins over a shared one ("the apple evenly and
        // the cucumber into 6 strips").
        let style = part.style.or(target.style).unwrap_or_default();
        let pieces = part.total(&target)?;
        resolved.push(Goal {
            food: part.food,
            pieces,
            style,
        });
    }
    resolved.reverse();

    let mut goals: Vec<Goal> = Vec::with_capacity(resolved.len());
    for g in resolved {
        match goals.iter().find(|o| o.food == g.food) {
            None => goals.push(g),
            Some(o) if *o == g => {}
            Some(o) => {
                return Err(GoalError::ConflictingTargets {
                    food: g.food,
                    first: format!("{} {}", o.pieces, o.style.name()),
                    second: format!("{} {}", g.pieces, g.style.name()),
                });
            }
        }
    }
    Ok(goals)
}

/// Split into parts at ',', ';' and "and"; each part is its lower-case
/// words. Words are runs of alphanumeric characters (and apostrophes);
/// everything else (spaces, '.', '-', '!') only separates words.
fn split_parts(text: &str) -> Vec<Vec<String>> {
    let mut parts = Vec::new();
    let mut part: Vec<String> = Vec::new();
    let mut word = String::new();
    for c in text.chars() {
        if c.is_alphanumeric() || c == '\'' {
            word.push(c);
        } else {
            flush_word(&mut word, &mut part, &mut parts);
            if c == ',' || c == ';' {
                end_part(&mut part, &mut parts);
            }
        }
    }
    flush_word(&mut word, &mut part, &mut parts);
    end_part(&mut part, &mut parts);
    parts
}

/// End the current word; "and" ends the part instead of joining it.
fn flush_word(word: &mut String, part: &mut Vec<String>, parts: &mut Vec<Vec<String>>) {
    if word.is_empty() {
        return;
    }
    let w = std::mem::take(word).to_lowercase();
    if w == "and" {
        end_part(part, parts);
    } else {
        part.push(w);
    }
}

fn end_part(part: &mut Vec<String>, parts: &mut Vec<Vec<String>>) {
    if !part.is_empty() {
        parts.push(std::mem::take(part));
    }
}

/// What a part asks for, apart from the food and how many there are.
#[derive(Debug, Clone, Default)]
struct Target {
    /// A bare piece count ("into 4"), saturated.
    count: Option<u64>,
    /// Pieces per item from a fraction ("quarters" = 4).
    fraction: Option<u64>,
    /// "each": the bare count is per item.
    each: bool,
    /// The style, if one was named.
    style: Option<CutStyle>,
}

/// One part of the goal, parsed.
#[derive(Debug)]
struct Part {
    text: String,
    food: FoodClass,
    plural: bool,
    /// How many of the food ("two apples").
    quantity: Option<u64>,
    /// The part's own target, if it names a count or fraction.
    target: Option<Target>,
    /// The part's own style.
    style: Option<CutStyle>,
}

impl Part {
    /// Total pieces of the food on the board for `target`, checked.
    fn total(&self, target: &Target) -> Result<u32, GoalError> {
        let per_item = target.fraction.is_some() || (target.each && target.count.is_some());
        if per_item && self.plural && self.quantity.is_none() {
            return Err(GoalError::HowMany {
                food: self.food,
                part: self.text.clone(),
            });
        }
        let items = self.quantity.unwrap_or(1);
        let from_fraction = target.fraction.map(|f| f.saturating_mul(items));
        let from_count = target.count.map(|c| {
            if target.each {
                c.saturating_mul(items)
            } else {
                c
            }
        });
        let total = match (from_fraction, from_count) {
            (Some(a), Some(b)) if a != b => {
                let style = self.style.or(target.style).unwrap_or_default().name();
                return Err(GoalError::ConflictingTargets {
                    food: self.food,
                    first: format!("{a} {style}"),
                    second: format!("{b} {style}"),
                });
            }
            (Some(a), _) | (None, Some(a)) => a,
            // Only parts with a count or fraction carry a target.
            (None, None) => {
                return Err(GoalError::NoNumber {
                    food: self.food,
                    part: self.text.clone(),
                });
            }
        };
        match u32::try_from(total) {
            Ok(p) if (1..=MAX_PIECES).contains(&p) => Ok(p),
            _ => Err(GoalError::PieceCount {
                food: self.food,
                pieces: total,
            }),
        }
    }
}

/// Words that carry no meaning for the goal but are fine to say.
const FILLER: &[&str] = &[
    "cut", "cuts", "chop", "chopped", "slice", "sliced", "please", "the", "into", "in", "to", "of",
    "piece", "pieces", "it", "them", "then", "also", "up", "on", "board", "i", "want", "would",
    "like", "make", "can", "you", "with", "all", "both", "equal", "my", "me", "for",
];

/// A number word or digits, saturated at `u64::MAX`.
fn number(word: &str) -> Option<u64> {
    if !word.is_empty() && word.bytes().all(|b| b.is_ascii_digit()) {
        // Saturate rather than fail so "99999999999999999999" reports as a
        // piece count out of range, not as an unknown word.
        return Some(word.parse().unwrap_or(u64::MAX));
    }
    const WORDS: [&str; 21] = [
        "zero",
        "one",
        "two",
        "three",
        "four",
        "five",
        "six",
        "seven",
        "eight",
        "nine",
        "ten",
        "eleven",
        "twelve",
        "thirteen",
        "fourteen",
        "fifteen",
        "sixteen",
        "seventeen",
        "eighteen",
        "nineteen",
        "twenty",
    ];
    WORDS.iter().position(|w| *w == word).map(|n| n as u64)
}

/// Pieces per item for a fraction word.
fn fraction(word: &str) -> Option<u64> {
    match word {
        "halve" | "halved" | "half" | "halves" => Some(2),
        "third" | "thirds" => Some(3),
        "quarter" | "quarters" | "quartered" | "fourths" => Some(4),
        "eighth" | "eighths" => Some(8),
        _ => None,
    }
}

fn style(word: &str) -> Option<CutStyle> {
    match word {
        "even" | "evenly" | "slices" | "rounds" | "coins" => Some(CutStyle::Even),
        "long" | "lengthwise" | "lengthways" | "strips" | "sticks" => Some(CutStyle::Long),
        _ => None,
    }
}

/// A known food for a word. `from_name` slices by byte length, so only
/// ASCII words are passed to it (a multi-byte word could split a char).
fn food(word: &str) -> Option<FoodClass> {
    if word.is_ascii() {
        FoodClass::from_name(word)
    } else {
        None
    }
}

fn parse_part(words: &[String]) -> Result<Part, GoalError> {
    let text = words.join(" ");
    let mut food_at: Option<(usize, FoodClass)> = None;
    let mut unknown: Option<&str> = None;
    for (i, w) in words.iter().enumerate() {
        if let Some(f) = food(w) {
            if let Some((j, _)) = food_at {
                return Err(GoalError::TwoFoods {
                    first: words[j].clone(),
                    second: w.clone(),
                    part: text,
                });
            }
            food_at = Some((i, f));
        } else if unknown.is_none() && !known(w) {
            unknown = Some(w);
        }
    }
    let Some((food_i, food)) = food_at else {
        // An unknown word in a part with no food is most likely the food
        // ("cut the banana into 4").
        return Err(match unknown {
            Some(w) => GoalError::UnknownFood {
                word: w.to_string(),
            },
            None => GoalError::NoFood { part: text },
        });
    };
    if let Some(w) = unknown {
        return Err(GoalError::UnknownWord {
            word: w.to_string(),
            part: text,
        });
    }

    let mut quantity = None;
    let mut target = Target::default();
    let mut has_target = false;
    let mut even_word: Option<&str> = None;
    let mut long_word: Option<&str> = None;
    let conflict = |a: u64, b: u64| GoalError::ConflictingTargets {
        food,
        first: a.to_string(),
        second: b.to_string(),
    };
    for (i, w) in words.iter().enumerate() {
        let before_food = i + 1 == food_i;
        if before_food && (w == "a" || w == "an") {
            quantity = Some(1);
        } else if let Some(n) = number(w) {
            if before_food {
                quantity = Some(n);
            } else {
                match target.count {
                    Some(c) if c != n => return Err(conflict(c, n)),
                    _ => target.count = Some(n),
                }
                has_target = true;
            }
        } else if let Some(f) = fraction(w) {
            match target.fraction {
                Some(g) if g != f => return Err(conflict(g, f)),
                _ => target.fraction = Some(f),
            }
            has_target = true;
        } else if let Some(s) = style(w) {
            match s {
                CutStyle::Even => even_word = even_word.or(Some(w)),
                CutStyle::Long => long_word = long_word.or(Some(w)),
            }
        } else if w == "each" {
            target.each = true;
        }
    }
    let style = match (even_word, long_word) {
        (Some(e), Some(l)) => {
            return Err(GoalError::TwoStyles {
                food,
                even: e.to_string(),
                long: l.to_string(),
                part: text,
            });
        }
        (Some(_), None) => Some(CutStyle::Even),
        (None, Some(_)) => Some(CutStyle::Long),
        (None, None) => None,
    };
    target.style = style;
    Ok(Part {
        text,
        food,
        plural: words[food_i] != food.name(),
        quantity,
        target: has_target.then_some(target),
        style,
    })
}

/// Whether the parser knows `word` (foods are checked separately).
fn known(word: &str) -> bool {
    FILLER.contains(&word)
        || word == "a"
        || word == "an"
        || word == "each"
        || number(word).is_some()
        || fraction(word).is_some()
        || style(word).is_some()
}
