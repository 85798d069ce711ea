//! `components` (the paper's Table I): per-component success of one "chop
//! the target in half" task on random cluttered scenes of the paper's two-
//! and three-food sets, judged from the run record beside ground-truth
//! snapshots taken at every observation ([`judge`]); the table is written
//! by [`table`].

mod judge;
mod table;

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Result;
use indicatif::ProgressBar;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_rt::planner::goals::{CutStyle, Goal, MAX_PIECES};
use robochop_rt::planner::loop_config::LoopConfig;
use robochop_shared::food::FoodClass;
use robochop_vision::config::VisionHostConfig;
use serde::Serialize;

use super::probe::{MATCH_IOU, MIN_VISIBLE_PX, SEGMENT_IOU, VisionCheck, run_probe};
use super::scenes::random_scene_with_food;
use super::{
    ExperimentsArgs, Rate, Setup, Suite, SuiteOutputs, derive_seed, say, style_name, write_outputs,
};
use crate::cmd::run_task::{Actions, Failures, TaskSpec};
use crate::output::progress_bar;
use crate::plots::Panel;
use judge::judge_record;
use table::{PAPER_THREE, PAPER_TWO, components_markdown};

/// One components trial: the task and every judgement.
#[derive(Debug, Clone, Serialize)]
pub struct ComponentTrial {
    /// Class set: "two-food" or "three-food".
    pub set: &'static str,
    /// Trial number, from 1.
    pub trial: usize,
    /// Scene and plant seed.
    pub seed: u64,
    /// Objects on the board.
    pub objects: usize,
    /// The goal (the target food's count plus one).
    pub goal: Goal,
    /// The task reached its goal (ground truth).
    pub task_success: bool,
    /// The first observation's vision check.
    pub vision: Option<VisionCheck>,
    /// Run level: per-food observed count equals the visible count.
    pub detection_ok: Option<bool>,
    /// Run level: every visible piece segmented at IoU >= 0.75.
    pub segmentation_ok: Option<bool>,
    /// Cut plans whose cut point lies inside a true piece of the food.
    pub cut_plans: Rate,
    /// Refusals the truth backs (no piece of the food, or the largest true
    /// piece's half below the minimum area); refusals on thickness are not
    /// judged.
    pub refusals: Rate,
    /// Decisions whose colliding set matches the true overlaps.
    pub collision_checks: Rate,
    /// Cuts that reached the board and raised the true count.
    pub cuts: Rate,
    /// Pushes that cleared the footprint (neighbour) or moved the target at
    /// least half the planned shift (wall).
    pub pushes: Rate,
    /// Disturbs after which more pieces of the food were seen.
    pub disturbs: Rate,
    /// Actions run.
    pub actions: Actions,
    /// Why the loop stopped early.
    pub error: Option<String>,
}

impl ComponentTrial {
    /// The trial's line on stderr.
    fn line(&self) -> String {
        format!(
            "components {} #{}: {} objects, {} -> {} {}: task {}; detection {}, segmentation {}, \
                 plans {}, collisions {}, cuts {}, pushes {}, disturbs {}",
            self.set,
            self.trial,
            self.objects,
            self.goal.food.name(),
            self.goal.pieces,
            style_name(self.goal.style),
            if self.task_success {
                "success"
            } else {
                "FAILED"
            },
            ok_word(self.detection_ok),
            ok_word(self.segmentation_ok),
            short(&Rate::sum(self.cut_plans, self.refusals)),
            short(&self.collision_checks),
            short(&self.cuts),
            short(&self.pushes),
            short(&self.disturbs),
        )
    }
}

