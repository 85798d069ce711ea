//! Duplicate suppression on the merged masks.
//!
//! The detector's NMS works on boxes. A long, thin piece lying diagonally
//! (a carrot, a cucumber cut lengthwise) often gets a box for the whole piece
//! and one for a part of it whose box IoU stays under the NMS threshold; both
//! boxes then prompt a mask of the whole piece and the piece is counted
//! twice. Masks see what boxes cannot: two masks of the same food that
//! overlap this much are one piece. The detection with the higher confidence
//! is kept. Touching pieces keep their separate masks (they share a border,
//! not an area), so they are not merged.
//!
//! The detector's NMS also keeps boxes of different classes apart: one
//! piece can be read as two foods (an apple wedge beside a cucumber strip,
//! as apple and as cucumber), each box prompting the same mask. Two masks
//! of different foods that overlap at a higher IoU than touching pieces
//! ever do are that one piece, and the more confident reading stays
//! ([`suppress_other_food`]).
//!
//! A box on part of a piece can also prompt a mask of just that part, which
//! then lies inside the whole piece's mask without a high IoU, or a mask that
//! bled past the piece that holds the other one. Two such masks are one
//! piece and the less confident detection goes; a mask with two or more
//! others inside it is the other case, a box over two touching pieces, and
//! it goes instead.

use crate::mask_geometry::BinaryMask;
use robochop_shared::food::FoodClass;

/// What [`suppress`] needs of an object.
pub trait MaskedObject {
    /// Its food (`None`: a class the planner does not know, never merged).
    fn food(&self) -> Option<FoodClass>;
    /// Detector confidence.
    fn confidence(&self) -> f32;
    /// Box in pixels, x0, y0, x1, y1 (a cheap test before comparing masks).
    fn bbox_px(&self) -> [f32; 4];
    /// The mask at frame size.
    fn mask(&self) -> &BinaryMask;
}

/// Removes every object whose mask has IoU at least `iou_threshold` with a
/// more confident object of the same food; keeps the order of the rest.
/// Returns how many were removed. A threshold above 1 turns it off.
pub fn suppress<T: MaskedObject>(objects: &mut Vec<T>, iou_threshold: f64) -> usize {
    suppress_overlapping(objects, iou_threshold, |a, b| a == b)
}

/// Removes every object whose mask has IoU at least `iou_threshold` with a
/// more confident object of another food (see the module text); keeps the
/// order of the rest. Returns how many were removed. A threshold above 1
/// turns it off.
pub fn suppress_other_food<T: MaskedObject>(objects: &mut Vec<T>, iou_threshold: f64) -> usize {
    suppress_overlapping(objects, iou_threshold, |a, b| a != b)
}

/// Greedy mask NMS, most confident first, over the pairs whose foods
/// `compared` accepts (objects of no known food are never removed by, or
/// for, another).
fn suppress_overlapping<T: MaskedObject>(
    objects: &mut Vec<T>,
    iou_threshold: f64,
    compared: impl Fn(FoodClass, FoodClass) -> bool,
) -> usize {
    if iou_threshold > 1.0 || objects.len() < 2 {
        return 0;
    }
    let mut order: Vec<usize> = (0..objects.len()).collect();
    order.sort_by(|&a, &b| objects[b].confidence().total_cmp(&objects[a].confidence()));
    let mut keep = vec![true; objects.len()];
    for (rank, &i) in order.iter().enumerate() {
        if !keep[i] {
            continue;
        }
        let Some(food) = objects[i].food() else {
            continue;
        };
        for &j in &order[rank + 1..] {
            if keep[j]
                && objects[j].food().is_some_and(|f| compared(food, f))
                && boxes_meet(objects[i].bbox_px(), objects[j].bbox_px())
                && objects[i].mask().iou(objects[j].mask()) >= iou_threshold
            {
                keep[j] = false;
            }
        }
    }
    retain_kept(objects, keep)
}

