//! Pixels to the board frame.
//!
//! A pixel's viewing ray comes from the pinhole intrinsics; the camera's
//! pose at capture is the end-effector pose in the frame header
//! (`FrameHeader::o_t_ee_at_capture`, column-major, robot base frame)
//! times the hand-eye transform `ee_t_camera`; the board's placement in the
//! base frame is configuration. The ray is intersected with the horizontal
//! plane `z = plane_height_m` of the board frame.
//!
//! Why a plane above the board: a silhouette's centroid is the image of a
//! point inside the object, not on the board. Intersecting with the board
//! surface itself biases the result away from the optical axis by about
//! `r h / Z` (1 cm for an apple 10 cm off axis seen from 0.58 m); a plane at
//! the piece's half height removes most of it. [`nominal_half_height_m`]
//! gives that height per food when nothing better (depth) is known.
//!
//! Frames: camera OpenCV (x right, y down, z along the optical axis); board
//! frame origin at the board centre on its surface, x forward, y left, z up.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use robochop_shared::cell::PinholeIntrinsics;
use robochop_shared::food::FoodClass;
use robochop_shared::messages::FrameHeader;

use crate::error::VisionError;
use crate::mask_geometry::fold_angle_deg;

/// A pose from a column-major 4x4 homogeneous matrix (libfranka's
/// `O_T_EE` layout), checked to be a rigid transform.
pub fn pose_from_column_major(m: &[f64; 16]) -> Result<Isometry3<f64>, VisionError> {
    if !m.iter().all(|v| v.is_finite()) {
        return Err(VisionError::InvalidConfig(
            "pose matrix has a non-finite entry".to_string(),
        ));
    }
    if m[3].abs() > 1e-9 || m[7].abs() > 1e-9 || m[11].abs() > 1e-9 || (m[15] - 1.0).abs() > 1e-9 {
        return Err(VisionError::InvalidConfig(
            "pose matrix is not homogeneous (last row must be 0 0 0 1)".to_string(),
        ));
    }
    let r = Matrix3::new(m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]);
    let orth = (r.transpose() * r - Matrix3::identity()).abs().max();
    if orth > 1e-6 || (r.determinant() - 1.0).abs() > 1e-6 {
        return Err(VisionError::InvalidConfig(format!(
            "pose rotation is not a rotation (|R'R - I| = {orth:.2e}, det {:.6})",
            r.determinant()
        )));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(m[12], m[13], m[14]),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    ))
}

/// Half the height of a typical piece of each food lying on the board,
/// metres. The plant's pieces are cut by vertical planes, so a piece is as
/// tall as its whole: an apple its diameter (55-90 mm), a cucumber (35-50
/// mm) or carrot (20-40 mm) its thickness; these are the mid-range values.
pub fn nominal_half_height_m(food: FoodClass) -> f64 {
    match food {
        FoodClass::Apple => 0.036,
        FoodClass::Cucumber => 0.021,
        FoodClass::Carrot => 0.015,
    }
}

/// Maps pixels of a wrist-camera frame to the board frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardProjector {
    /// Camera intrinsics.
    pub intrinsics: PinholeIntrinsics,
    /// Camera pose in the end-effector frame of the frame header (the
    /// hand-eye calibration composed with the tool transform).
    pub ee_t_camera: Isometry3<f64>,
    /// Board pose in the robot base frame.
    pub base_t_board: Isometry3<f64>,
    /// Half extents of the board's walled area (x, y), metres: where a
    /// piece may lie.
    pub board_half_extents_m: [f64; 2],
}

/// How far beyond the walls a projected centroid may fall and still count
/// as on the board, metres: a calibration error of a few millimetres must
/// not drop a piece lying against a wall (whose centroid is at least its
/// half width, 10 mm or more, inside).
pub const ON_BOARD_TOLERANCE_M: f64 = 0.01;

impl BoardProjector {
    /// A projector from its parts.
    pub fn new(
        intrinsics: PinholeIntrinsics,
        ee_t_camera: Isometry3<f64>,
        base_t_board: Isometry3<f64>,
        board_half_extents_m: [f64; 2],
    ) -> BoardProjector {
        BoardProjector {
            intrinsics,
            ee_t_camera,
            base_t_board,
            board_half_extents_m,
        }
    }

    /// Whether a board-frame point lies over the board's walled area
    /// (within [`ON_BOARD_TOLERANCE_M`]): a detection whose centroid does
    /// not is something beside the board (a fruit bowl, the table), never
    /// a piece to cut.
    pub fn is_on_board(&self, p_board: &Point3<f64>) -> bool {
        let [hx, hy] = self.board_half_extents_m;
        p_board.x.abs() <= hx + ON_BOARD_TOLERANCE_M && p_board.y.abs() <= hy + ON_BOARD_TOLERANCE_M
    }

