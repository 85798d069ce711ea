//! The control law and the rules the command stream obeys.
//!
//! - [`impedance`]: Cartesian impedance on the blade TCP (libfranka style).
//! - [`torque_limits`]: saturation, torque-rate limiting, low-pass filter.
//! - [`guards`]: joint-limit repulsion, workspace box, TCP speed and
//!   external-force reflexes.

pub mod guards;
pub mod impedance;
pub mod torque_limits;

pub use guards::{GuardConfig, GuardViolation, Guards, WorkspaceBox};
pub use impedance::{CartesianImpedance, ImpedanceGains, ImpedanceInput};
pub use torque_limits::{TorqueLimiter, TorqueLimitsConfig};
