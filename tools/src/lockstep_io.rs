//! The chop loop's robot and vision in one process, in simulated time: the
//! controller against the plant in lockstep, and the vision pipeline on the
//! plant's camera frames.
//!
//! The loop sees what it would see over iceoryx2: skill results and
//! [`Detections`] built from rendered pixels by the real pipeline. The
//! plant's ground truth is read only by the caller, to judge the outcome.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use image::RgbImage;
use robochop_hil::lockstep::LockstepRig;
use robochop_hil::plant::Plant;
use robochop_hil::truth::GroundTruth;
use robochop_rt::config::ControllerConfig;
use robochop_rt::executor::CoreLink;
use robochop_rt::executor::SkillResult;
use robochop_rt::planner::chop_loop::{LoopIo, LoopIoError};
use robochop_rt::skills::SkillPlan;
use robochop_rt::skills::plan_for;
use robochop_rt::skills::session::{self, SkillRunner};
use robochop_rt::task::take_recovery;
use robochop_shared::messages::{Detections, FrameHeader, SkillRequest, SkillState};
use robochop_shared::model::PandaModel;
use robochop_vision::VisionPipeline;
use robochop_vision::board_projection::BoardProjector;
use robochop_vision::pipeline::SceneResult;
use robochop_vision::scene_detections::to_detections;

/// One observation as vision saw it: the frame, the pipeline's result and
/// the message the loop got, beside the plant's truth at the capture (for
/// the demo's record only; the loop never sees it).
pub struct Observation {
    /// The frame's header (capture pose and time, sequence).
    pub header: FrameHeader,
    /// The frame.
    pub image: RgbImage,
    /// The pipeline's result (masks, geometry, timings).
    pub result: SceneResult,
    /// What the loop received.
    pub detections: Detections,
    /// The board as it truly was when the frame was captured.
    pub truth: GroundTruth,
}

/// One control-cycle sample for the plots (every 10 ms).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct TraceSample {
    /// Simulated time, s.
    pub time_s: f64,
    /// TCP height above the board, m.
    pub tcp_height_m: f64,
    /// Estimated external force along base z, N: what the board and the
    /// produce push back with (positive while pressing down).
    pub force_z_n: f64,
}

/// What happens at each observation (the demo prints and saves it).
pub type ObservationHook<'a> = Box<dyn FnMut(&Observation) + 'a>;

/// Lockstep robot + in-process vision.
pub struct LockstepIo<'a> {
    rig: LockstepRig,
    model: PandaModel,
    pipeline: VisionPipeline,
    projector: BoardProjector,
    board_z_m: f64,
    /// Samples for the plots.
    pub trace: Vec<TraceSample>,
    on_observation: Option<ObservationHook<'a>>,
    /// Wall-clock time spent in vision, s.
    pub vision_wall_s: f64,
    /// Simulated seconds a skill may take before it is a timeout.
    pub skill_timeout_s: f64,
    stop: Option<&'a AtomicBool>,
    /// Robot errors cleared so far this task.
    robot_recoveries: u32,
}

impl<'a> LockstepIo<'a> {
    /// The rig on `plant` with `config`, vision `pipeline` and its
    /// calibration `projector`.
    pub fn new(
        plant: Plant,
        config: &ControllerConfig,
        pipeline: VisionPipeline,
        projector: BoardProjector,
    ) -> Self {
        let board_z_m = plant.config().cell.board.origin_in_base_m[2];
        let mut rig = LockstepRig::new(plant, config);
        rig.settle(0.3);
        LockstepIo {
            rig,
            model: config.model(),
            pipeline,
            projector,
            board_z_m,
            trace: Vec::new(),
            on_observation: None,
            vision_wall_s: 0.0,
            skill_timeout_s: 60.0,
            stop: None,
            robot_recoveries: 0,
        }
    }

    /// Every observation and skill from now on fails with
    /// [`LoopIoError::Interrupted`] once `stop` is set (a stop signal), so
    /// the loop ends and records why.
    pub fn stop_on(&mut self, stop: &'a AtomicBool) {
        self.stop = Some(stop);
    }

    /// Calls `hook` after every observation.
    pub fn on_observation(&mut self, hook: ObservationHook<'a>) {
        self.on_observation = Some(hook);
    }

    /// The plant (for its ground truth, after the run).
    pub fn plant(&self) -> &Plant {
        self.rig.plant()
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.rig.time_s()
    }

    fn run_plan(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        if self.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            return Err(LoopIoError::Interrupted);
        }
        let plan = plan_for(request, self.rig.context(), &self.model).ok_or_else(|| {
            LoopIoError::Backend {
                detail: format!("skill kind {} is not known", request.kind),
            }
        })?;
        let mut runner = RigRunner {
            rig: &mut self.rig,
            trace: &mut self.trace,
            board_z_m: self.board_z_m,
            timeout_s: self.skill_timeout_s,
            recoveries: &mut self.robot_recoveries,
        };
        let ctx = *runner.rig.context();
        let r = session::run_skill(&mut runner, &ctx, plan);
        Ok(r)
    }
}