/// Removes parts and unions (see the module text): `containment` is the
/// fraction of a mask's area that must lie inside another for it to count
/// as inside (above 1: off). Returns how many were removed.
pub fn suppress_nested<T: MaskedObject>(objects: &mut Vec<T>, containment: f64) -> usize {
    if containment > 1.0 || objects.len() < 2 {
        return 0;
    }
    let n = objects.len();
    let areas: Vec<u64> = objects.iter().map(|o| o.mask().area()).collect();
    // inside[big] = the masks of its food lying inside it.
    let mut inside: Vec<Vec<usize>> = vec![Vec::new(); n];
    for big in 0..n {
        let Some(food) = objects[big].food() else {
            continue;
        };
        for small in 0..n {
            if small == big
                || objects[small].food() != Some(food)
                || areas[small] == 0
                || areas[small] > areas[big]
                || !boxes_meet(objects[big].bbox_px(), objects[small].bbox_px())
            {
                continue;
            }
            let inter = intersection(objects[big].mask(), objects[small].mask());
            if inter as f64 >= containment * areas[small] as f64 {
                inside[big].push(small);
            }
        }
    }
    let mut keep = vec![true; n];
    for big in 0..n {
        match inside[big].as_slice() {
            [] => {}
            // One piece seen twice: the more confident detection stays (the
            // larger mask is often the one that bled onto the board).
            [part] => {
                let drop = if objects[*part].confidence() > objects[big].confidence() {
                    big
                } else {
                    *part
                };
                keep[drop] = false;
            }
            _ => keep[big] = false,
        }
    }
    retain_kept(objects, keep)
}

/// Keeps the objects whose flag is set, in order; returns how many went.
fn retain_kept<T>(objects: &mut Vec<T>, keep: Vec<bool>) -> usize {
    let removed = keep.iter().filter(|k| !**k).count();
    let mut k = keep.into_iter();
    objects.retain(|_| k.next().unwrap_or(true));
    removed
}

fn intersection(a: &BinaryMask, b: &BinaryMask) -> u64 {
    a.as_slice()
        .iter()
        .zip(b.as_slice())
        .filter(|(x, y)| **x && **y)
        .count() as u64
}

