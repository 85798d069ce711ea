//! Numbers in goals (issue 14): a number that is not a whole count is
//! refused naming it as written, never read as the digits in it, and a goal
//! whose pieces could not all be reported by the vision is refused.

use robochop_rt::planner::goals::{
    CutStyle, Goal, GoalError, MAX_PIECES, NumberProblem, parse_goals,
};
use robochop_shared::food::FoodClass::{self, Apple, Carrot, Cucumber};
use robochop_shared::messages::MAX_OBJECTS;

fn goal(food: FoodClass, pieces: u32) -> Goal {
    Goal {
        food,
        pieces,
        style: CutStyle::Even,
    }
}

fn err(text: &str) -> GoalError {
    match parse_goals(text) {
        Ok(g) => panic!("{text:?} parsed as {g:?}, expected an error"),
        Err(e) => e,
    }
}

#[test]
fn numbers_that_are_not_counts_are_refused_as_written() {
    use NumberProblem::*;
    let cases = [
        ("cut the apple into -3 pieces", "-3", Negative),
        ("cut the apple into 2.5 pieces", "2.5", Decimal),
        ("cut the apple into 1,000 pieces", "1,000", Grouped),
        (
            "cut the apple into 99999999999999999999 pieces",
            "99999999999999999999",
            TooLarge,
        ),
        ("cut the apple into 3-4 pieces", "3-4", Range),
        ("cut the apple into 1/2", "1/2", Slash),
        (
            "cut the apple into twenty-four pieces",
            "twenty-four",
            Hyphenated,
        ),
        ("cut -2 apples in half", "-2", Negative),
        ("cut 1.5 carrots into 4", "1.5", Decimal),
        // In a part with no food, the number is still what is reported.
        ("apple into 4, and -3", "-3", Negative),
    ];
    for (text, word, problem) in cases {
        let e = err(text);
        assert!(
            matches!(&e, GoalError::BadNumber { word: w, problem: p, .. } if w == word && *p == problem),
            "{text:?}: {e:?}"
        );
        let msg = e.to_string();
        assert!(msg.contains(&format!("'{word}'")), "{msg}");
        assert!(
            msg.contains(&format!("1 to {MAX_PIECES}")),
            "says what is accepted: {msg}"
        );
        assert!(!msg.contains("18446744073709551615"), "{msg}");
    }
}

#[test]
fn a_product_too_large_prints_exactly() {
    // Every number fits a u32, so the product is exact, not saturated.
    let e = err("cut 4294967295 apples into 4294967295 pieces each");
    let want = 4_294_967_295u64 * 4_294_967_295;
    assert_eq!(
        e,
        GoalError::PieceCount {
            food: Apple,
            pieces: want
        }
    );
    assert!(e.to_string().contains(&want.to_string()), "{e}");
}

#[test]
fn punctuation_that_is_not_in_a_number_still_separates() {
    assert_eq!(
        parse_goals("cut the apple into 4."),
        Ok(vec![goal(Apple, 4)])
    );
    assert_eq!(
        parse_goals("apple into 4, carrot into 2."),
        Ok(vec![goal(Apple, 4), goal(Carrot, 2)])
    );
    assert_eq!(
        parse_goals("apple into 4,carrot into 2"),
        Ok(vec![goal(Apple, 4), goal(Carrot, 2)])
    );
    assert_eq!(
        parse_goals("cut the apple into 4-piece slices!"),
        Ok(vec![goal(Apple, 4)])
    );
    assert_eq!(parse_goals("apple into +3"), Ok(vec![goal(Apple, 3)]));
}

#[test]
fn one_food_is_bounded_by_what_vision_reports() {
    assert_eq!(MAX_PIECES as usize, MAX_OBJECTS);
    assert_eq!(
        parse_goals(&format!("apple into {MAX_PIECES}")),
        Ok(vec![goal(Apple, MAX_PIECES)])
    );
    let over = MAX_PIECES + 1;
    let e = err(&format!("apple into {over}"));
    assert_eq!(
        e,
        GoalError::PieceCount {
            food: Apple,
            pieces: u64::from(over)
        }
    );
    assert!(e.to_string().contains("1 to 24"), "{e}");
}

#[test]
fn the_total_over_all_foods_is_bounded_too() {
    let cases = [
        (
            "apple into 20 and cucumber into 10",
            30,
            "20 apple + 10 cucumber",
        ),
        (
            "apple into 10, cucumber into 10 and carrot into 5",
            25,
            "10 apple + 10 cucumber + 5 carrot",
        ),
        (
            "two apples into 8 each and the carrot into 9",
            25,
            "16 apple + 9 carrot",
        ),
    ];
    for (text, total, foods) in cases {
        let e = err(text);
        assert_eq!(
            e,
            GoalError::TooManyPieces {
                total,
                foods: foods.into()
            },
            "{text}"
        );
        let msg = e.to_string();
        assert!(msg.contains(&total.to_string()), "{msg}");
        assert!(msg.contains(&format!("at most {MAX_OBJECTS}")), "{msg}");
        assert!(msg.contains("vision"), "says why: {msg}");
    }
    // Exactly the limit is fine.
    assert_eq!(
        parse_goals("apple into 8, cucumber into 8 and carrot into 8"),
        Ok(vec![goal(Apple, 8), goal(Cucumber, 8), goal(Carrot, 8)])
    );
}

#[test]
fn good_phrases_still_parse() {
    let cases: [(&str, Vec<Goal>); 6] = [
        ("cut the apple into 4", vec![goal(Apple, 4)]),
        ("cut the apple into four pieces.", vec![goal(Apple, 4)]),
        ("slice two apples into quarters", vec![goal(Apple, 8)]),
        (
            "apple in half, carrot into 4; cucumber into 6",
            vec![goal(Apple, 2), goal(Carrot, 4), goal(Cucumber, 6)],
        ),
        ("cut 3 carrots in half", vec![goal(Carrot, 6)]),
        ("cut 004 apples into 1 piece each", vec![goal(Apple, 4)]),
    ];
    for (text, want) in cases {
        assert_eq!(parse_goals(text), Ok(want), "{text}");
    }
}
