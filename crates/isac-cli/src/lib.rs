//! The `isac` command's machinery, as a library: experiment files, the runner, outputs, plots,
//! reports, shards, `localize` and `trace`. The binary (`src/main.rs`) is a thin layer of
//! argument parsing and exit codes over it; the fuzz targets (`fuzz/`) call its parsers.

pub mod bench_select;
pub mod execute;
pub mod experiment;
pub mod localize;
pub mod output;
pub mod parts;
pub mod plot;
pub mod report;
pub mod runner;
pub mod trace;