fn boxes_meet(a: [f32; 4], b: [f32; 4]) -> bool {
    a[0] <= b[2] && b[0] <= a[2] && a[1] <= b[3] && b[1] <= a[3]
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Obj {
        food: Option<FoodClass>,
        confidence: f32,
        bbox: [f32; 4],
        mask: BinaryMask,
    }

    impl MaskedObject for Obj {
        fn food(&self) -> Option<FoodClass> {
            self.food
        }
        fn confidence(&self) -> f32 {
            self.confidence
        }
        fn bbox_px(&self) -> [f32; 4] {
            self.bbox
        }
        fn mask(&self) -> &BinaryMask {
            &self.mask
        }
    }

    /// A rectangle mask on a 100x100 frame, x0..x1, y0..y1.
    fn rect(food: FoodClass, confidence: f32, r: [u32; 4]) -> Obj {
        Obj {
            food: Some(food),
            confidence,
            bbox: r.map(|v| v as f32),
            mask: BinaryMask::from_fn(100, 100, |u, v| {
                (r[0]..r[2]).contains(&u) && (r[1]..r[3]).contains(&v)
            }),
        }
    }

    #[test]
    fn the_less_confident_copy_of_one_piece_goes() {
        let mut objs = vec![
            rect(FoodClass::Carrot, 0.4, [10, 10, 50, 20]),
            rect(FoodClass::Carrot, 0.7, [12, 10, 50, 20]),
        ];
        assert_eq!(suppress(&mut objs, 0.6), 1);
        assert_eq!(objs.len(), 1);
        assert_eq!(objs[0].confidence, 0.7);
    }

    #[test]
    fn touching_pieces_and_other_foods_stay() {
        let mut objs = vec![
            // Two halves sharing a border.
            rect(FoodClass::Carrot, 0.9, [10, 10, 30, 20]),
            rect(FoodClass::Carrot, 0.8, [30, 10, 50, 20]),
            // The same pixels as the first, but another food.
            rect(FoodClass::Apple, 0.5, [10, 10, 30, 20]),
        ];
        assert_eq!(suppress(&mut objs, 0.6), 0);
        assert_eq!(objs.len(), 3);
    }

    #[test]
    fn one_piece_read_as_two_foods_keeps_the_more_confident_reading() {
        let mut objs = vec![
            // An apple wedge read as cucumber too: nearly the same mask.
            rect(FoodClass::Cucumber, 0.32, [10, 10, 40, 30]),
            rect(FoodClass::Apple, 0.62, [11, 10, 40, 30]),
            // A cucumber touching it stays: they share a border only.
            rect(FoodClass::Cucumber, 0.8, [40, 10, 90, 25]),
            // Two copies of one food are not this rule's to merge.
            rect(FoodClass::Carrot, 0.7, [10, 50, 40, 60]),
            rect(FoodClass::Carrot, 0.6, [10, 50, 40, 60]),
        ];
        assert_eq!(suppress_other_food(&mut objs, 0.7), 1);
        let left: Vec<(Option<FoodClass>, f32)> =
            objs.iter().map(|o| (o.food, o.confidence)).collect();
        assert_eq!(
            left,
            [
                (Some(FoodClass::Apple), 0.62),
                (Some(FoodClass::Cucumber), 0.8),
                (Some(FoodClass::Carrot), 0.7),
                (Some(FoodClass::Carrot), 0.6),
            ]
        );
        assert_eq!(suppress_other_food(&mut objs, 1.01), 0);
    }

    #[test]
    fn a_threshold_above_one_turns_it_off() {
        let mut objs = vec![
            rect(FoodClass::Apple, 0.9, [10, 10, 30, 30]),
            rect(FoodClass::Apple, 0.8, [10, 10, 30, 30]),
        ];
        assert_eq!(suppress(&mut objs, 1.01), 0);
        assert_eq!(suppress(&mut objs, 1.0), 1);
    }

    #[test]
    fn a_part_inside_a_whole_piece_goes() {
        let mut objs = vec![
            rect(FoodClass::Carrot, 0.3, [10, 10, 25, 20]),
            rect(FoodClass::Carrot, 0.7, [10, 10, 60, 20]),
        ];
        // IoU 0.3: the IoU rule keeps both, the nesting rule does not.
        assert_eq!(suppress(&mut objs, 0.6), 0);
        assert_eq!(suppress_nested(&mut objs, 0.8), 1);
        assert_eq!(objs.len(), 1);
        assert_eq!(objs[0].confidence, 0.7);
    }

    #[test]
    fn of_one_piece_seen_twice_the_more_confident_stays() {
        let mut objs = vec![
            // A mask that bled past the piece, from a weak box.
            rect(FoodClass::Carrot, 0.3, [10, 10, 60, 30]),
            rect(FoodClass::Carrot, 0.6, [10, 10, 50, 20]),
        ];
        assert_eq!(suppress_nested(&mut objs, 0.6), 1);
        assert_eq!(objs[0].confidence, 0.6);
    }

    #[test]
    fn a_mask_over_two_touching_pieces_goes() {
        let mut objs = vec![
            rect(FoodClass::Apple, 0.9, [10, 10, 30, 30]),
            rect(FoodClass::Apple, 0.9, [30, 10, 50, 30]),
            rect(FoodClass::Apple, 0.95, [10, 10, 50, 30]),
        ];
        assert_eq!(suppress_nested(&mut objs, 0.8), 1);
        let conf: Vec<f32> = objs.iter().map(|o| o.confidence).collect();
        assert_eq!(conf, vec![0.9, 0.9]);
    }

    #[test]
    fn separate_pieces_are_not_nested() {
        let mut objs = vec![
            rect(FoodClass::Apple, 0.9, [10, 10, 30, 30]),
            rect(FoodClass::Apple, 0.8, [28, 10, 50, 30]),
        ];
        assert_eq!(suppress_nested(&mut objs, 0.8), 0);
        assert_eq!(suppress_nested(&mut objs, 1.5), 0);
    }

    #[test]
    fn order_of_survivors_is_kept() {
        let mut objs = vec![
            rect(FoodClass::Apple, 0.3, [60, 60, 90, 90]),
            rect(FoodClass::Carrot, 0.5, [10, 10, 50, 20]),
            rect(FoodClass::Carrot, 0.9, [10, 10, 50, 21]),
        ];
        suppress(&mut objs, 0.6);
        let conf: Vec<f32> = objs.iter().map(|o| o.confidence).collect();
        assert_eq!(conf, vec![0.3, 0.9]);
    }
}
