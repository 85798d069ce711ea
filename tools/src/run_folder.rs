//! The demo's run folder, written the same way whether the loop ran in one
//! process (lockstep) or in three (plant-sim, rt-controller, vision-host):
//! an annotated picture per observation with the loop's decision drawn on
//! it, the final board, the trace plot, `summary.json` and `index.html`.
//! The progress lines a person sees while the run goes come from here too.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use image::{Rgb, RgbImage};
use nalgebra::Point3;
use robochop_hil::truth::GroundTruth;
use robochop_rt::planner::run_record::{ActionRecord, Decision, DecisionRecord, RunEvent};
use robochop_shared::food::FoodClass;
use robochop_shared::messages::{DetectedObject, Detections, FrameHeader};
use robochop_vision::board_projection::{BoardProjector, pose_from_column_major};
use robochop_vision::overlay;

use crate::cmd::run_task::TaskOutcome;
use crate::lockstep_io::TraceSample;
use crate::plots::{self, Panel, Series};

/// A frame an observation was made on, ready to be saved.
pub struct ObservedFrame {
    /// The frame's header (capture pose, sequence).
    pub header: FrameHeader,
    /// The frame as captured (kept as the final board).
    pub image: RgbImage,
    /// The frame with the detections drawn on it.
    pub drawn: RgbImage,
}

/// One entry of the HTML page's observation list.
#[derive(Debug, Clone)]
pub struct Caption {
    /// The picture's file name in the run folder, if there is one.
    pub file: Option<String>,
    /// What it shows.
    pub text: String,
}

/// The drawn observation waiting for the decision made on it.
struct Pending {
    index: usize,
    image: RgbImage,
    pose: [f64; 16],
}

/// Collects the run folder's pictures as the run goes and prints progress.
pub struct RunPictures {
    dir: PathBuf,
    projector: BoardProjector,
    pending: Option<Pending>,
    observations: usize,
    captions: Vec<Caption>,
    last_frame: Option<RgbImage>,
    error: Option<String>,
}

