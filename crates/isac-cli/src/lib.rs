//! The `isac` command's own code beside its argument parsing: the selector timing of
//! `isac bench-select`. Everything else it runs is in `isac-study` and `isac`.

pub mod bench_select;