/// Aggregates of one class set.
#[derive(Debug, Clone, Serialize, Default)]
pub struct ComponentSummary {
    /// "two-food" or "three-food".
    pub set: &'static str,
    /// Foods drawn from.
    pub foods: Vec<&'static str>,
    /// Trials.
    pub trials: usize,
    /// Run level: observed count per food == visible count (first observation).
    pub detection_run: Rate,
    /// Object level: visible pieces matched by a same-food mask at IoU >= 0.5.
    pub detection_object: Rate,
    /// Run level: every visible piece segmented at IoU >= 0.75.
    pub segmentation_run: Rate,
    /// Object level: matched pieces at IoU >= 0.75.
    pub segmentation_object: Rate,
    /// Mean IoU of matched pieces.
    pub mean_iou: Option<f64>,
    /// Run level: every cut plan on a true piece of the food and every
    /// judged refusal backed by the truth (runs with a plan or refusal).
    pub cut_planning_run: Rate,
    /// Run level: every collision check right (runs with a decision).
    pub collision_run: Rate,
    /// Per decision.
    pub collision_decisions: Rate,
    /// Per cut action.
    pub cut_actions: Rate,
    /// Per push action.
    pub push_actions: Rate,
    /// Per disturb action.
    pub disturb_actions: Rate,
    /// Tasks that reached their goal.
    pub task_success: Rate,
}

impl ComponentSummary {
    /// The summary of class set `set` of `foods` from its trials.
    fn of(set: &'static str, foods: &[FoodClass], trials: &[ComponentTrial]) -> Self {
        let mut s = ComponentSummary {
            set,
            foods: foods.iter().map(|f| f.name()).collect(),
            trials: trials.len(),
            ..ComponentSummary::default()
        };
        let mut ious = Vec::new();
        for t in trials {
            s.add(t, &mut ious);
        }
        s.mean_iou = (!ious.is_empty()).then(|| ious.iter().sum::<f64>() / ious.len() as f64);
        s
    }

    /// Adds one trial; its matched pieces' IoUs go to `ious`.
    fn add(&mut self, t: &ComponentTrial, ious: &mut Vec<f64>) {
        let sum = Rate::sum;
        if let Some(ok) = t.detection_ok {
            self.detection_run.add(ok);
        }
        if let Some(ok) = t.segmentation_ok {
            self.segmentation_run.add(ok);
        }
        if let Some(v) = &t.vision {
            self.detection_object =
                sum(self.detection_object, Rate::of(v.detected, v.visible_total));
            self.segmentation_object =
                sum(self.segmentation_object, Rate::of(v.segmented, v.detected));
            ious.extend(v.ious.iter().copied());
        }
        let planning = sum(t.cut_plans, t.refusals);
        if planning.judged > 0 {
            self.cut_planning_run
                .add(planning.succeeded == planning.judged);
        }
        if t.collision_checks.judged > 0 {
            self.collision_run
                .add(t.collision_checks.succeeded == t.collision_checks.judged);
        }
        self.collision_decisions = sum(self.collision_decisions, t.collision_checks);
        self.cut_actions = sum(self.cut_actions, t.cuts);
        self.push_actions = sum(self.push_actions, t.pushes);
        self.disturb_actions = sum(self.disturb_actions, t.disturbs);
        self.task_success.add(t.task_success);
    }
}

/// `components` results.
#[derive(Debug, Clone, Serialize)]
pub struct ComponentsResult {
    /// How it ran.
    #[serde(flatten)]
    pub setup: Setup,
    /// Two-food and three-food summaries.
    pub sets: Vec<ComponentSummary>,
    /// Every trial.
    pub trials: Vec<ComponentTrial>,
    /// How each component is judged.
    pub method: Vec<String>,
    /// What is not judged, and why.
    pub left_out: Vec<String>,
}

/// One of the paper's class sets: its name, foods and trial count.
struct ClassSet {
    name: &'static str,
    foods: Vec<FoodClass>,
    trials: usize,
}

/// The suite while it runs.
struct Components<'a> {
    args: &'a ExperimentsArgs,
    vision: &'a VisionHostConfig,
    loop_config: LoopConfig,
    bar: ProgressBar,
}

