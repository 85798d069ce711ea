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
//! - Numbers are whole counts: digits ("4") or words ("four"). A number
//!   written any other way ("-3", "2.5", "1,000", "3-4", "1/2",
//!   "twenty-four") is one word and an error naming it as written, never
//!   read as the digits in it ("-3" is not 3, "2.5" is not 2 and 5). A
//!   comma or point that does not touch a digit on both sides still
//!   separates ("apple into 4, carrot into 2." is two parts).
//! - Each food gets 1 to [`MAX_PIECES`] pieces, and all foods together at
//!   most [`MAX_OBJECTS`]: the vision reports at most that many pieces in
//!   one detections message, so more could never be counted as reached.

use robochop_shared::food::FoodClass;
use robochop_shared::messages::MAX_OBJECTS;
use serde::{Deserialize, Serialize};

/// The most pieces a goal may ask of one food: as many as one detections
/// message carries ([`MAX_OBJECTS`]), since pieces the vision cannot report
/// can never be counted as done. The total over all foods has the same
/// bound ([`GoalError::TooManyPieces`]).
pub const MAX_PIECES: u32 = MAX_OBJECTS as u32;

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
    #[error(
        "{pieces} pieces of {food} is out of range; accepted: 1 to {MAX_PIECES} \
         (the most pieces the vision reports at once)"
    )]
    PieceCount {
        /// The food.
        food: FoodClass,
        /// The count asked for (exact: every number in a goal fits a `u32`,
        /// so a product of two fits a `u64`).
        pieces: u64,
    },
    /// A number that is not a whole count: negative, a decimal, grouped
    /// with commas, a range, a fraction, too large, or hyphenated.
    #[error(
        "'{word}' in '{part}' is {problem}; accepted: whole numbers from 1 to {MAX_PIECES}, \
         as digits (4) or words (one to twenty)"
    )]
    BadNumber {
        /// The number as written.
        word: String,
        /// The part of the goal it is in.
        part: String,
        /// What is wrong with it.
        problem: NumberProblem,
    },
    /// More pieces over all foods than one detections message carries.
    #[error(
        "the goal asks for {total} pieces in all ({foods}), but at most {MAX_OBJECTS} \
         can be counted: the vision reports at most {MAX_OBJECTS} pieces at once; ask for fewer"
    )]
    TooManyPieces {
        /// Pieces over all foods.
        total: u64,
        /// Each food's pieces, e.g. "20 apple + 10 cucumber".
        foods: String,
    },
}

/// Why a word that looks like a number is not a count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum NumberProblem {
    /// "-3".
    #[error("a negative number")]
    Negative,
    /// "2.5".
    #[error("not a whole number")]
    Decimal,
    /// "1/2".
    #[error("a fraction written with '/' (say 'in half', 'into thirds' or 'into quarters')")]
    Slash,
    /// "1,000".
    #[error("a number with separators (write plain digits)")]
    Grouped,
    /// "3-4".
    #[error("a range (give one number)")]
    Range,
    /// More digits than any count ("99999999999999999999").
    #[error("too large to be a count")]
    TooLarge,
    /// "twenty-four", "one-two".
    #[error("a hyphenated number (write one number; above twenty, as digits)")]
    Hyphenated,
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
    check_total(&goals)?;
    Ok(goals)
}

/// All foods' pieces together must fit one detections message, or the
/// loop could never see the goal reached.
fn check_total(goals: &[Goal]) -> Result<(), GoalError> {
    let total: u64 = goals.iter().map(|g| u64::from(g.pieces)).sum();
    if total <= MAX_OBJECTS as u64 {
        return Ok(());
    }
    let foods = goals
        .iter()
        .map(|g| format!("{} {}", g.pieces, g.food.name()))
        .collect::<Vec<_>>()
        .join(" + ");
    Err(GoalError::TooManyPieces { total, foods })
}

