//! The vision-host process loop: frames in, detections out.
//!
//! Each turn takes the newest frame from the [`FrameSource`], runs the
//! [`VisionPipeline`], converts the result into a [`Detections`] message
//! for that frame's sequence and hands it to a [`DetectionSink`] (iceoryx2
//! in the process, a vector in tests). A malformed frame is logged and
//! skipped; a frame with no food gives an empty message, so the planner can
//! tell "nothing there" from "vision is silent".

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use robochop_shared::messages::{Detections, MAX_OBJECTS};
use serde::Serialize;

use crate::board_projection::BoardProjector;
use crate::camera_source::{FrameSource, NextFrame};
use crate::error::VisionError;
use crate::pipeline::VisionPipeline;
use crate::scene_detections::to_detections;

/// Where detections go.
pub trait DetectionSink {
    /// Publishes one message.
    fn publish(&mut self, detections: &Detections) -> Result<(), VisionError>;
}

impl DetectionSink for Vec<Detections> {
    fn publish(&mut self, detections: &Detections) -> Result<(), VisionError> {
        self.push(*detections);
        Ok(())
    }
}

/// Detections over iceoryx2, written straight into a loaned shared-memory
/// sample (subscribers read that memory; nothing is serialised).
pub struct IceoryxDetections {
    _node: iceoryx2::node::Node<iceoryx2::service::ipc::Service>,
    publisher:
        iceoryx2::port::publisher::Publisher<iceoryx2::service::ipc::Service, Detections, ()>,
}

impl IceoryxDetections {
    /// A publisher on the `detections` service of `instance`.
    pub fn open(instance: &str, node_name: &str) -> Result<IceoryxDetections, VisionError> {
        let node = robochop_shared::ipc::node(node_name)
            .map_err(|e| VisionError::Runtime(format!("iceoryx2: {e}")))?;
        let publisher = robochop_shared::ipc::detections(&node, instance)
            .map_err(|e| VisionError::Runtime(format!("iceoryx2: {e}")))?
            .publisher_builder()
            .create()
            .map_err(|e| VisionError::Runtime(format!("iceoryx2 detections publisher: {e:?}")))?;
        Ok(IceoryxDetections {
            _node: node,
            publisher,
        })
    }
}

impl DetectionSink for IceoryxDetections {
    fn publish(&mut self, detections: &Detections) -> Result<(), VisionError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| VisionError::Runtime(format!("iceoryx2 loan: {e:?}")))?;
        let sample = sample.write_payload(*detections);
        sample
            .send()
            .map(|_| ())
            .map_err(|e| VisionError::Runtime(format!("iceoryx2 send: {e:?}")))
    }
}

/// Counts over a run, printed at exit.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct HostStats {
    /// Frames processed.
    pub frames: u64,
    /// Malformed frames skipped.
    pub rejected: u64,
    /// Detections messages published.
    pub published: u64,
    /// Waits that ended without a frame.
    pub timeouts: u64,
    /// Objects found but left out of a message as unusable (unknown class,
    /// empty mask, off the board).
    pub objects_left_out: u64,
    /// Usable objects dropped because a message was full.
    pub objects_dropped_over_capacity: u64,
}

/// How often the "message full" warning may repeat: a crowded board stays
/// crowded frame after frame, and one line per frame would drown the log.
const CAPACITY_WARNING_EVERY: Duration = Duration::from_secs(10);

/// Loop settings.
#[derive(Debug, Clone, Copy)]
pub struct HostOptions {
    /// How long one wait for a frame lasts before the stop flag is checked.
    pub frame_wait: Duration,
    /// Stop after this many frames (0 = never).
    pub max_frames: u64,
    /// Log a line per frame.
    pub verbose: bool,
}

impl Default for HostOptions {
    fn default() -> Self {
        Self {
            frame_wait: Duration::from_millis(100),
            max_frames: 0,
            verbose: false,
        }
    }
}

/// Runs until `stop` is set, the source is finished or `max_frames` frames
/// were processed.
pub fn run(
    pipeline: &mut VisionPipeline,
    source: &mut dyn FrameSource,
    sink: &mut dyn DetectionSink,
    projector: &BoardProjector,
    stop: &AtomicBool,
    options: &HostOptions,
) -> Result<HostStats, VisionError> {
    let mut stats = HostStats::default();
    let mut last_silence_log = Instant::now();
    let mut last_capacity_warning: Option<Instant> = None;
    while !stop.load(Ordering::Relaxed) {
        let frame = match source.next_frame(options.frame_wait)? {
            NextFrame::Frame(f) => f,
            NextFrame::Timeout => {
                stats.timeouts += 1;
                if last_silence_log.elapsed() > Duration::from_secs(10) {
                    eprintln!("vision-host: no frames from {} for 10 s", source.describe());
                    last_silence_log = Instant::now();
                }
                continue;
            }
            NextFrame::Rejected(why) => {
                stats.rejected += 1;
                eprintln!("vision-host: rejected a frame: {why}");
                continue;
            }
            NextFrame::Finished => break,
        };
        last_silence_log = Instant::now();
        let t0 = Instant::now();
        let result = pipeline.process(&frame.image)?;
        let (detections, _) = to_detections(
            &result,
            &frame.header,
            projector,
            t0.elapsed().as_secs_f64(),
        )?;
        stats.objects_left_out += u64::from(detections.objects_left_out);
        stats.objects_dropped_over_capacity += u64::from(detections.objects_dropped_over_capacity);
        if detections.objects_dropped_over_capacity > 0
            && last_capacity_warning.is_none_or(|t| t.elapsed() >= CAPACITY_WARNING_EVERY)
        {
            warn_over_capacity(&detections);
            last_capacity_warning = Some(Instant::now());
        }
        sink.publish(&detections)?;
        stats.frames += 1;
        stats.published += 1;
        if options.verbose {
            eprintln!(
                "vision-host: frame {} -> {} objects in {:.0} ms ({})",
                frame.header.sequence,
                detections.objects().len(),
                t0.elapsed().as_secs_f64() * 1e3,
                result.mode.name()
            );
        }
        if options.max_frames > 0 && stats.frames >= options.max_frames {
            break;
        }
    }
    Ok(stats)
}

/// The warning for a full message; the message itself carries the count too.
fn warn_over_capacity(detections: &Detections) {
    eprintln!(
        "vision-host: warning: frame {}: a message holds {} pieces; {} more were dropped, \
         the least confident first (this warning repeats at most every {} s)",
        detections.frame_sequence,
        MAX_OBJECTS,
        detections.objects_dropped_over_capacity,
        CAPACITY_WARNING_EVERY.as_secs()
    );
}