impl Components<'_> {
    /// Trial `t` (from 0) of class set `si`; none when the scene holds no
    /// food of the set.
    fn trial(&self, si: usize, set: &ClassSet, t: usize) -> Result<Option<ComponentTrial>> {
        let seed = derive_seed(
            self.args.seed,
            &[Suite::Components.tag(), si as u64, t as u64],
        );
        let scene = random_scene_with_food(seed, &set.foods);
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(seed, &[0x7A59]));
        let present: Vec<FoodClass> = set
            .foods
            .iter()
            .copied()
            .filter(|f| scene.objects.iter().any(|o| o.food == *f))
            .collect();
        let Some(&food) = present.get(rng.random_range(0..present.len().max(1))) else {
            return Ok(None);
        };
        let count = scene.objects.iter().filter(|o| o.food == food).count() as u32;
        let style = if rng.random_bool(0.5) {
            CutStyle::Even
        } else {
            CutStyle::Long
        };
        let goal = Goal {
            food,
            pieces: (count + 1).min(MAX_PIECES),
            style,
        };
        let spec = TaskSpec {
            scene,
            goals: vec![goal],
            seed,
            failures: Failures::All,
            vision: self.vision.clone(),
            loop_config: self.loop_config,
        };
        let mut events = Vec::new();
        let (o, probe) = run_probe(&spec, &mut events)?;
        let final_truth = probe.inner.plant().truth();
        let judged = judge_record(&events, &probe.snapshots, &final_truth, &self.loop_config);
        let vision_check = probe.vision.clone();
        let trial = ComponentTrial {
            set: set.name,
            trial: t + 1,
            seed,
            objects: spec.scene.objects.len(),
            goal,
            task_success: o.success,
            detection_ok: vision_check.as_ref().map(|v| v.visible == v.observed),
            segmentation_ok: vision_check
                .as_ref()
                .map(|v| v.segmented == v.visible_total),
            vision: vision_check,
            cut_plans: judged.cut_plans,
            refusals: judged.refusals,
            collision_checks: judged.collision_checks,
            cuts: judged.cuts,
            pushes: judged.pushes,
            disturbs: judged.disturbs,
            actions: o.actions,
            error: o.error.clone(),
        };
        say(&self.bar, trial.line());
        self.bar.inc(1);
        Ok(Some(trial))
    }

    /// Every trial of class set `si`.
    fn class_set(&self, si: usize, set: &ClassSet) -> Result<Vec<ComponentTrial>> {
        let mut trials = Vec::new();
        for t in 0..set.trials {
            trials.extend(self.trial(si, set, t)?);
        }
        Ok(trials)
    }
}

/// Runs the suite and writes its outputs.
pub(super) fn run(
    args: &ExperimentsArgs,
    vision: &VisionHostConfig,
    dir: &Path,
) -> Result<ExitCode> {
    let t0 = Instant::now();
    let sets = [
        ClassSet {
            name: "two-food",
            foods: vec![FoodClass::Apple, FoodClass::Cucumber],
            trials: args.trials.unwrap_or(25),
        },
        ClassSet {
            name: "three-food",
            foods: FoodClass::ALL.to_vec(),
            trials: args.trials.unwrap_or(10),
        },
    ];
    let suite = Components {
        args,
        vision,
        loop_config: LoopConfig::default(),
        bar: progress_bar(sets.iter().map(|s| s.trials).sum(), "components"),
    };
    let mut all = Vec::new();
    let mut summaries = Vec::new();
    for (si, set) in sets.iter().enumerate() {
        let trials = suite.class_set(si, set)?;
        summaries.push(ComponentSummary::of(set.name, &set.foods, &trials));
        all.extend(trials);
    }
    suite.bar.finish_and_clear();
    let result = ComponentsResult {
        setup: Setup::new(Suite::Components, args.seed, t0.elapsed().as_secs_f64()),
        sets: summaries,
        trials: all,
        method: method(),
        left_out: left_out(),
    };
    write_outputs(
        args,
        dir,
        Suite::Components,
        &result,
        &SuiteOutputs {
            markdown: &components_markdown(args, &result),
            chart_title: "robochop experiments: components",
            panels: &panels(&result),
        },
    )
}

