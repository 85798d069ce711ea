//! One module per subcommand.

pub mod bench;
pub mod bench_bridge;
pub mod bench_fci;
pub mod bench_ipc;
pub mod bench_plant;
pub mod bench_soak;
pub mod bench_vision;
pub mod bench_vision_real;
pub mod dataset;
pub mod demo;
pub mod detect;
pub mod doctor;
pub mod experiments;
pub mod parse;
pub mod render;
pub mod run_task;
