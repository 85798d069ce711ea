//! Pictures of what vision found: masks tinted by food, outlines,
//! centroids, the even and long cut lines, labels; and the drawing
//! primitives the demo's annotated observations use (planned cut line,
//! blade footprint, push arrows).

use ab_glyph::{FontRef, PxScale};
use image::{Rgb, RgbImage};
use imageproc::drawing::{
    draw_filled_circle_mut, draw_hollow_circle_mut, draw_line_segment_mut, draw_text_mut,
};
use robochop_shared::food::FoodClass;

use crate::mask_geometry::BinaryMask;
use crate::pipeline::SceneResult;

/// The colour a food is drawn in.
pub fn food_colour(food: Option<FoodClass>) -> Rgb<u8> {
    match food {
        Some(FoodClass::Apple) => Rgb([230, 40, 60]),
        Some(FoodClass::Cucumber) => Rgb([40, 200, 80]),
        Some(FoodClass::Carrot) => Rgb([255, 150, 20]),
        None => Rgb([160, 160, 160]),
    }
}

/// Cut-line colours: even (across the longest diameter) and long (along it).
pub const EVEN_CUT: Rgb<u8> = Rgb([255, 255, 255]);
/// See [`EVEN_CUT`].
pub const LONG_CUT: Rgb<u8> = Rgb([40, 120, 255]);

/// Blends `colour` into every pixel of `mask` with weight `alpha`.
pub fn tint(image: &mut RgbImage, mask: &BinaryMask, colour: Rgb<u8>, alpha: f32) {
    let w = image.width().min(mask.width());
    let h = image.height().min(mask.height());
    for y in 0..h {
        for x in 0..w {
            if mask.get(i64::from(x), i64::from(y)) {
                let p = image.get_pixel_mut(x, y);
                for c in 0..3 {
                    p.0[c] = (f32::from(p.0[c]) * (1.0 - alpha) + f32::from(colour.0[c]) * alpha)
                        .round() as u8;
                }
            }
        }
    }
}

/// A line `thickness_px` wide (drawn as parallel one-pixel lines).
pub fn thick_line(
    image: &mut RgbImage,
    a: [f64; 2],
    b: [f64; 2],
    colour: Rgb<u8>,
    thickness_px: u32,
) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy).max(1e-9);
    let (nx, ny) = (-dy / len, dx / len);
    let t = thickness_px.max(1) as i32;
    for k in 0..t {
        let off = f64::from(k) - 0.5 * f64::from(t - 1);
        draw_line_segment_mut(
            image,
            ((a[0] + nx * off) as f32, (a[1] + ny * off) as f32),
            ((b[0] + nx * off) as f32, (b[1] + ny * off) as f32),
            colour,
        );
    }
}

/// A closed polygon outline.
pub fn polygon_outline(
    image: &mut RgbImage,
    points: &[[f64; 2]],
    colour: Rgb<u8>,
    thickness_px: u32,
) {
    for i in 0..points.len() {
        let j = (i + 1) % points.len();
        thick_line(image, points[i], points[j], colour, thickness_px);
    }
}

/// An arrow from `from` to `to` with a head of `head_px`.
pub fn arrow(image: &mut RgbImage, from: [f64; 2], to: [f64; 2], colour: Rgb<u8>, head_px: f64) {
    thick_line(image, from, to, colour, 3);
    let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
    let len = dx.hypot(dy);
    if len < 1e-6 {
        return;
    }
    let (ux, uy) = (dx / len, dy / len);
    for side in [-1.0, 1.0] {
        let (c, s) = (0.5f64.cos(), side * 0.5f64.sin());
        let back = [-(ux * c - uy * s), -(ux * s + uy * c)];
        thick_line(
            image,
            to,
            [to[0] + back[0] * head_px, to[1] + back[1] * head_px],
            colour,
            3,
        );
    }
}

/// A filled dot with a dark rim.
pub fn dot(image: &mut RgbImage, at: [f64; 2], colour: Rgb<u8>, radius_px: i32) {
    let c = (at[0].round() as i32, at[1].round() as i32);
    draw_filled_circle_mut(image, c, radius_px, colour);
    draw_hollow_circle_mut(image, c, radius_px, Rgb([20, 20, 20]));
}

/// Text with a dark shadow so it reads on any background.
pub fn label(image: &mut RgbImage, at: [f64; 2], text: &str, colour: Rgb<u8>, size_px: f32) {
    let Ok(font) = FontRef::try_from_slice(dejavu::sans::regular()) else {
        return;
    };
    let scale = PxScale::from(size_px);
    let (x, y) = (at[0].round() as i32, at[1].round() as i32);
    draw_text_mut(image, Rgb([0, 0, 0]), x + 1, y + 1, scale, &font, text);
    draw_text_mut(image, colour, x, y, scale, &font, text);
}

/// The end points of a line of `length_px` through `centre` at `angle_deg`
/// (image frame: from +u towards +v).
pub fn line_through(centre: [f64; 2], angle_deg: f64, length_px: f64) -> ([f64; 2], [f64; 2]) {
    let (s, c) = angle_deg.to_radians().sin_cos();
    let h = 0.5 * length_px;
    (
        [centre[0] - c * h, centre[1] - s * h],
        [centre[0] + c * h, centre[1] + s * h],
    )
}

/// The frame with every object drawn: mask tint, outline, centroid, the
/// even (white) and long (blue) cut lines, and "food confidence" labels.
pub fn draw_scene(frame: &RgbImage, result: &SceneResult) -> RgbImage {
    let mut out = frame.clone();
    for obj in &result.objects {
        tint(&mut out, &obj.mask, food_colour(obj.food), 0.45);
    }
    for obj in &result.objects {
        let colour = food_colour(obj.food);
        let Some(g) = &obj.geometry else { continue };
        polygon_outline(&mut out, &g.contour_px, colour, 2);
        let len = g.longest_diameter_len_px * 1.1;
        let (a, b) = line_through(g.centroid_px, g.cut_angle_even_deg, len);
        thick_line(&mut out, a, b, EVEN_CUT, 2);
        let (a, b) = line_through(g.centroid_px, g.cut_angle_long_deg, len);
        thick_line(&mut out, a, b, LONG_CUT, 1);
        dot(&mut out, g.centroid_px, colour, 4);
        let [x0, y0, _, _] = obj.detection.bbox_px;
        label(
            &mut out,
            [f64::from(x0), f64::from(y0) - 16.0],
            &format!(
                "{} {:.2}",
                obj.detection.class_name, obj.detection.confidence
            ),
            Rgb([255, 255, 255]),
            14.0,
        );
    }
    out
}