    /// `ee_t_camera` from a flange-mounted camera (`flange_t_camera`, the
    /// hand-eye calibration) and the tool's `flange_t_ee` (libfranka's
    /// `F_T_EE`), when the header's pose is the tool centre point's.
    pub fn ee_t_camera_from_flange(
        flange_t_ee: &Isometry3<f64>,
        flange_t_camera: &Isometry3<f64>,
    ) -> Isometry3<f64> {
        flange_t_ee.inverse() * flange_t_camera
    }

    /// Board placement from its origin in the base frame and its yaw about
    /// base z.
    pub fn base_t_board_from(origin_in_base_m: [f64; 3], yaw_deg: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(
                origin_in_base_m[0],
                origin_in_base_m[1],
                origin_in_base_m[2],
            ),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians()),
        )
    }

    /// The camera's pose in the board frame for an end-effector pose.
    pub fn board_t_camera(&self, o_t_ee: &Isometry3<f64>) -> Isometry3<f64> {
        self.base_t_board.inverse() * o_t_ee * self.ee_t_camera
    }

    /// Where the viewing ray of pixel `uv_px` meets the board-frame plane
    /// `z = plane_height_m`; `None` when the ray runs parallel to it or the
    /// plane is behind the camera.
    pub fn pixel_to_board(
        &self,
        uv_px: [f64; 2],
        o_t_ee: &Isometry3<f64>,
        plane_height_m: f64,
    ) -> Option<Point3<f64>> {
        let t = self.board_t_camera(o_t_ee);
        let origin = t.translation.vector;
        let dir = t.rotation * self.intrinsics.ray(uv_px);
        if dir.z.abs() < 1e-12 {
            return None;
        }
        let s = (plane_height_m - origin.z) / dir.z;
        (s > 0.0).then(|| Point3::from(origin + dir * s))
    }

    /// [`pixel_to_board`](Self::pixel_to_board) with the pose taken from a
    /// frame header.
    pub fn pixel_to_board_from_header(
        &self,
        uv_px: [f64; 2],
        header: &FrameHeader,
        plane_height_m: f64,
    ) -> Result<Option<Point3<f64>>, VisionError> {
        let o_t_ee = pose_from_column_major(&header.o_t_ee_at_capture)?;
        Ok(self.pixel_to_board(uv_px, &o_t_ee, plane_height_m))
    }

    /// Projects a board-frame point into the image; `None` behind the camera.
    pub fn board_to_pixel(
        &self,
        p_board: &Point3<f64>,
        o_t_ee: &Isometry3<f64>,
    ) -> Option<[f64; 2]> {
        let t = self.board_t_camera(o_t_ee);
        self.intrinsics.project(&t.inverse_transform_point(p_board))
    }

    /// The board-frame direction of the image line from `a_px` to `b_px`
    /// (both projected onto the plane `z = plane_height_m`), degrees from
    /// board x towards board y, folded to [0, 180): the blade angle for a
    /// cut line found in the image.
    pub fn board_line_angle_deg(
        &self,
        a_px: [f64; 2],
        b_px: [f64; 2],
        o_t_ee: &Isometry3<f64>,
        plane_height_m: f64,
    ) -> Option<f64> {
        let a = self.pixel_to_board(a_px, o_t_ee, plane_height_m)?;
        let b = self.pixel_to_board(b_px, o_t_ee, plane_height_m)?;
        let d = b - a;
        (d.x.hypot(d.y) > 1e-12).then(|| fold_angle_deg(d.y.atan2(d.x).to_degrees()))
    }

    /// The board-frame direction of an image angle (degrees from +u towards
    /// +v) at pixel `at_px`, folded to [0, 180).
    pub fn board_angle_of_image_angle_deg(
        &self,
        at_px: [f64; 2],
        image_angle_deg: f64,
        o_t_ee: &Isometry3<f64>,
        plane_height_m: f64,
    ) -> Option<f64> {
        let (s, c) = image_angle_deg.to_radians().sin_cos();
        // A 10 px baseline: long enough to be exact in f64, short enough to
        // stay on the piece.
        let b = [at_px[0] + 10.0 * c, at_px[1] + 10.0 * s];
        self.board_line_angle_deg(at_px, b, o_t_ee, plane_height_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A camera 0.5 m above the board origin looking straight down, image u
    /// along board -y and v along board -x (the plant's mount at the
    /// observe pose), with the EE frame = the camera frame.
    fn overhead() -> (BoardProjector, Isometry3<f64>) {
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            Vector3::new(0.0, -1.0, 0.0),
            Vector3::new(-1.0, 0.0, 0.0),
            Vector3::new(0.0, 0.0, -1.0),
        ]));
        let base_t_board = BoardProjector::base_t_board_from([0.5, 0.0, 0.01], 0.0);
        let o_t_ee = Isometry3::from_parts(
            Translation3::new(0.5, 0.0, 0.51),
            UnitQuaternion::from_rotation_matrix(&r),
        );
        (
            BoardProjector::new(
                PinholeIntrinsics::d415_640x480(),
                Isometry3::identity(),
                base_t_board,
                [0.175, 0.25],
            ),
            o_t_ee,
        )
    }

    #[test]
    fn centre_pixel_hits_the_point_below() {
        let (p, pose) = overhead();
        let q = p.pixel_to_board([320.0, 240.0], &pose, 0.0).expect("hits");
        assert!(q.coords.norm() < 1e-12, "{q}");
        // 61.5 px right of centre at 0.5 m = 0.05 m along board -y.
        let q = p.pixel_to_board([381.5, 240.0], &pose, 0.0).expect("hits");
        assert!((q.y + 0.05).abs() < 1e-12 && q.x.abs() < 1e-12, "{q}");
        // The same pixel on a plane 0.1 m up: 0.04 m.
        let q = p.pixel_to_board([381.5, 240.0], &pose, 0.1).expect("hits");
        assert!(
            (q.y + 0.04).abs() < 1e-12 && (q.z - 0.1).abs() < 1e-12,
            "{q}"
        );
        // A plane above the camera is behind it.
        assert!(p.pixel_to_board([320.0, 240.0], &pose, 0.6).is_none());
    }

    #[test]
    fn round_trip_through_the_image() {
        let (p, pose) = overhead();
        for pt in [[0.1, -0.05, 0.0], [-0.12, 0.2, 0.03], [0.0, 0.0, 0.04]] {
            let b = Point3::new(pt[0], pt[1], pt[2]);
            let uv = p.board_to_pixel(&b, &pose).expect("in front");
            let back = p.pixel_to_board(uv, &pose, pt[2]).expect("hits");
            assert!((back - b).norm() < 1e-9, "{b} -> {uv:?} -> {back}");
        }
    }

    #[test]
    fn image_angles_become_board_angles() {
        let (p, pose) = overhead();
        // Image +u is board -y: 90 deg folded; image +v is board -x: 0 deg.
        let a = p
            .board_angle_of_image_angle_deg([320.0, 240.0], 0.0, &pose, 0.0)
            .expect("angle");
        assert!((a - 90.0).abs() < 1e-9, "{a}");
        let a = p
            .board_angle_of_image_angle_deg([320.0, 240.0], 90.0, &pose, 0.0)
            .expect("angle");
        assert!(a.abs() < 1e-9 || (a - 180.0).abs() < 1e-9, "{a}");
        // Image 45 deg (down-right) = board (-x, -y) = 45 deg folded.
        let a = p
            .board_angle_of_image_angle_deg([320.0, 240.0], 45.0, &pose, 0.0)
            .expect("angle");
        assert!((a - 45.0).abs() < 1e-9, "{a}");
    }

    #[test]
    fn column_major_poses() {
        let (_, pose) = overhead();
        let m = pose.to_homogeneous();
        let mut cm = [0.0; 16];
        cm.copy_from_slice(m.as_slice()); // nalgebra stores column-major
        let back = pose_from_column_major(&cm).expect("rigid");
        assert!((back.to_homogeneous() - m).abs().max() < 1e-12);
        assert_eq!(cm[14], 0.51);
        let mut bad = cm;
        bad[0] = 2.0;
        assert!(pose_from_column_major(&bad).is_err());
        let mut bad = cm;
        bad[15] = 0.0;
        assert!(pose_from_column_major(&bad).is_err());
        let mut bad = cm;
        bad[12] = f64::NAN;
        assert!(pose_from_column_major(&bad).is_err());
        let mut h = FrameHeader::new(640, 480, robochop_shared::messages::PixelFormat::Rgb8);
        h.o_t_ee_at_capture = cm;
        let (p, _) = overhead();
        let q = p
            .pixel_to_board_from_header([320.0, 240.0], &h, 0.0)
            .expect("valid")
            .expect("hits");
        assert!(q.coords.norm() < 1e-12);
    }

    #[test]
    fn flange_mount_composition() {
        let flange_t_ee = Isometry3::translation(0.0, 0.0, 0.15);
        let flange_t_camera = Isometry3::translation(-0.04, -0.05, 0.03);
        let ee_t_cam = BoardProjector::ee_t_camera_from_flange(&flange_t_ee, &flange_t_camera);
        let o_t_flange = Isometry3::translation(0.5, 0.0, 0.6);
        let o_t_ee = o_t_flange * flange_t_ee;
        let a = o_t_ee * ee_t_cam;
        let b = o_t_flange * flange_t_camera;
        assert!((a.to_homogeneous() - b.to_homogeneous()).abs().max() < 1e-12);
    }
}
