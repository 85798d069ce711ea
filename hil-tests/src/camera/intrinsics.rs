//! Pinhole intrinsics and the wrist-camera mount (hand-eye transform).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::board_geometry::BoardGeometry;

/// Pinhole intrinsics of a colour camera without distortion (the D415's
/// colour stream is rectified to a pinhole by the driver).
///
/// Pixel coordinates follow OpenCV: (0, 0) is the centre of the top-left
/// pixel, u to the right, v down.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraIntrinsics {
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

impl Default for CameraIntrinsics {
    /// The D415 colour stream at 640x480.
    fn default() -> Self {
        Self::d415_640x480()
    }
}

impl CameraIntrinsics {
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

    /// Projects a point in the camera frame (OpenCV: x right, y down, z along
    /// the optical axis) to pixel coordinates; `None` behind the camera.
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
    intrinsics: &CameraIntrinsics,
    p_board_m: &Point3<f64>,
) -> Option<[f64; 2]> {
    intrinsics.project(&board_t_camera.inverse_transform_point(p_board_m))
}

/// The wrist camera: intrinsics plus where it is bolted to the flange.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WristCamera {
    /// Pinhole intrinsics of the colour stream.
    pub intrinsics: CameraIntrinsics,
    /// Pose of the camera frame (OpenCV convention) in the flange frame: the
    /// hand-eye transform.
    pub flange_t_camera: Isometry3<f64>,
}

impl Default for WristCamera {
    /// D415 at 640x480 on the default mount ([`WristCamera::default_flange_t_camera`]).
    fn default() -> Self {
        Self {
            intrinsics: CameraIntrinsics::d415_640x480(),
            flange_t_camera: Self::default_flange_t_camera(),
        }
    }
}

impl WristCamera {
    /// The default mount: the camera sits 37.5 mm along flange -x and 50 mm
    /// along flange -y from the flange axis, 30 mm below the flange face,
    /// looking along flange z. The blade hangs along flange z in the flange
    /// xz plane (edge along x, thickness along y), so the 50 mm y offset
    /// puts the camera beside the blade, not in it. Image u runs along
    /// flange +y and v along flange -x (a +90 deg turn about flange z), so
    /// that at the observe pose u runs along board -y, the long side of the
    /// board fills the long side of the image.
    pub fn default_flange_t_camera() -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(-0.0375, -0.05, 0.03),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), core::f64::consts::FRAC_PI_2),
        )
    }

    /// Pose of the camera in the robot base frame for a flange pose.
    pub fn base_t_camera(&self, base_t_flange: &Isometry3<f64>) -> Isometry3<f64> {
        base_t_flange * self.flange_t_camera
    }

    /// Pose of the camera in the board frame for a flange pose (in the base
    /// frame): what the renderer needs.
    pub fn board_t_camera(
        &self,
        geometry: &BoardGeometry,
        base_t_flange: &Isometry3<f64>,
    ) -> Isometry3<f64> {
        geometry.base_t_board().inverse() * self.base_t_camera(base_t_flange)
    }
}

/// The overhead observe pose of the flange in the robot base frame.
///
/// Flange z points straight down (a half turn about base x, so flange x stays
/// along base x). With the default mount the camera is then at base
/// (0.5125, 0.0125, 0.59), 0.58 m straight above the centre of the default
/// board, and sees all four walls of the 640x480 image with about 20 px to
/// spare (room for a few mm and a degree of pose jitter). The blade tip is
/// at base z 0.47, far above the produce.
pub fn default_observe_flange_pose_base() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.55, -0.0375, 0.62),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_and_unproject_round_trip() {
        let k = CameraIntrinsics::d415_848x480();
        let p = Point3::new(0.03, -0.02, 0.55);
        let uv = k.project(&p).expect("in front");
        let q = k.unproject(uv, p.z);
        assert!((p - q).norm() < 1e-12);
        assert!(k.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn observe_pose_looks_straight_down_at_the_board_centre() {
        let cam = WristCamera::default();
        let geometry = BoardGeometry::default();
        let board_t_camera = cam.board_t_camera(&geometry, &default_observe_flange_pose_base());
        let axis = board_t_camera.rotation * Vector3::z();
        assert!((axis - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9);
        let o = board_t_camera.translation.vector;
        assert!(
            o.x.abs() < 1e-9 && o.y.abs() < 1e-9 && (o.z - 0.58).abs() < 1e-9,
            "{o}"
        );
    }
}