impl LoopIo for LockstepIo<'_> {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        let r = self.run_plan(&SkillRequest::observe(0))?;
        if r.state != SkillState::Done {
            return Err(LoopIoError::ObserveMoveStopped {
                failure: r.failure,
                detail: r.detail,
            });
        }
        // Let the arm come to rest, as a camera exposure would need.
        self.rig.settle(0.1);
        let truth = self.rig.plant().truth();
        let frame = self.rig.plant_mut().capture();
        let header = frame.header;
        let image = RgbImage::from_raw(
            frame.render.width,
            frame.render.height,
            frame.render.rgb.clone(),
        )
        .ok_or_else(|| LoopIoError::Backend {
            detail: "the camera frame has the wrong size".to_string(),
        })?;
        let t0 = Instant::now();
        let result = self
            .pipeline
            .process(&image)
            .map_err(|e| LoopIoError::Backend {
                detail: format!("vision: {e}"),
            })?;
        let (detections, _) = to_detections(
            &result,
            &header,
            &self.projector,
            t0.elapsed().as_secs_f64(),
        )
        .map_err(|e| LoopIoError::Backend {
            detail: format!("vision: {e}"),
        })?;
        self.vision_wall_s += t0.elapsed().as_secs_f64();
        if let Some(hook) = self.on_observation.as_mut() {
            hook(&Observation {
                header,
                image,
                result,
                detections,
                truth,
            });
        }
        Ok(detections)
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        self.run_plan(request)
    }
}

/// The lockstep rig as the skill session's runner; every run's trace goes
/// into the plots.
struct RigRunner<'r> {
    rig: &'r mut LockstepRig,
    trace: &'r mut Vec<TraceSample>,
    board_z_m: f64,
    timeout_s: f64,
    /// The task's count of robot error recoveries.
    recoveries: &'r mut u32,
}

impl SkillRunner for RigRunner<'_> {
    type End = SkillResult;

    fn run_plan(&mut self, plan: SkillPlan) -> SkillResult {
        let board_z = self.board_z_m;
        let trace = &mut *self.trace;
        let mut k = 0u64;
        self.rig.run(plan, self.timeout_s, |v| {
            k += 1;
            if k.is_multiple_of(10) {
                trace.push(TraceSample {
                    time_s: v.state.time_s,
                    tcp_height_m: v.state.o_t_ee[14] - board_z,
                    force_z_n: v.state.o_f_ext_hat_k[2],
                });
            }
        })
    }

    fn result(end: &SkillResult) -> Option<&SkillResult> {
        Some(end)
    }

    fn stopped(&self) -> bool {
        self.rig.core().stopped().is_some()
    }

    /// As the deployed controller does (`robochop_rt::task`): a stop by a
    /// robot error (a joint limit, a reflex) is cleared by the robot's
    /// automatic error recovery, at most
    /// [`robochop_rt::task::MAX_ROBOT_RECOVERIES`] times a
    /// task, so the experiments measure the loop the arm runs.
    fn reset(&mut self) {
        if take_recovery(self.rig.robot_error_flags(), self.recoveries) {
            self.rig.recover_robot();
        }
        self.rig.core_mut().reset();
    }

    fn settle(&mut self) {
        self.rig
            .settle_to_rest(session::REST_SPEED_M_S, session::SETTLE_TIMEOUT_S);
    }

    fn hold_pose(&mut self) -> Option<nalgebra::Isometry3<f64>> {
        Some(CoreLink::hold_setpoint(self.rig.core()).pose())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robochop_hil::plant::PlantConfig;
    use robochop_hil::scene::SceneSpec;
    use robochop_rt::task::MAX_ROBOT_RECOVERIES;

    /// A robot error is cleared as the deployed controller clears it, and
    /// only so many times a task; past that the stop is left for a person.
    #[test]
    fn robot_errors_are_recovered_at_most_the_deployed_number_of_times() {
        let scene = SceneSpec::from_toml_str("object = []\n").expect("scene");
        let plant = Plant::new(PlantConfig::default(), &scene).expect("plant");
        let mut rig = LockstepRig::new(plant, &ControllerConfig::default());
        rig.settle(0.3);
        let (mut trace, mut recoveries) = (Vec::new(), 0);
        let mut runner = RigRunner {
            rig: &mut rig,
            trace: &mut trace,
            board_z_m: 0.0,
            timeout_s: 10.0,
            recoveries: &mut recoveries,
        };
        for k in 0..=MAX_ROBOT_RECOVERIES {
            runner.rig.plant_mut().arm_mut().reflex(0x1);
            runner.rig.cycle(|_| {});
            assert!(runner.stopped(), "the core stops on the error");
            runner.settle();
            runner.reset();
            let cleared = runner.rig.robot_error_flags() == 0;
            assert_eq!(cleared, k < MAX_ROBOT_RECOVERIES, "error {}", k + 1);
        }
    }
}
