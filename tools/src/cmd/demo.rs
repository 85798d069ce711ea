//! `robochop demo`: the whole system on a cluttered board, from a one-line
//! goal, with a run folder a person can look at.
//!
//! The run folder holds an annotated picture per observation (masks tinted
//! by food, centroids, the planned cut line, the blade footprint, push
//! arrows), the final board, plots of TCP height and contact force, the run
//! record (JSON lines, replayable with `read_record`), `summary.json` and
//! `index.html`, which shows it all.

use std::cell::RefCell;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::rc::Rc;

use anyhow::{Context, Result};
use clap::Args;
use image::{Rgb, RgbImage};
use nalgebra::Point3;
use robochop_rt::planner::loop_config::LoopConfig;
use robochop_rt::planner::run_record::{JsonLinesSink, RecordError, RecordSink, RunEvent};
use robochop_vision::board_projection::{BoardProjector, pose_from_column_major};
use robochop_vision::calibration::Calibration;
use robochop_vision::config::resolve_path;
use robochop_vision::overlay;

use super::run_task::{self, TaskOutcome, TaskSpec};
use crate::lockstep_io::{Observation, TraceSample};
use crate::output::print_json;
use crate::plots::{self, Panel, Series};

/// The goal the bare command chops.
pub const DEFAULT_PROMPT: &str = "cut the apples into 4 pieces and the carrot into 2 long pieces";
/// The scene the bare command uses.
pub const DEFAULT_SCENE: &str = "hil-tests/scenes/cluttered.toml";

/// Arguments of `robochop demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// The goal.
    #[arg(long, default_value = DEFAULT_PROMPT)]
    prompt: String,
    /// Scene file (TOML).
    #[arg(long, default_value = DEFAULT_SCENE)]
    scene: PathBuf,
    /// Everything in one process in simulated time.
    #[arg(long)]
    lockstep: bool,
    /// Run folder (default: runs/demo-<time>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seed of the plant's random effects.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// vision-host TOML configuration.
    #[arg(long)]
    vision_config: Option<PathBuf>,
    /// Print the summary as JSON on the last line of stdout.
    #[arg(long)]
    json: bool,
}

/// Writes the run folder as the run goes.
struct RunFolder {
    dir: PathBuf,
    projector: BoardProjector,
    /// The latest observation, drawn, waiting for its decision.
    pending: Option<(usize, RgbImage, [f64; 16])>,
    observations: usize,
    captions: Vec<(String, String)>,
    record: JsonLinesSink<std::io::BufWriter<std::fs::File>>,
    last_image: Option<RgbImage>,
    error: Option<String>,
}

impl RunFolder {
    fn on_observation(&mut self, o: &Observation) {
        self.flush();
        self.observations += 1;
        let drawn = overlay::draw_scene(&o.image, &o.result);
        let counts: Vec<String> = robochop_shared::food::FoodClass::ALL
            .iter()
            .map(|f| {
                let n = o
                    .detections
                    .objects()
                    .iter()
                    .filter(|d| d.food_class() == Some(*f))
                    .count();
                format!("{n} {}", f.name())
            })
            .collect();
        eprintln!(
            "  observation {} at t = {:.1} s: {} ({:.0} ms vision)",
            self.observations,
            o.time_s,
            counts.join(", "),
            o.result.timings.total.as_secs_f64() * 1e3
        );
        self.captions.push((
            format!("observation_{:02}.png", self.observations),
            format!(
                "Observation {} at t = {:.1} s: {}",
                self.observations,
                o.time_s,
                counts.join(", ")
            ),
        ));
        self.last_image = Some(o.image.clone());
        self.pending = Some((self.observations, drawn, o.header.o_t_ee_at_capture));
    }

    fn to_px(&self, pose: &[f64; 16], xy: [f64; 2]) -> Option<[f64; 2]> {
        let o_t_ee = pose_from_column_major(pose).ok()?;
        self.projector
            .board_to_pixel(&Point3::new(xy[0], xy[1], 0.0), &o_t_ee)
    }