/// How each component is judged.
fn method() -> Vec<String> {
    vec![
        format!(
            "Vision detection (paper: YOLO): run level, the loop's per-food count at the first \
             observation equals the number of true pieces with at least {MIN_VISIBLE_PX} visible \
             pixels; object level, visible pieces matched by a detection of the right food whose \
             mask has IoU >= {MATCH_IOU} with the rendered instance mask. Our row judges the whole \
             pipeline (detector, segmenter, label-and-merge), not the detector alone."
        ),
        format!(
            "Segmentation (paper: SAM): mask IoU against the plant's rendered instance mask of the \
             same frame pose; object level, matched pieces with IoU >= {SEGMENT_IOU}; run level, \
             every visible piece so segmented (a missed piece fails the run)."
        ),
        "Cut planning: every planned cut point lies inside a true piece of the goal's food at \
         that instant, and every refusal the truth can judge is backed by it (no piece of the \
         food, or half the largest true piece below the minimum area)."
            .to_string(),
        "Collision detection: per decision, the true pieces the colliding detections map to equal \
         the true pieces (other than the target and pieces stuck to it) whose outline overlaps \
         the decision's blade footprint (margin included), from the truth snapshot at the \
         observation the decision was planned on; a colliding detection that maps to no true \
         piece is a failure."
            .to_string(),
        "Cut action: per cut, the blade reached the board and the food's true count rose by the \
         next observation. Push: per push, the pushed piece (by identity) no longer overlaps the \
         footprint at the next observation (wall pushes: the target moved at least half the \
         planned shift). Disturb: per disturb, more pieces of the food seen at the next \
         observation than before it."
            .to_string(),
        "Truth snapshots come from a LoopIo wrapper that reads the plant after each observation \
         has been handed to the loop; the loop never sees them."
            .to_string(),
    ]
}

/// What is not judged, and why.
fn left_out() -> Vec<String> {
    vec![
        "The paper's split of vision into YOLO and SAM rows: here detection and segmentation are \
         judged on the whole pipeline's output (a mask the detector never boxed counts against \
         detection)."
            .to_string(),
        "Cut angle correctness (even/long against the true principal axis): not judged."
            .to_string(),
        "Refusals bound by the minimum thickness, and 'the cut line misses the outline' \
         refusals: the truth has no thickness-across-the-cut to compare with."
            .to_string(),
        "The wall check of the footprint: not judged against truth.".to_string(),
        "Vision at later observations: only the first observation is scored.".to_string(),
        "Collision checks where the cut's target maps to no true piece: not judged.".to_string(),
        "Polygon overlap uses a separating-axis test, exact for convex outlines; concave true \
         outlines are treated as their convex hull."
            .to_string(),
    ]
}

/// The suite's chart: one panel per class set, ours and the paper's.
fn panels(result: &ComponentsResult) -> Vec<Panel> {
    let labels = [
        "detect",
        "segment",
        "cut plan",
        "collision",
        "cut",
        "push",
        "disturb",
    ];
    result
        .sets
        .iter()
        .zip([&PAPER_TWO, &PAPER_THREE])
        .map(|(s, p)| Panel::Bars {
            title: format!(
                "{}: run-level / per-action success (log axis; 0 % and '-' not drawn)",
                s.set
            ),
            y_label: "success, %".to_string(),
            categories: labels.iter().map(|l| (*l).to_string()).collect(),
            series: vec![
                (
                    "ours".to_string(),
                    vec![
                        s.detection_run.percent(),
                        s.segmentation_run.percent(),
                        s.cut_planning_run.percent(),
                        s.collision_run.percent(),
                        s.cut_actions.percent(),
                        s.push_actions.percent(),
                        s.disturb_actions.percent(),
                    ],
                ),
                ("paper".to_string(), p.percents()),
            ],
        })
        .collect()
}

/// A rate as "succeeded/judged", "-" when nothing was judged.
fn short(r: &Rate) -> String {
    if r.judged == 0 {
        "-".to_string()
    } else {
        format!("{}/{}", r.succeeded, r.judged)
    }
}

fn ok_word(v: Option<bool>) -> &'static str {
    match v {
        Some(true) => "ok",
        Some(false) => "MISSED",
        None => "-",
    }
}
