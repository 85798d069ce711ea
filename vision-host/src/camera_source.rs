//! Where frames come from: a trait and its sources.
//!
//! - [`IceoryxFrames`]: camera frames over iceoryx2 (plant-sim, or any
//!   camera driver publishing the `camera_frame` service with a
//!   [`FrameHeader`]); the newest frame wins, older ones are dropped.
//! - [`ImageFiles`]: one PNG/JPEG file or every image of a folder, in name
//!   order, with a configured capture pose.
//!
//! A RealSense source would be a third implementation: it needs
//! librealsense2 (through the `realsense-rust` crate), the colour stream at
//! 640x480 RGB8, the end-effector pose at each frame's timestamp from the
//! controller's robot state (the camera is on the wrist), and the camera's
//! factory intrinsics in the calibration section. It is not built here:
//! no camera to test it against.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use image::RgbImage;
use robochop_shared::messages::{FrameHeader, PixelFormat};

use crate::error::VisionError;

/// One frame: its header (size, capture time, pose, sequence) and pixels.
#[derive(Debug, Clone)]
pub struct Frame {
    /// The header as published.
    pub header: FrameHeader,
    /// RGB pixels.
    pub image: RgbImage,
}

/// What [`FrameSource::next_frame`] found.
#[derive(Debug)]
pub enum NextFrame {
    /// A frame.
    Frame(Frame),
    /// Nothing arrived within the timeout.
    Timeout,
    /// A frame arrived but was malformed (the reason); the source goes on.
    Rejected(String),
    /// The source has no more frames (files, not repeating).
    Finished,
}

/// A source of camera frames.
pub trait FrameSource {
    /// The newest frame, waiting at most `timeout`.
    fn next_frame(&mut self, timeout: Duration) -> Result<NextFrame, VisionError>;
    /// What it reads from, for logs.
    fn describe(&self) -> String;
}

/// Converts a published payload into an RGB image, checking the header.
pub fn frame_from_payload(header: &FrameHeader, payload: &[u8]) -> Result<Frame, String> {
    header
        .validate_payload(payload.len())
        .map_err(|e| format!("frame {}: {e}", header.sequence))?;
    let format = header
        .pixel_format()
        .ok_or_else(|| format!("frame {}: unknown pixel format", header.sequence))?;
    let (w, h) = (header.width, header.height);
    let stride = header.stride_bytes as usize;
    let row = w as usize * 3;
    let mut data = Vec::with_capacity(row * h as usize);
    match format {
        PixelFormat::Rgb8 | PixelFormat::Bgr8 => {
            for y in 0..h as usize {
                let src = &payload[y * stride..y * stride + row];
                if format == PixelFormat::Rgb8 {
                    data.extend_from_slice(src);
                } else {
                    for px in src.chunks_exact(3) {
                        data.extend_from_slice(&[px[2], px[1], px[0]]);
                    }
                }
            }
        }
        other => {
            return Err(format!(
                "frame {}: pixel format {other:?} is not a colour image",
                header.sequence
            ));
        }
    }
    let image = RgbImage::from_raw(w, h, data)
        .ok_or_else(|| format!("frame {}: {w}x{h} does not fit its buffer", header.sequence))?;
    Ok(Frame {
        header: *header,
        image,
    })
}

/// Frames over iceoryx2.
pub struct IceoryxFrames {
    _node: iceoryx2::node::Node<iceoryx2::service::ipc::Service>,
    subscriber:
        iceoryx2::port::subscriber::Subscriber<iceoryx2::service::ipc::Service, [u8], FrameHeader>,
    instance: String,
    poll: Duration,
}

impl std::fmt::Debug for IceoryxFrames {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IceoryxFrames")
            .field("instance", &self.instance)
            .finish_non_exhaustive()
    }
}

impl IceoryxFrames {
    /// Subscribes to the `camera_frame` service of `instance`.
    pub fn open(instance: &str, node_name: &str) -> Result<IceoryxFrames, VisionError> {
        let node = robochop_shared::ipc::node(node_name)
            .map_err(|e| VisionError::Runtime(format!("iceoryx2: {e}")))?;
        let subscriber = robochop_shared::ipc::camera_frame(&node, instance)
            .map_err(|e| VisionError::Runtime(format!("iceoryx2: {e}")))?
            .subscriber_builder()
            .create()
            .map_err(|e| VisionError::Runtime(format!("iceoryx2 frame subscriber: {e:?}")))?;
        Ok(IceoryxFrames {
            _node: node,
            subscriber,
            instance: instance.to_string(),
            // Frames come at 30 fps at most; a 2 ms poll adds at most 2 ms.
            poll: Duration::from_millis(2),
        })
    }
}

