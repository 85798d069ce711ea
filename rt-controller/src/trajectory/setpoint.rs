//! One TCP setpoint per control cycle, and a fixed-capacity buffer of them.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// Longest segment a buffer holds: 20 s at 1 kHz.
pub const MAX_SETPOINTS: usize = 20_000;

/// Desired TCP motion for one cycle, base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// Position, metres.
    pub position_m: [f64; 3],
    /// Orientation quaternion (x, y, z, w).
    pub orientation_xyzw: [f64; 4],
    /// Linear velocity, m/s.
    pub velocity_m_s: [f64; 3],
    /// Angular velocity, rad/s.
    pub angular_velocity_rad_s: [f64; 3],
    /// Linear acceleration, m/s^2 (feed-forward).
    pub acceleration_m_s2: [f64; 3],
}

impl Default for Setpoint {
    fn default() -> Self {
        Self::at_rest(&Isometry3::identity())
    }
}

impl Setpoint {
    /// A setpoint holding `pose` still.
    pub fn at_rest(pose: &Isometry3<f64>) -> Setpoint {
        let q = pose.rotation.quaternion();
        let t = pose.translation.vector;
        Setpoint {
            position_m: [t.x, t.y, t.z],
            orientation_xyzw: [q.i, q.j, q.k, q.w],
            velocity_m_s: [0.0; 3],
            angular_velocity_rad_s: [0.0; 3],
            acceleration_m_s2: [0.0; 3],
        }
    }

    /// The pose of this setpoint.
    pub fn pose(&self) -> Isometry3<f64> {
        let [x, y, z, w] = self.orientation_xyzw;
        Isometry3::from_parts(
            Translation3::new(self.position_m[0], self.position_m[1], self.position_m[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        )
    }

    /// Linear velocity as a vector.
    pub fn velocity(&self) -> Vector3<f64> {
        Vector3::from(self.velocity_m_s)
    }

    /// Angular velocity as a vector.
    pub fn angular_velocity(&self) -> Vector3<f64> {
        Vector3::from(self.angular_velocity_rad_s)
    }

    /// Linear acceleration as a vector.
    pub fn acceleration(&self) -> Vector3<f64> {
        Vector3::from(self.acceleration_m_s2)
    }
}

/// A planned segment: up to [`MAX_SETPOINTS`] setpoints, one per cycle.
/// Allocated once (off the control thread) and reused.
#[derive(Debug, Clone)]
pub struct SetpointBuffer {
    points: Box<[Setpoint]>,
    len: usize,
}

impl Default for SetpointBuffer {
    fn default() -> Self {
        Self::new()
    }
}

impl SetpointBuffer {
    /// An empty buffer with room for [`MAX_SETPOINTS`].
    pub fn new() -> Self {
        Self {
            points: vec![Setpoint::default(); MAX_SETPOINTS].into_boxed_slice(),
            len: 0,
        }
    }

    /// Number of setpoints.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Remove every setpoint (keeps the storage).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Keep only the first `len` setpoints.
    pub fn truncate(&mut self, len: usize) {
        self.len = self.len.min(len);
    }

    /// Append one; `false` when full.
    pub fn push(&mut self, s: Setpoint) -> bool {
        if self.len >= self.points.len() {
            return false;
        }
        self.points[self.len] = s;
        self.len += 1;
        true
    }

    /// The setpoint of cycle `i`, holding the last one after the end.
    pub fn at(&self, i: usize) -> Option<&Setpoint> {
        if self.len == 0 {
            None
        } else {
            Some(&self.points[i.min(self.len - 1)])
        }
    }

    /// The last setpoint.
    pub fn last(&self) -> Option<&Setpoint> {
        self.len.checked_sub(1).map(|i| &self.points[i])
    }

    /// All setpoints.
    pub fn as_slice(&self) -> &[Setpoint] {
        &self.points[..self.len]
    }
}
