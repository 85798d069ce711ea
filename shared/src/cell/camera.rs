//! The wrist camera: pinhole intrinsics and where it is bolted to the flange
//! (the hand-eye transform).
//!
//! Pixel coordinates follow OpenCV: (0, 0) is the centre of the top-left
//! pixel, u to the right, v down; the camera frame has x right, y down and z
//! along the optical axis.

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::board::BoardGeometry;
use super::pose::pose_from_rpy_deg;

/// Pinhole intrinsics of a colour camera without distortion (the D415's
/// colour stream is rectified to a pinhole by the driver).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinholeIntrinsics {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u, pixels.
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
}

impl Default for PinholeIntrinsics {
    /// The D415 colour stream at 640x480.
    fn default() -> Self {
        Self::d415_640x480()
    }
}

impl PinholeIntrinsics {
    /// RealSense D415 colour stream at 640x480 (about 55 x 43 deg field of view).
    pub const fn d415_640x480() -> Self {
        Self {
            width: 640,
            height: 480,
            fx: 615.0,
            fy: 615.0,
            cx: 320.0,
            cy: 240.0,
        }
    }

    /// The 640x480 stream at half resolution, the same field of view: quick
    /// tests and previews.
    pub const fn d415_320x240() -> Self {
        Self {
            width: 320,
            height: 240,
            fx: 307.5,
            fy: 307.5,
            cx: 160.0,
            cy: 120.0,
        }
    }

    /// RealSense D415 colour stream at 848x480, the mode the original system
    /// used: the same sensor cropped to 16:9, so the same focal length.
    pub const fn d415_848x480() -> Self {
        Self {
            width: 848,
            height: 480,
            fx: 615.0,
            fy: 615.0,
            cx: 424.0,
            cy: 240.0,
        }
    }

    /// Number of pixels.
    pub const fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Projects a camera-frame point to pixel coordinates; `None` behind the
    /// camera.
    pub fn project(&self, p_camera_m: &Point3<f64>) -> Option<[f64; 2]> {
        (p_camera_m.z > 1e-9).then(|| {
            [
                self.fx * p_camera_m.x / p_camera_m.z + self.cx,
                self.fy * p_camera_m.y / p_camera_m.z + self.cy,
            ]
        })
    }

    /// The camera-frame point seen at pixel (u, v) with depth `depth_m`
    /// along the optical axis.
    pub fn unproject(&self, uv_px: [f64; 2], depth_m: f64) -> Point3<f64> {
        Point3::new(
            (uv_px[0] - self.cx) / self.fx * depth_m,
            (uv_px[1] - self.cy) / self.fy * depth_m,
            depth_m,
        )
    }

    /// The viewing ray of a pixel in the camera frame (z = 1).
    pub fn ray(&self, uv_px: [f64; 2]) -> Vector3<f64> {
        Vector3::new(
            (uv_px[0] - self.cx) / self.fx,
            (uv_px[1] - self.cy) / self.fy,
            1.0,
        )
    }

    /// True when pixel coordinates lie inside the image (pixel centres from 0
    /// to width-1, half a pixel of border each side).
    pub fn contains(&self, uv_px: [f64; 2]) -> bool {
        uv_px[0] >= -0.5
            && uv_px[1] >= -0.5
            && uv_px[0] < self.width as f64 - 0.5
            && uv_px[1] < self.height as f64 - 0.5
    }
}

/// Projects a board-frame point to pixel coordinates for a camera at
/// `board_t_camera`; `None` behind the camera.
pub fn project_board_point(
    board_t_camera: &Isometry3<f64>,
    intrinsics: &PinholeIntrinsics,
    p_board_m: &Point3<f64>,
) -> Option<[f64; 2]> {
    intrinsics.project(&board_t_camera.inverse_transform_point(p_board_m))
}

/// The wrist camera: intrinsics plus where it is bolted to the flange.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WristCamera {
    /// Pinhole intrinsics of the colour stream.
    pub intrinsics: PinholeIntrinsics,
    /// Camera origin in the flange frame (hand-eye calibration), metres.
    pub flange_t_camera_m: [f64; 3],
    /// Camera orientation in the flange frame, roll-pitch-yaw, degrees.
    pub flange_t_camera_rpy_deg: [f64; 3],
}

impl Default for WristCamera {
    /// A D415 at 640x480 on the default mount: 37.5 mm along flange -x and
    /// 50 mm along flange -y from the flange axis, 30 mm below the flange
    /// face, looking along flange z. The blade hangs along flange z in the
    /// flange xz plane (edge along x, thickness along y), so the 50 mm y
    /// offset puts the camera beside the blade, not in it. Image u runs
    /// along flange +y and v along flange -x (a +90 deg turn about flange
    /// z), so that at the observe pose u runs along board -y and the long
    /// side of the board fills the long side of the image.
    fn default() -> Self {
        Self {
            intrinsics: PinholeIntrinsics::d415_640x480(),
            flange_t_camera_m: [-0.0375, -0.05, 0.03],
            flange_t_camera_rpy_deg: [0.0, 0.0, 90.0],
        }
    }
}

impl WristCamera {
    /// Pose of the camera frame in the flange frame: the hand-eye transform.
    pub fn flange_t_camera(&self) -> Isometry3<f64> {
        pose_from_rpy_deg(self.flange_t_camera_m, self.flange_t_camera_rpy_deg)
    }

    /// Pose of the camera in the robot base frame for a flange pose.
    pub fn base_t_camera(&self, base_t_flange: &Isometry3<f64>) -> Isometry3<f64> {
        base_t_flange * self.flange_t_camera()
    }

    /// Pose of the camera in the board frame for a flange pose (in the base
    /// frame): what the renderer needs.
    pub fn board_t_camera(
        &self,
        board: &BoardGeometry,
        base_t_flange: &Isometry3<f64>,
    ) -> Isometry3<f64> {
        board.base_t_board().inverse() * self.base_t_camera(base_t_flange)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_and_unproject_round_trip() {
        let k = PinholeIntrinsics::d415_848x480();
        let p = Point3::new(0.03, -0.02, 0.55);
        let uv = k.project(&p).expect("in front");
        let q = k.unproject(uv, p.z);
        assert!((p - q).norm() < 1e-12);
        assert!(k.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
        let r = k.ray(uv) * p.z;
        assert!((r - p.coords).norm() < 1e-12);
    }
}
