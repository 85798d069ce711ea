//! One module per subcommand.

pub mod bench;
pub mod bench_ipc;
pub mod bench_plant;
pub mod dataset;
pub mod doctor;
pub mod parse;
pub mod render;