/// "0 apple, 2 cucumber, 0 carrot": pieces per food in `detections`.
pub fn counts_text(detections: &Detections) -> String {
    FoodClass::ALL
        .iter()
        .map(|f| format!("{} {}", seen(detections, *f), f.name()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Pieces of `food` in `detections`.
fn seen(detections: &Detections, food: FoodClass) -> usize {
    detections
        .objects()
        .iter()
        .filter(|d| d.food_class() == Some(food))
        .count()
}

/// The plant's truth at each observation, one JSON line each (lockstep
/// runs only).
pub const TRUTH_FILE: &str = "truth.jsonl";

/// "1 apple (0 seen)": the foods whose true count differs from what
/// `detections` shows; empty when vision counted every food right.
pub fn miscounts_text(detections: &Detections, truth: &GroundTruth) -> String {
    FoodClass::ALL
        .iter()
        .filter_map(|f| {
            let (seen, held) = (seen(detections, *f), truth.count(*f));
            (seen != held).then(|| format!("{held} {} ({seen} seen)", f.name()))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Whether a recorded skill ended `Done`.
pub fn action_ok(a: &ActionRecord) -> bool {
    a.result.as_ref().is_some_and(|r| r.state == "Done")
}

impl RunPictures {
    /// Pictures go into `dir`; board points are placed in the pictures with
    /// `projector` (the calibration vision used). Observation pictures of an
    /// earlier run in the same folder are removed, so the folder shows one
    /// run.
    pub fn new(dir: &Path, projector: BoardProjector) -> Self {
        if let Ok(entries) = std::fs::read_dir(dir) {
            for entry in entries.flatten() {
                let name = entry.file_name();
                let stale = name.to_str().is_some_and(|n| {
                    n == TRUTH_FILE
                        || n.strip_prefix("observation_")
                            .and_then(|r| r.strip_suffix(".png"))
                            .is_some_and(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
                });
                if stale {
                    let _ = std::fs::remove_file(entry.path());
                }
            }
        }
        Self {
            dir: dir.to_path_buf(),
            projector,
            pending: None,
            observations: 0,
            captions: Vec::new(),
            last_frame: None,
            error: None,
        }
    }

    /// An observation: prints it, and keeps its picture (when the frame is
    /// there) until the decision made on it is drawn.
    pub fn observation(&mut self, detections: &Detections, frame: Option<ObservedFrame>) {
        self.flush();
        self.observations += 1;
        let counts = counts_text(detections);
        eprintln!(
            "  observation {} at t = {:.1} s: {} ({:.0} ms vision){}",
            self.observations,
            detections.capture_time_s,
            counts,
            f64::from(detections.processing_time_s) * 1e3,
            if frame.is_some() {
                String::new()
            } else {
                format!(" [frame {} not received]", detections.frame_sequence)
            }
        );
        let text = format!(
            "Observation {} at t = {:.1} s: {counts}",
            self.observations, detections.capture_time_s
        );
        match frame {
            Some(f) => {
                self.captions.push(Caption {
                    file: Some(format!("observation_{:02}.png", self.observations)),
                    text,
                });
                self.last_frame = Some(f.image);
                self.pending = Some(Pending {
                    index: self.observations,
                    image: f.drawn,
                    pose: f.header.o_t_ee_at_capture,
                });
            }
            None => self.captions.push(Caption {
                file: None,
                text: format!(
                    "{text} (no picture: frame {} was not received)",
                    detections.frame_sequence
                ),
            }),
        }
    }

    /// The plant's truth when the last observation's frame was captured
    /// (lockstep runs, where the plant is in this process): a count vision
    /// got wrong is printed and added to the picture's caption, and every
    /// observation's truth is kept in [`TRUTH_FILE`]. The loop never sees it.
    pub fn plant_truth(&mut self, detections: &Detections, truth: &GroundTruth) {
        let miscounts = miscounts_text(detections, truth);
        if !miscounts.is_empty() {
            eprintln!("    the plant holds {miscounts}");
            if let Some(c) = self.captions.last_mut() {
                let _ = write!(c.text, " (the plant holds {miscounts})");
            }
        }
        let line = serde_json::json!({ "observation": self.observations, "truth": truth });
        let path = self.dir.join(TRUTH_FILE);
        let written = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .and_then(|mut f| {
                use std::io::Write as _;
                writeln!(f, "{line}")
            });
        if let Err(e) = written {
            self.error
                .get_or_insert(format!("writing {}: {e}", path.display()));
        }
    }

    /// Any other record event: decisions are drawn on the latest
    /// observation; decisions, actions, notes, failed observations and
    /// finished goals are printed. Observations go to
    /// [`RunPictures::observation`].
    pub fn event(&mut self, e: &RunEvent) {
        match e {
            RunEvent::Decision(d) => {
                if let Some(p) = self.pending.as_mut() {
                    draw_decision(&mut p.image, &self.projector, &p.pose, d);
                }
                eprintln!("    {}", decision_line(d));
            }
            RunEvent::Action(a) => eprintln!(
                "    {}: {} -> {}",
                a.kind,
                a.purpose,
                if action_ok(a) { "done" } else { "failed" }
            ),
            RunEvent::Note(n) => eprintln!("    note ({}): {:?}", n.food.name(), n.note),
            RunEvent::ObserveFailed { attempt, error, .. } => {
                eprintln!("    observe attempt {attempt} failed: {error}");
            }
            RunEvent::GoalFinished(g) => eprintln!(
                "  goal {} x{}: {:?} ({} seen)",
                g.goal.food.name(),
                g.goal.pieces,
                g.outcome,
                g.observed_at_end
            ),
            RunEvent::Aborted { error, .. } => eprintln!("  the loop stopped: {error}"),
            RunEvent::Started { .. } | RunEvent::Observation(_) | RunEvent::Finished { .. } => {}
        }
    }

    /// Saves the observation picture still waiting for a decision.
    pub fn flush(&mut self) {
        if let Some(p) = self.pending.take() {
            let path = self.dir.join(format!("observation_{:02}.png", p.index));
            if let Err(e) = p.image.save(&path) {
                self.error
                    .get_or_insert(format!("writing {}: {e}", path.display()));
            }
        }
    }

    /// Writes the rest of the folder: the final board (the last observed
    /// frame), `trace.png`, `summary.json` (`summary`) and `index.html`
    /// (from `outcome`, with `extra_html` after the summary table).
    pub fn finish(
        mut self,
        prompt: &str,
        outcome: &TaskOutcome,
        summary: &impl serde::Serialize,
        trace: &[TraceSample],
        extra_html: &str,
    ) -> Result<()> {
        self.flush();
        if let Some(e) = self.error.take() {
            anyhow::bail!(e);
        }
        let final_board = match &self.last_frame {
            Some(img) => {
                img.save(self.dir.join("final_board.png"))
                    .context("writing final_board.png")?;
                true
            }
            None => false,
        };
        plots::write_png(
            &self.dir.join("trace.png"),
            "TCP height and contact force",
            &trace_panels(trace),
            1100,
        )?;
        crate::output::write_json(&self.dir.join("summary.json"), summary)?;
        std::fs::write(
            self.dir.join("index.html"),
            html(outcome, prompt, &self.captions, final_board, extra_html),
        )
        .context("writing index.html")
    }
}

fn to_px(projector: &BoardProjector, pose: &[f64; 16], xy: [f64; 2], z: f64) -> Option<[f64; 2]> {
    let o_t_ee = pose_from_column_major(pose).ok()?;
    projector.board_to_pixel(&Point3::new(xy[0], xy[1], z), &o_t_ee)
}

/// Draws a decision on the picture of the observation it was made on
/// (captured at `pose`): the blade footprint (yellow for a cut, magenta
/// when pushes come first, red when given up), the planned cut chord in
/// red, push arrows in magenta and a "plan:" label.
pub fn draw_decision(
    img: &mut RgbImage,
    projector: &BoardProjector,
    pose: &[f64; 16],
    d: &DecisionRecord,
) {
    let px = |xy: [f64; 2]| to_px(projector, pose, xy, 0.0);
    let corners: Vec<[f64; 2]> = d
        .footprint
        .corners_board_m
        .iter()
        .filter_map(|c| px(*c))
        .collect();
    let colour = match d.decision {
        Decision::Cut => Rgb([255, 255, 0]),
        Decision::Push => Rgb([255, 80, 255]),
        Decision::GiveUp => Rgb([255, 0, 0]),
    };
    if corners.len() == 4 {
        overlay::polygon_outline(img, &corners, colour, 2);
    }
    if let (Some(a), Some(b)) = (px(d.cut.chord_board_m[0]), px(d.cut.chord_board_m[1])) {
        overlay::thick_line(img, a, b, Rgb([255, 0, 0]), 3);
    }
    for p in &d.pushes {
        if let (Some(a), Some(b)) = (px(p.start_board_m), px(p.end_board_m)) {
            overlay::arrow(img, a, b, Rgb([255, 80, 255]), 12.0);
        }
    }
    overlay::label(
        img,
        [8.0, 8.0],
        &format!(
            "plan: {:?} {} ({:?})",
            d.decision,
            d.cut.food.name(),
            d.cut.style
        ),
        Rgb([255, 255, 255]),
        18.0,
    );
}

/// The progress line of a decision.
pub fn decision_line(d: &DecisionRecord) -> String {
    format!(
        "plan: {:?} the {} at ({:.3}, {:.3}) m, {:.0} deg{}",
        d.decision,
        d.cut.food.name(),
        d.cut.cut_board_xy_m[0],
        d.cut.cut_board_xy_m[1],
        d.cut.angle_rad.to_degrees(),
        if d.pushes.is_empty() {
            String::new()
        } else {
            format!(", {} push(es) first", d.pushes.len())
        }
    )
}

/// Even-odd fill of a polygon, blending `colour` in with weight `alpha`.
fn tint_polygon(img: &mut RgbImage, points: &[[f32; 2]], colour: Rgb<u8>, alpha: f32) {
    if points.len() < 3 {
        return;
    }
    let (w, h) = (img.width() as f32, img.height() as f32);
    let y_min = points.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
    let y_max = points
        .iter()
        .map(|p| p[1])
        .fold(f32::NEG_INFINITY, f32::max);
    let (y0, y1) = (y_min.max(0.0).floor(), y_max.min(h - 1.0).ceil());
    let mut xs: Vec<f32> = Vec::with_capacity(points.len());
    let mut y = y0;
    while y <= y1 {
        let yc = y + 0.5;
        xs.clear();
        for i in 0..points.len() {
            let (a, b) = (points[i], points[(i + 1) % points.len()]);
            if (a[1] <= yc) != (b[1] <= yc) {
                xs.push(a[0] + (yc - a[1]) / (b[1] - a[1]) * (b[0] - a[0]));
            }
        }
        xs.sort_by(f32::total_cmp);
        for pair in xs.chunks_exact(2) {
            let (from, to) = (pair[0].max(0.0).round(), pair[1].min(w).round());
            let mut x = from;
            while x < to {
                let p = img.get_pixel_mut(x as u32, y as u32);
                for c in 0..3 {
                    p.0[c] = (f32::from(p.0[c]) * (1.0 - alpha) + f32::from(colour.0[c]) * alpha)
                        .round() as u8;
                }
                x += 1.0;
            }
        }
        y += 1.0;
    }
}

/// The direction (degrees, image frame) and pixel length of an object's
/// longest diameter, projected from the board frame at its centroid height.
fn diameter_px(
    projector: &BoardProjector,
    pose: &[f64; 16],
    obj: &DetectedObject,
) -> Option<(f64, f64)> {
    let z = f64::from(obj.centroid_board_m[2]);
    let [p, q] = obj.longest_diameter_board_m;
    let a = to_px(projector, pose, [f64::from(p[0]), f64::from(p[1])], z)?;
    let b = to_px(projector, pose, [f64::from(q[0]), f64::from(q[1])], z)?;
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    Some((dy.atan2(dx).to_degrees(), dx.hypot(dy)))
}

/// The frame with every published object drawn, from the detections alone
/// (what the three-process demo has): contour tinted and outlined by food,
/// centroid, the even (white) and long (blue) cut lines through the
/// centroid across and along the longest diameter, and "food confidence"
/// labels. `header` is the frame's, for its capture pose.
pub fn draw_detections(
    frame: &RgbImage,
    header: &FrameHeader,
    detections: &Detections,
    projector: &BoardProjector,
) -> RgbImage {
    let mut out = frame.clone();
    for obj in detections.objects() {
        tint_polygon(
            &mut out,
            obj.contour_px.as_slice(),
            overlay::food_colour(obj.food_class()),
            0.45,
        );
    }
    for obj in detections.objects() {
        let colour = overlay::food_colour(obj.food_class());
        let contour: Vec<[f64; 2]> = obj
            .contour_px
            .iter()
            .map(|p| [f64::from(p[0]), f64::from(p[1])])
            .collect();
        overlay::polygon_outline(&mut out, &contour, colour, 2);
        let centroid = [f64::from(obj.centroid_px[0]), f64::from(obj.centroid_px[1])];
        if let Some((long_deg, len_px)) = diameter_px(projector, &header.o_t_ee_at_capture, obj) {
            let (a, b) = overlay::line_through(centroid, long_deg + 90.0, len_px * 1.1);
            overlay::thick_line(&mut out, a, b, overlay::EVEN_CUT, 2);
            let (a, b) = overlay::line_through(centroid, long_deg, len_px * 1.1);
            overlay::thick_line(&mut out, a, b, overlay::LONG_CUT, 1);
        }
        overlay::dot(&mut out, centroid, colour, 4);
        let name = obj.food_class().map_or("?", FoodClass::name);
        overlay::label(
            &mut out,
            [f64::from(obj.bbox_px[0]), f64::from(obj.bbox_px[1]) - 16.0],
            &format!("{name} {:.2}", obj.confidence),
            Rgb([255, 255, 255]),
            14.0,
        );
    }
    out
}

fn trace_panels(samples: &[TraceSample]) -> Vec<Panel> {
    vec![
        Panel::Lines {
            title: "TCP height above the board".to_string(),
            x_label: "time (s)".to_string(),
            y_label: "height (mm)".to_string(),
            log_x: false,
            series: vec![Series {
                name: "TCP".to_string(),
                points: samples
                    .iter()
                    .map(|s| (s.time_s, s.tcp_height_m * 1e3))
                    .collect(),
            }],
        },
        Panel::Lines {
            title: "contact force (estimated, base z)".to_string(),
            x_label: "time (s)".to_string(),
            y_label: "force (N)".to_string(),
            log_x: false,
            series: vec![Series {
                name: "F_z".to_string(),
                points: samples.iter().map(|s| (s.time_s, s.force_z_n)).collect(),
            }],
        },
    ]
}

fn html(
    outcome: &TaskOutcome,
    prompt: &str,
    captions: &[Caption],
    final_board: bool,
    extra_html: &str,
) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>RoboChop run</title>\
         <style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}img{{max-width:100%}}\
         table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:4px 8px}}\
         .ok{{color:#070}}.bad{{color:#a00}}</style></head><body>"
    );
    let _ = write!(
        h,
        "<h1>RoboChop run</h1><p>Goal: <b>{}</b></p><p class=\"{}\">{}</p>",
        escape(prompt),
        if outcome.success { "ok" } else { "bad" },
        if outcome.success {
            "Success: every goal reached (judged from the plant's ground truth)."
        } else {
            "Not successful (judged from the plant's ground truth)."
        }
    );
    let _ = write!(
        h,
        "<table><tr><th>food</th><th>target</th><th>on the board</th><th>last observed</th></tr>"
    );
    let cell = |counts: &[crate::cmd::run_task::Count], food: &str| {
        counts
            .iter()
            .find(|c| c.food == food)
            .map_or_else(|| "?".to_string(), |c| c.count.to_string())
    };
    for g in &outcome.goals {
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            g.food.name(),
            g.pieces,
            cell(&outcome.true_counts, g.food.name()),
            cell(&outcome.observed_counts, g.food.name())
        );
    }
    let a = &outcome.actions;
    let _ = write!(
        h,
        "</table><p>{} observations, {} cuts, {} pushes, {} disturbs; {:.1} s of plant time, {:.1} s wall clock.</p>",
        a.observe, a.cut, a.push, a.disturb, outcome.sim_time_s, outcome.wall_time_s
    );
    if let Some(e) = &outcome.error {
        let _ = write!(h, "<p class=\"bad\">Stopped: {}</p>", escape(e));
    }
    h.push_str(extra_html);
    if final_board {
        h.push_str("<h2>Final board</h2><img src=\"final_board.png\">");
    }
    let _ = write!(
        h,
        "<h2>TCP height and contact force</h2><img src=\"trace.png\">\
         <h2>Observations</h2><p>Masks tinted by food, centroids, white = even cut line, blue = long cut line; \
         red = the planned cut, yellow box = blade footprint (cut), magenta = footprint with collisions and push arrows.</p>"
    );
    for c in captions {
        match &c.file {
            Some(file) => {
                let _ = write!(
                    h,
                    "<figure><img src=\"{file}\"><figcaption>{}</figcaption></figure>",
                    escape(&c.text)
                );
            }
            None => {
                let _ = write!(h, "<p>{}</p>", escape(&c.text));
            }
        }
    }
    let _ = write!(
        h,
        "<p>Files: <a href=\"run_record.jsonl\">run_record.jsonl</a> (every step), <a href=\"summary.json\">summary.json</a>.</p></body></html>"
    );
    h
}

/// `s` safe inside HTML text.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_foods_vision_miscounted_are_named() {
        let mut apple = DetectedObject::default();
        apple.set_food_class(FoodClass::Apple);
        let mut seen = Detections::new(1, 0.0);
        seen.push(apple).expect("fits");
        let truth = |apples: usize| GroundTruth {
            time_s: 0.0,
            pieces: Vec::new(),
            counts: FoodClass::ALL
                .iter()
                .map(|&f| (f, if f == FoodClass::Apple { apples } else { 0 }))
                .collect(),
        };
        assert_eq!(miscounts_text(&seen, &truth(1)), "");
        assert_eq!(miscounts_text(&seen, &truth(2)), "2 apple (1 seen)");
    }

    #[test]
    fn a_square_is_tinted_inside_only() {
        let mut img = RgbImage::from_pixel(20, 20, Rgb([0, 0, 0]));
        tint_polygon(
            &mut img,
            &[[5.0, 5.0], [15.0, 5.0], [15.0, 15.0], [5.0, 15.0]],
            Rgb([200, 100, 0]),
            0.5,
        );
        assert_eq!(img.get_pixel(10, 10).0, [100, 50, 0]);
        assert_eq!(img.get_pixel(2, 10).0, [0, 0, 0]);
        assert_eq!(img.get_pixel(10, 17).0, [0, 0, 0]);
        // A polygon reaching past the image is clipped, not a panic.
        tint_polygon(
            &mut img,
            &[[-5.0, -5.0], [40.0, -5.0], [40.0, 40.0]],
            Rgb([255, 255, 255]),
            1.0,
        );
        assert_eq!(img.get_pixel(19, 5).0, [255, 255, 255]);
        assert_eq!(img.get_pixel(0, 19).0, [0, 0, 0]);
    }
}