impl FrameSource for IceoryxFrames {
    fn next_frame(&mut self, timeout: Duration) -> Result<NextFrame, VisionError> {
        let deadline = Instant::now() + timeout;
        loop {
            // Drain the buffer and keep the newest: an old frame is a stale view.
            let mut newest = None;
            loop {
                match self.subscriber.receive() {
                    Ok(Some(sample)) => {
                        newest = Some(frame_from_payload(sample.user_header(), sample.payload()));
                    }
                    Ok(None) => break,
                    Err(e) => return Err(VisionError::Runtime(format!("iceoryx2 receive: {e:?}"))),
                }
            }
            match newest {
                Some(Ok(frame)) => return Ok(NextFrame::Frame(frame)),
                Some(Err(why)) => return Ok(NextFrame::Rejected(why)),
                None => {}
            }
            if Instant::now() >= deadline {
                return Ok(NextFrame::Timeout);
            }
            std::thread::sleep(self.poll);
        }
    }

    fn describe(&self) -> String {
        format!("iceoryx2 camera frames of instance `{}`", self.instance)
    }
}

/// Image files.
#[derive(Debug)]
pub struct ImageFiles {
    root: PathBuf,
    files: Vec<PathBuf>,
    next: usize,
    sequence: u64,
    o_t_ee: [f64; 16],
    repeat: bool,
}

impl ImageFiles {
    /// One image or a folder of images; `o_t_ee` is the capture pose the
    /// headers carry (column-major 4x4).
    pub fn open(path: &Path, o_t_ee: [f64; 16], repeat: bool) -> Result<ImageFiles, VisionError> {
        let files = if path.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(path)
                .map_err(|e| {
                    VisionError::InvalidConfig(format!(
                        "camera.path = {}: cannot list it: {e}",
                        path.display()
                    ))
                })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| crate::image_file::has_image_extension(p))
                .collect();
            v.sort();
            v
        } else if path.is_file() {
            vec![path.to_path_buf()]
        } else {
            return Err(VisionError::InvalidConfig(format!(
                "camera.path = {}: no such file or folder",
                path.display()
            )));
        };
        if files.is_empty() {
            return Err(VisionError::InvalidConfig(format!(
                "camera.path = {}: no images (PNG, JPEG, BMP, WebP, TIFF) in it",
                path.display()
            )));
        }
        Ok(ImageFiles {
            root: path.to_path_buf(),
            files,
            next: 0,
            sequence: 0,
            o_t_ee,
            repeat,
        })
    }
}

impl FrameSource for ImageFiles {
    fn next_frame(&mut self, _timeout: Duration) -> Result<NextFrame, VisionError> {
        if self.next >= self.files.len() {
            if !self.repeat {
                return Ok(NextFrame::Finished);
            }
            self.next = 0;
        }
        let path = &self.files[self.next];
        self.next += 1;
        self.sequence += 1;
        let image = match crate::image_file::read_rgb(path) {
            Ok(i) => i,
            Err(e) => return Ok(NextFrame::Rejected(e.to_string())),
        };
        let mut header = FrameHeader::new(image.width(), image.height(), PixelFormat::Rgb8);
        header.sequence = self.sequence;
        header.o_t_ee_at_capture = self.o_t_ee;
        Ok(NextFrame::Frame(Frame { header, image }))
    }

    fn describe(&self) -> String {
        format!(
            "{} image file(s) from {}",
            self.files.len(),
            self.root.display()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payload_with_stride_and_bgr() {
        // Rows padded to 9 bytes (a stride must hold whole pixels).
        let mut h = FrameHeader::new(2, 2, PixelFormat::Bgr8);
        h.stride_bytes = 9;
        let payload = [1, 2, 3, 4, 5, 6, 0, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0, 0];
        let f = frame_from_payload(&h, &payload).expect("frame");
        assert_eq!(f.image.get_pixel(0, 0).0, [3, 2, 1]);
        assert_eq!(f.image.get_pixel(1, 1).0, [12, 11, 10]);
    }

    #[test]
    fn short_and_grey_payloads_are_rejected() {
        let h = FrameHeader::new(4, 4, PixelFormat::Rgb8);
        assert!(frame_from_payload(&h, &[0; 10]).is_err());
        let g = FrameHeader::new(2, 2, PixelFormat::Mono8);
        assert!(
            frame_from_payload(&g, &[0; 4])
                .expect_err("mono")
                .contains("colour")
        );
    }

    #[test]
    fn missing_paths_are_errors() {
        let e = ImageFiles::open(Path::new("/nonexistent/frames"), [0.0; 16], false)
            .expect_err("missing");
        assert!(e.to_string().contains("/nonexistent/frames"));
    }
}
