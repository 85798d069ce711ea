//! Goals from text: the issue's examples, every error kind, and a property
//! test that no input makes the parser panic.

use proptest::prelude::*;
use robochop_rt::planner::goals::{CutStyle, Goal, GoalError, MAX_PIECES, parse_goals};
use robochop_shared::food::FoodClass::{self, Apple, Carrot, Cucumber};

fn goal(food: FoodClass, pieces: u32, style: CutStyle) -> Goal {
    Goal {
        food,
        pieces,
        style,
    }
}

fn ok(text: &str) -> Vec<Goal> {
    parse_goals(text).unwrap_or_else(|e| panic!("{text:?}: {e}"))
}

fn err(text: &str) -> GoalError {
    match parse_goals(text) {
        Ok(g) => panic!("{text:?} parsed as {g:?}, expected an error"),
        Err(e) => e,
    }
}

use CutStyle::{Even, Long};

#[test]
fn the_issue_examples() {
    assert_eq!(
        ok("cut the apple into 4 even slices and the cucumbers into 6 long pieces"),
        vec![goal(Apple, 4, Even), goal(Cucumber, 6, Long)]
    );
    assert_eq!(ok("halve the carrot"), vec![goal(Carrot, 2, Even)]);
    assert_eq!(ok("cut the carrot in half"), vec![goal(Carrot, 2, Even)]);
    assert_eq!(
        ok("cucumber into eight strips"),
        vec![goal(Cucumber, 8, Long)]
    );
}

#[test]
fn fractions_are_per_item_and_pieces_are_the_total() {
    // Two apples, each quartered: 8 apple pieces on the board.
    assert_eq!(
        ok("slice two apples into quarters"),
        vec![goal(Apple, 8, Even)]
    );
    assert_eq!(ok("cut an apple into eighths"), vec![goal(Apple, 8, Even)]);
    assert_eq!(ok("cut 3 carrots in half"), vec![goal(Carrot, 6, Even)]);
    assert_eq!(ok("cut the apple into thirds"), vec![goal(Apple, 3, Even)]);
    // A bare count is the total, unless "each" says per item.
    assert_eq!(
        ok("cut two apples into 4 pieces"),
        vec![goal(Apple, 4, Even)]
    );
    assert_eq!(
        ok("cut two apples into 4 pieces each"),
        vec![goal(Apple, 8, Even)]
    );
    // A count and a fraction that agree are fine.
    assert_eq!(
        ok("cut the apple into 4 quarters"),
        vec![goal(Apple, 4, Even)]
    );
}

#[test]
fn word_numbers_and_digits() {
    for (word, n) in [
        ("one", 1),
        ("two", 2),
        ("five", 5),
        ("twelve", 12),
        ("twenty", 20),
    ] {
        assert_eq!(
            ok(&format!("cut the carrot into {word} pieces")),
            vec![goal(Carrot, n, Even)],
            "{word}"
        );
    }
    assert_eq!(ok("apple into 24"), vec![goal(Apple, 24, Even)]);
    assert_eq!(ok("carrot in two"), vec![goal(Carrot, 2, Even)]);
    assert_eq!(ok("cut 4 even slices of apple"), vec![goal(Apple, 4, Even)]);
}

#[test]
fn commas_and_and_singular_and_plural() {
    let want = vec![
        goal(Apple, 2, Even),
        goal(Cucumber, 6, Long),
        goal(Carrot, 4, Even),
    ];
    assert_eq!(
        ok("apple in half, cucumbers into 6 strips, and the carrot into 4"),
        want
    );
    assert_eq!(
        ok("Apple in half and Cucumbers into six strips; carrots into four."),
        want
    );
    // A food-only part takes the target of the next part.
    assert_eq!(
        ok("cut the apple and the carrot in half"),
        vec![goal(Apple, 2, Even), goal(Carrot, 2, Even)]
    );
    assert_eq!(
        ok("two apples and a carrot into quarters"),
        vec![goal(Apple, 8, Even), goal(Carrot, 4, Even)]
    );
    // Naming the same target twice is not a conflict.
    assert_eq!(
        ok("apple into 4 and the apple into four even slices"),
        vec![goal(Apple, 4, Even)]
    );
}

#[test]
fn styles() {
    for word in ["slices", "rounds", "coins", "evenly", "even"] {
        assert_eq!(
            ok(&format!("cucumber into 4 {word}")),
            vec![goal(Cucumber, 4, Even)],
            "{word}"
        );
    }
    for text in [
        "cucumber into 4 lengthwise",
        "cucumber into 4 strips",
        "cucumber into 4 sticks",
        "cucumber into 4 long pieces",
        "cut the cucumber lengthwise into 4",
        // The verb "slice" is not a style.
        "slice the cucumber into 4 strips",
    ] {
        assert_eq!(ok(text), vec![goal(Cucumber, 4, Long)], "{text}");
    }
}