    fn on_event(&mut self, e: &RunEvent) {
        match e {
            RunEvent::Decision(d) => {
                let Some((_, mut img, pose)) = self.pending.take() else {
                    return;
                };
                let corners: Vec<[f64; 2]> = d
                    .footprint
                    .corners_board_m
                    .iter()
                    .filter_map(|c| self.to_px(&pose, *c))
                    .collect();
                let colour = match d.decision {
                    robochop_rt::planner::run_record::Decision::Cut => Rgb([255, 255, 0]),
                    robochop_rt::planner::run_record::Decision::Push => Rgb([255, 80, 255]),
                    robochop_rt::planner::run_record::Decision::GiveUp => Rgb([255, 0, 0]),
                };
                if corners.len() == 4 {
                    overlay::polygon_outline(&mut img, &corners, colour, 2);
                }
                if let (Some(a), Some(b)) = (
                    self.to_px(&pose, d.cut.chord_board_m[0]),
                    self.to_px(&pose, d.cut.chord_board_m[1]),
                ) {
                    overlay::thick_line(&mut img, a, b, Rgb([255, 0, 0]), 3);
                }
                for p in &d.pushes {
                    if let (Some(a), Some(b)) = (
                        self.to_px(&pose, p.start_board_m),
                        self.to_px(&pose, p.end_board_m),
                    ) {
                        overlay::arrow(&mut img, a, b, Rgb([255, 80, 255]), 12.0);
                    }
                }
                overlay::label(
                    &mut img,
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
                eprintln!(
                    "    plan: {:?} the {} at ({:.3}, {:.3}) m, {:.0} deg{}",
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
                );
                self.pending = Some((self.observations, img, pose));
            }
            RunEvent::Action(a) => {
                eprintln!(
                    "    {}: {} -> {}",
                    a.kind,
                    a.purpose,
                    if a_ok(a) { "done" } else { "failed" }
                );
            }
            RunEvent::Note(n) => eprintln!("    note ({}): {:?}", n.food.name(), n.note),
            _ => {}
        }
    }

    fn flush(&mut self) {
        if let Some((k, img, _)) = self.pending.take() {
            let path = self.dir.join(format!("observation_{k:02}.png"));
            if let Err(e) = img.save(&path) {
                self.error
                    .get_or_insert(format!("writing {}: {e}", path.display()));
            }
        }
    }
}

fn a_ok(a: &robochop_rt::planner::run_record::ActionRecord) -> bool {
    a.result.as_ref().is_some_and(|r| r.state == "Done")
}

/// Shares the run folder between the observation hook and the record sink.
struct Shared(Rc<RefCell<RunFolder>>);

impl RecordSink for Shared {
    fn record(&mut self, event: &RunEvent) -> Result<(), RecordError> {
        let mut f = self.0.borrow_mut();
        f.on_event(event);
        f.record.record(event)
    }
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

fn html(outcome: &TaskOutcome, prompt: &str, captions: &[(String, String)]) -> String {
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
    for g in &outcome.goals {
        let t = outcome
            .true_counts
            .iter()
            .find(|c| c.food == g.food.name())
            .map_or(0, |c| c.count);
        let o = outcome
            .observed_counts
            .iter()
            .find(|c| c.food == g.food.name())
            .map_or(0, |c| c.count);
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{t}</td><td>{o}</td></tr>",
            g.food.name(),
            g.pieces
        );
    }
    let a = &outcome.actions;
    let _ = write!(
        h,
        "</table><p>{} observations, {} cuts, {} pushes, {} disturbs; {:.1} s simulated, {:.1} s wall clock.</p>",
        a.observe, a.cut, a.push, a.disturb, outcome.sim_time_s, outcome.wall_time_s
    );
    if let Some(e) = &outcome.error {
        let _ = write!(h, "<p class=\"bad\">Stopped: {}</p>", escape(e));
    }
    let _ = write!(
        h,
        "<h2>Final board</h2><img src=\"final_board.png\"><h2>TCP height and contact force</h2><img src=\"trace.png\">\
         <h2>Observations</h2><p>Masks tinted by food, centroids, white = even cut line, blue = long cut line; \
         red = the planned cut, yellow box = blade footprint (cut), magenta = footprint with collisions and push arrows.</p>"
    );
    for (file, caption) in captions {
        let _ = write!(
            h,
            "<figure><img src=\"{file}\"><figcaption>{}</figcaption></figure>",
            escape(caption)
        );
    }
    let _ = write!(
        h,
        "<p>Files: <a href=\"run_record.jsonl\">run_record.jsonl</a> (every step), <a href=\"summary.json\">summary.json</a>.</p></body></html>"
    );
    h
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn default_out() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("demo-{secs}"))
}

/// Runs `robochop demo`.
pub fn run(args: &DemoArgs) -> Result<ExitCode> {
    let scene_path = resolve_path(&args.scene);
    let scene = run_task::load_scene(&scene_path)?;
    let goals = run_task::goals_of(&args.prompt)?;
    let dir = args.out.clone().unwrap_or_else(default_out);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    if !args.lockstep {
        eprintln!(
            "robochop demo: the three-process demo (plant-sim, rt-controller, vision-host over iceoryx2) \
             is not built yet; running everything in one process in simulated time (--lockstep)"
        );
    }
    eprintln!(
        "robochop demo: \"{}\" on {}",
        args.prompt,
        scene_path.display()
    );
    let record_path = dir.join("run_record.jsonl");
    let file = std::fs::File::create(&record_path)
        .with_context(|| format!("creating {}", record_path.display()))?;
    let folder = Rc::new(RefCell::new(RunFolder {
        dir: dir.clone(),
        projector: Calibration::default().projector(),
        pending: None,
        observations: 0,
        captions: Vec::new(),
        record: JsonLinesSink::new(std::io::BufWriter::new(file)),
        last_image: None,
        error: None,
    }));
    let spec = TaskSpec {
        scene,
        goals,
        seed: args.seed,
        failures: run_task::Failures::All,
        vision: run_task::vision_config(args.vision_config.as_deref())?,
        loop_config: LoopConfig::default(),
    };
    let hook_folder = Rc::clone(&folder);
    let hook = Box::new(move |o: &Observation| hook_folder.borrow_mut().on_observation(o));
    let mut sink = Shared(Rc::clone(&folder));
    let (outcome, trace) = run_task::run_lockstep(&spec, Some(hook), &mut sink)?;
    drop(sink);
    let mut f = folder.borrow_mut();
    f.flush();
    if let Some(e) = f.error.take() {
        anyhow::bail!(e);
    }
    if let Some(img) = &f.last_image {
        img.save(dir.join("final_board.png"))
            .context("writing final_board.png")?;
    }
    plots::write_png(
        &dir.join("trace.png"),
        "TCP height and contact force",
        &trace_panels(&trace.samples),
        1100,
    )?;
    crate::output::write_json(&dir.join("summary.json"), &outcome)?;
    std::fs::write(
        dir.join("index.html"),
        html(&outcome, &args.prompt, &f.captions),
    )
    .context("writing index.html")?;
    eprintln!(
        "robochop demo: {}",
        if outcome.success {
            "success"
        } else {
            "not successful"
        }
    );
    for l in run_task::summary_lines(&outcome) {
        eprintln!("{l}");
    }
    eprintln!("run folder: {} (open index.html)", dir.display());
    if args.json {
        print_json(&outcome)?;
    }
    Ok(if outcome.refused {
        ExitCode::from(2)
    } else if outcome.success {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
