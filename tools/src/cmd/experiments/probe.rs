//! The lockstep I/O wrapped for scoring: after each observation has been
//! handed to the loop it keeps a ground-truth snapshot, and at the first
//! one it judges the vision's masks against the rendered instance masks.
//! Everything kept is read only after the run; the loop sees only what the
//! lockstep I/O gives it.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;

use anyhow::Result;
use robochop_hil::camera::{Renderer, Variation};
use robochop_hil::truth::GroundTruth;
use robochop_rt::executor::SkillResult;
use robochop_rt::planner::chop_loop::{ChopLoop, LoopIo, LoopIoError};
use robochop_rt::planner::run_record::RunEvent;
use robochop_shared::food::FoodClass;
use robochop_shared::messages::{Detections, SkillRequest};
use robochop_vision::mask_geometry::BinaryMask;
use serde::Serialize;

use crate::cmd::run_task::{TaskOutcome, TaskSpec, counts, judge};
use crate::lockstep_io::LockstepIo;
use crate::output::BadInput;

/// Smallest visible area, pixels, for a true piece to count as visible.
pub(super) const MIN_VISIBLE_PX: u32 = 100;
/// Mask IoU at which a detection matches a true piece.
pub(super) const MATCH_IOU: f64 = 0.5;
/// Mask IoU at which a matched piece counts as well segmented.
pub(super) const SEGMENT_IOU: f64 = 0.75;

/// What the truth said at one observation.
pub(super) struct Snapshot {
    /// The board's truth right after the observation was made.
    pub(super) truth: GroundTruth,
}

/// The first observation's vision judgement.
#[derive(Debug, Clone, Default, Serialize)]
pub struct VisionCheck {
    /// True pieces with at least [`MIN_VISIBLE_PX`] visible pixels, per food.
    pub visible: BTreeMap<&'static str, u32>,
    /// Pieces per food the loop counted.
    pub observed: BTreeMap<&'static str, u32>,
    /// Visible pieces matched by a detection of the right food (IoU >= 0.5).
    pub detected: u32,
    /// Visible pieces.
    pub visible_total: u32,
    /// Matched pieces whose mask IoU is at least 0.75.
    pub segmented: u32,
    /// Mask IoU of each matched piece.
    pub ious: Vec<f64>,
}

/// The vision's masks of the first observation, per detected object: its
/// food (if labelled) and its mask.
type Masks = Vec<(Option<FoodClass>, BinaryMask)>;

/// Shared between the observation hook and the probe.
#[derive(Default)]
struct FirstMasks {
    masks: Option<Masks>,
}

/// The lockstep I/O with a ground-truth snapshot after every observation,
/// kept for scoring after the run; the loop sees only what `inner` gives.
pub(super) struct Probe<'a> {
    /// The lockstep I/O the loop runs on.
    pub(super) inner: LockstepIo<'a>,
    renderer: Renderer,
    first: Rc<RefCell<FirstMasks>>,
    /// The truth at each observation, by frame sequence.
    pub(super) snapshots: BTreeMap<u64, Snapshot>,
    /// The first observation's vision judgement.
    pub(super) vision: Option<VisionCheck>,
}

impl VisionCheck {
    /// Counts per food of the detections the loop got.
    fn with_observed(d: &Detections) -> Self {
        let mut check = VisionCheck::default();
        for f in FoodClass::ALL {
            check.visible.insert(f.name(), 0);
            check.observed.insert(
                f.name(),
                d.objects()
                    .iter()
                    .filter(|o| o.food_class() == Some(f))
                    .count() as u32,
            );
        }
        check
    }

    /// Scores the vision's best mask of `food` against one visible true
    /// piece's rendered mask.
    fn score_piece(&mut self, masks: &Masks, food: FoodClass, truth: &BinaryMask) {
        *self.visible.entry(food.name()).or_insert(0) += 1;
        self.visible_total += 1;
        let best = masks
            .iter()
            .filter(|(f, m)| {
                *f == Some(food) && m.width() == truth.width() && m.height() == truth.height()
            })
            .map(|(_, m)| m.iou(truth))
            .fold(0.0f64, f64::max);
        if best >= MATCH_IOU {
            self.detected += 1;
            self.ious.push(best);
            if best >= SEGMENT_IOU {
                self.segmented += 1;
            }
        }
    }
}

impl Probe<'_> {
    fn judge_first_vision(&mut self, d: &Detections) {
        let Some(masks) = self.first.borrow_mut().masks.take() else {
            return;
        };
        let plant = self.inner.plant();
        let cfg = plant.config();
        let board_t_camera = cfg
            .cell
            .camera
            .board_t_camera(&cfg.cell.board, &plant.base_t_flange());
        let scene = plant.render_scene();
        let r = self.renderer.render(
            &scene,
            &board_t_camera,
            &cfg.cell.camera.intrinsics,
            &Variation::default(),
        );
        let mut check = VisionCheck::with_observed(d);
        for s in r.instance_stats() {
            if s.area_px < MIN_VISIBLE_PX {
                continue;
            }
            let Some(&food) = r.classes.get(s.index) else {
                continue;
            };
            let Ok(id) = u16::try_from(s.index + 1) else {
                continue;
            };
            let Some(truth) = BinaryMask::from_instance(r.width, r.height, &r.instance, id) else {
                continue;
            };
            check.score_piece(&masks, food, &truth);
        }
        self.vision = Some(check);
    }
}

impl LoopIo for Probe<'_> {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        let d = self.inner.observe()?;
        if self.vision.is_none() {
            self.judge_first_vision(&d);
        }
        self.snapshots.insert(
            d.frame_sequence,
            Snapshot {
                truth: self.inner.plant().truth(),
            },
        );
        Ok(d)
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        self.inner.run_skill(request)
    }
}

/// Runs one task with the probe; the record goes to `events`.
pub(super) fn run_probe(
    spec: &TaskSpec,
    events: &mut Vec<RunEvent>,
) -> Result<(TaskOutcome, Probe<'static>)> {
    let (mut inner, board) = crate::cmd::run_task::lockstep_io_for(spec)?;
    let first = Rc::new(RefCell::new(FirstMasks::default()));
    let hook_first = Rc::clone(&first);
    let mut taken = false;
    inner.on_observation(Box::new(move |obs| {
        if !taken {
            taken = true;
            hook_first.borrow_mut().masks = Some(
                obs.result
                    .objects
                    .iter()
                    .map(|o| (o.food, o.mask.clone()))
                    .collect(),
            );
        }
    }));
    let mut probe = Probe {
        inner,
        renderer: Renderer::new(),
        first,
        snapshots: BTreeMap::new(),
        vision: None,
    };
    let chop = ChopLoop::new(spec.loop_config, board).map_err(|e| BadInput(e.to_string()))?;
    let result = chop.run(&spec.goals, &mut probe, events);
    let truth = probe.inner.plant().truth();
    let (report, error) = match result {
        Ok(r) => (Some(r), None),
        Err(e) => (None, Some(e.to_string())),
    };
    let mut outcome = judge(
        &spec.goals,
        Some(counts(|f| truth.count(f) as u32)),
        report,
        error,
    );
    outcome.sim_time_s = probe.inner.time_s();
    Ok((outcome, probe))
}
