//! Types and models shared by every RoboChop process.
//!
//! `no_std` so the same message layouts and the same arm model run in the
//! real-time controller, the vision host and the plant model. Enable the `std`
//! feature for `std::error::Error` impls and other hosted conveniences.
#![no_std]

#[cfg(feature = "std")]
extern crate std;

#[cfg(feature = "std")]
pub mod bench_files;
pub mod cell;
pub mod codec;
#[cfg(feature = "std")]
pub mod error_text;
pub mod fixed_vec;
pub mod food;
#[cfg(feature = "std")]
pub mod instance_owner;
#[cfg(feature = "ipc")]
pub mod ipc;
pub mod limits;
#[cfg(feature = "std")]
pub mod logging;
pub mod messages;
pub mod model;
pub mod polygon;
pub mod services;
#[cfg(feature = "std")]
pub mod toml_text;