/// Split into parts at ',', ';' and "and"; each part is its lower-case
/// words. Words are runs of alphanumeric characters (and apostrophes), with
/// the punctuation that belongs to them ([`joins_word`], [`starts_number`]);
/// everything else (spaces, '!', a '.' or ',' not between digits) only
/// separates words.
fn split_parts(text: &str) -> Vec<Vec<String>> {
    let chars: Vec<char> = text.chars().collect();
    let mut parts = Vec::new();
    let mut part: Vec<String> = Vec::new();
    let mut word = String::new();
    for (i, &c) in chars.iter().enumerate() {
        let next = chars.get(i + 1).copied();
        if c.is_alphanumeric() || c == '\'' || joins_word(&word, c, next) {
            word.push(c);
        } else if starts_number(c, next) {
            // "apple-3": the sign belongs to the number, not to "apple".
            flush_word(&mut word, &mut part, &mut parts);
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

/// Whether `c` continues `word`: punctuation between two digits is part of
/// a number ("1,000", "2.5", "3-4", "1/2"), and a hyphen between letters
/// part of one word ("twenty-four"), so that neither is read as two words.
fn joins_word(word: &str, c: char, next: Option<char>) -> bool {
    let Some(prev) = word.chars().last() else {
        return false;
    };
    let next_digit = next.is_some_and(|n| n.is_ascii_digit());
    let next_letter = next.is_some_and(char::is_alphabetic);
    let between_digits = matches!(c, ',' | '.' | '-' | '/') && prev.is_ascii_digit() && next_digit;
    let between_letters = c == '-' && prev.is_alphabetic() && next_letter;
    between_digits || between_letters
}

/// Whether `c` starts a number written with a sign or a leading point
/// ("-3", ".5").
fn starts_number(c: char, next: Option<char>) -> bool {
    matches!(c, '-' | '.') && next.is_some_and(|n| n.is_ascii_digit())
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

/// A number word or digits that fit a `u32` (larger digits are a
/// [`NumberProblem::TooLarge`], found by [`bad_number`] first).
fn number(word: &str) -> Option<u64> {
    if is_digits(word) {
        return word.parse::<u32>().ok().map(u64::from);
    }
    NUMBER_WORDS
        .iter()
        .position(|w| *w == word)
        .map(|n| n as u64)
}

fn is_digits(word: &str) -> bool {
    !word.is_empty() && word.bytes().all(|b| b.is_ascii_digit())
}

/// What is wrong with a word that looks like a number but is not a count;
/// `None` for a count and for words that are not numbers at all.
fn bad_number(word: &str) -> Option<NumberProblem> {
    if is_digits(word) {
        return number(word).is_none().then_some(NumberProblem::TooLarge);
    }
    if word.split('-').count() > 1 && word.split('-').all(|w| NUMBER_WORDS.contains(&w)) {
        return Some(NumberProblem::Hyphenated);
    }
    // Only digits and number punctuation: a mixed word ("4th") is an
    // unknown word instead.
    let numeric = word.bytes().any(|b| b.is_ascii_digit())
        && word
            .bytes()
            .all(|b| b.is_ascii_digit() || b"-.,/".contains(&b));
    if !numeric {
        return None;
    }
    Some(if word.starts_with('-') {
        NumberProblem::Negative
    } else if word.contains('/') {
        NumberProblem::Slash
    } else if word.contains('.') {
        NumberProblem::Decimal
    } else if word.contains(',') {
        NumberProblem::Grouped
    } else {
        NumberProblem::Range
    })
}

/// Numbers spelled out, by value.
const NUMBER_WORDS: [&str; 21] = [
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
    // Before anything else, so "-3" is not taken for an unknown food.
    if let Some((w, problem)) = words.iter().find_map(|w| bad_number(w).map(|p| (w, p))) {
        return Err(GoalError::BadNumber {
            word: w.clone(),
            part: text,
            problem,
        });
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn words(text: &str) -> Vec<Vec<String>> {
        split_parts(text)
    }

    #[test]
    fn number_punctuation_stays_in_the_word() {
        let cases: [(&str, &[&[&str]]); 9] = [
            ("into -3 pieces", &[&["into", "-3", "pieces"]]),
            ("into 2.5", &[&["into", "2.5"]]),
            ("into 1,000 pieces", &[&["into", "1,000", "pieces"]]),
            ("into 3-4", &[&["into", "3-4"]]),
            ("into 1/2", &[&["into", "1/2"]]),
            ("into .5", &[&["into", ".5"]]),
            ("apple-3", &[&["apple", "-3"]]),
            ("twenty-four", &[&["twenty-four"]]),
            // A sentence's point and a list's comma still separate.
            (
                "apple into 4, carrot into 2.",
                &[&["apple", "into", "4"], &["carrot", "into", "2"]],
            ),
        ];
        for (text, want) in cases {
            let want: Vec<Vec<String>> = want
                .iter()
                .map(|p| p.iter().map(|w| w.to_string()).collect())
                .collect();
            assert_eq!(words(text), want, "{text:?}");
        }
    }

    #[test]
    fn bad_numbers_are_classified() {
        use NumberProblem::*;
        let cases = [
            ("-3", Some(Negative)),
            ("-0", Some(Negative)),
            ("2.5", Some(Decimal)),
            (".5", Some(Decimal)),
            ("1,000", Some(Grouped)),
            ("3-4", Some(Range)),
            ("1/2", Some(Slash)),
            ("99999999999999999999", Some(TooLarge)),
            ("4294967296", Some(TooLarge)),
            ("twenty-four", Some(Hyphenated)),
            ("4294967295", None),
            ("4", None),
            ("four", None),
            ("4th", None),
            ("apple", None),
            ("half-moon", None),
        ];
        for (word, want) in cases {
            assert_eq!(bad_number(word), want, "{word}");
        }
    }
}