#[test]
fn json_uses_lower_case_names() {
    let json = serde_json::to_string(&ok("cucumber into 6 strips")).unwrap_or_default();
    assert_eq!(json, r#"[{"food":"cucumber","pieces":6,"style":"long"}]"#);
    let back: Vec<Goal> = serde_json::from_str(&json).unwrap_or_default();
    assert_eq!(back, vec![goal(Cucumber, 6, Long)]);
}

#[test]
fn an_unknown_food_names_the_word_and_the_known_foods() {
    let e = err("cut the banana into 4");
    assert_eq!(
        e,
        GoalError::UnknownFood {
            word: "banana".into()
        }
    );
    let msg = e.to_string();
    assert!(msg.contains("'banana' is not a food"), "{msg}");
    assert!(msg.contains("apple, cucumber, carrot"), "{msg}");
    assert!(
        matches!(err("apple into 4 and bananas into 2"), GoalError::UnknownFood { word } if word == "bananas")
    );
}

#[test]
fn an_unknown_word_is_not_ignored() {
    let e = err("cut the apple into 4 but not the carrot");
    assert!(matches!(&e, GoalError::TwoFoods { .. }), "{e}");
    let e = err("cut the apple into 4 juicy slices");
    assert!(
        matches!(&e, GoalError::UnknownWord { word, .. } if word == "juicy"),
        "{e}"
    );
    assert!(e.to_string().contains("accepted:"), "{e}");
}

#[test]
fn no_number_is_an_error() {
    let e = err("cut the apple");
    assert!(matches!(e, GoalError::NoNumber { food: Apple, .. }), "{e}");
    assert!(e.to_string().contains("into 4"), "{e}");
    // A quantity is not a target.
    assert!(matches!(
        err("cut two apples"),
        GoalError::NoNumber { food: Apple, .. }
    ));
    // Targets are shared forwards only.
    assert!(matches!(
        err("halve the carrot and the apple"),
        GoalError::NoNumber { food: Apple, .. }
    ));
    // Per-item on an uncounted plural: the total is unknown.
    assert!(matches!(
        err("cut the apples in half"),
        GoalError::HowMany { food: Apple, .. }
    ));
    assert!(matches!(err("cut into 4"), GoalError::NoFood { .. }));
}

#[test]
fn two_styles_for_one_food() {
    let e = err("cut the apple into 4 even long slices");
    assert!(
        matches!(&e, GoalError::TwoStyles { food: Apple, even, long, .. } if even == "even" && long == "long"),
        "{e}"
    );
}

#[test]
fn conflicting_targets() {
    assert!(matches!(
        err("apple into 4 and apple into 6"),
        GoalError::ConflictingTargets { food: Apple, .. }
    ));
    assert!(matches!(
        err("apple into 4 even slices and the apple into 4 strips"),
        GoalError::ConflictingTargets { food: Apple, .. }
    ));
    assert!(matches!(
        err("apple into 6 quarters"),
        GoalError::ConflictingTargets { food: Apple, .. }
    ));
    assert!(matches!(
        err("apple into 4 pieces in 6"),
        GoalError::ConflictingTargets { food: Apple, .. }
    ));
    // "or" is not understood: the parser does not pick one for you.
    assert!(matches!(
        err("apple into 4 or 6"),
        GoalError::UnknownWord { word, .. } if word == "or"
    ));
}

#[test]
fn empty_text() {
    for text in ["", "   ", " , and ;"] {
        assert_eq!(err(text), GoalError::Empty, "{text:?}");
    }
}

#[test]
fn piece_counts_out_of_range() {
    for (text, pieces) in [
        ("apple into 0", 0),
        ("apple into 25", 25),
        ("apple into 65", 65),
        ("zero apples in half", 0),
        ("twenty apples into quarters", 80),
    ] {
        let e = err(text);
        assert_eq!(
            e,
            GoalError::PieceCount {
                food: Apple,
                pieces
            },
            "{text}"
        );
        assert!(e.to_string().contains("1 to 24"), "{e}");
    }
}

proptest! {
    #[test]
    fn random_ascii_never_panics(text in "[ -~]{0,200}") {
        let _ = parse_goals(&text);
    }

    #[test]
    fn random_unicode_never_panics(text in "\\PC{0,100}") {
        let _ = parse_goals(&text);
    }

    #[test]
    fn random_known_words_never_panic(
        words in proptest::collection::vec(
            proptest::sample::select(vec![
                "apple", "apples", "cucumbers", "carrot", "and", ",", "into", "in",
                "half", "quarters", "eighths", "two", "a", "an", "4", "0", "65",
                "each", "even", "long", "strips", "slices", "the", "banana",
            ]),
            0..20,
        )
    ) {
        let text = words.join(" ");
        if let Ok(goals) = parse_goals(&text) {
            for g in goals {
                prop_assert!((1..=MAX_PIECES).contains(&g.pieces), "{text}: {g:?}");
            }
        }
    }
}
