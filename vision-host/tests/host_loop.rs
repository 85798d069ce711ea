//! The vision-host loop with a scripted frame source: a malformed frame is
//! skipped and the loop goes on, an empty board gives an empty message,
//! every message answers its frame's sequence.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use image::RgbImage;
use robochop_hil::camera::{Renderer, Variation};
use robochop_hil::observation_render::render_observation;
use robochop_hil::scene::{RandomSceneConfig, SceneSpec};
use robochop_shared::cell::WorkCell;
use robochop_shared::messages::{Detections, FrameHeader, PixelFormat, Validate};
use robochop_vision::VisionPipeline;
use robochop_vision::calibration;
use robochop_vision::camera_source::{Frame, FrameSource, NextFrame, frame_from_payload};
use robochop_vision::config::VisionHostConfig;
use robochop_vision::host::{self, HostOptions};

struct Scripted(Vec<NextFrame>);

impl FrameSource for Scripted {
    fn next_frame(
        &mut self,
        _timeout: Duration,
    ) -> Result<NextFrame, robochop_vision::VisionError> {
        Ok(if self.0.is_empty() {
            NextFrame::Finished
        } else {
            self.0.remove(0)
        })
    }
    fn describe(&self) -> String {
        "scripted frames".to_string()
    }
}

fn frame(seed: u64, objects: (usize, usize), sequence: u64) -> Frame {
    let spec = SceneSpec::random(
        seed,
        &RandomSceneConfig {
            object_count: objects,
            ..RandomSceneConfig::default()
        },
    );
    let mut r = Renderer::new();
    let f = render_observation(&spec, &Variation::default(), sequence, &mut r).expect("render");
    Frame {
        header: f.header,
        image: RgbImage::from_raw(f.output.width, f.output.height, f.output.rgb).expect("image"),
    }
}

fn pipeline() -> VisionPipeline {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut c = VisionHostConfig::default();
    c.models.detector = repo.join(&c.models.detector);
    c.models.encoder = repo.join(&c.models.encoder);
    c.models.decoder = repo.join(&c.models.decoder);
    c.runtime.intra_threads = 1;
    c.load_pipeline().expect("models load")
}

#[test]
fn malformed_frames_are_skipped_and_every_message_answers_its_frame() {
    // A header that promises more bytes than the payload has.
    let mut bad = FrameHeader::new(640, 480, PixelFormat::Rgb8);
    bad.sequence = 2;
    let rejected = match frame_from_payload(&bad, &[0u8; 100]) {
        Ok(_) => panic!("a short payload was accepted"),
        Err(why) => why,
    };
    let mut source = Scripted(vec![
        NextFrame::Frame(frame(5, (3, 5), 1)),
        NextFrame::Rejected(rejected),
        NextFrame::Timeout,
        NextFrame::Frame(frame(6, (0, 0), 3)),
    ]);
    let mut sink: Vec<Detections> = Vec::new();
    let stop = AtomicBool::new(false);
    let stats = host::run(
        &mut pipeline(),
        &mut source,
        &mut sink,
        &calibration::projector(&WorkCell::default()),
        &stop,
        &HostOptions::default(),
    )
    .expect("the loop goes on");
    assert_eq!(stats.frames, 2);
    assert_eq!(stats.rejected, 1);
    assert_eq!(stats.timeouts, 1);
    assert_eq!(sink.len(), 2);
    assert_eq!(sink[0].frame_sequence, 1);
    assert!(
        sink[0].objects().len() >= 3,
        "{} objects",
        sink[0].objects().len()
    );
    assert_eq!(sink[1].frame_sequence, 3);
    assert!(
        sink[1].objects().is_empty(),
        "an empty board gives an empty message"
    );
    for d in &sink {
        d.validate().expect("every message validates");
        for o in d.objects() {
            // Board-frame centroids lie on the board (inner half extents below 0.3 m).
            assert!(o.centroid_board_m[0].abs() < 0.3 && o.centroid_board_m[1].abs() < 0.3);
        }
    }
}
