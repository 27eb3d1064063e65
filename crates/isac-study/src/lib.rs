//! # isac-study — the study machinery of isac
//!
//! Everything between "an experiment file" and "tables, `report.md` and plots", for every
//! front end (the `isac` command and the Python package call it; neither re-implements it):
//!
//! - [`experiment`]: experiment files (scenario overrides, sweeps, variants, methods, plots,
//!   paper quotes, `[[reach]]` and `[[compare]]` tables), parsed and validated into points;
//! - [`studies`]: the embedded experiment files and the `reproduce` targets;
//! - [`runner`]: point groups (points that differ only in the budget share one computation),
//!   sharing between experiments, the Monte Carlo computation with progress and cancellation;
//! - [`execute`]: a whole invocation — checkpoints, resume, part files, outputs, `report.md` —
//!   and `merge` of the part files of a sharded run; it reports progress to an [`Observer`];
//! - [`parts`]: the part-file format (checkpoints and shards), verified before it is trusted;
//! - [`output`], [`report`], [`plot`]: CSV/JSON tables with provenance, `report.md`, SVG/PNG;
//! - [`localize`] and [`trace`]: the edge server on a file of reports, and one trial drawn.
//!
//! Errors are typed ([`Error`] with a [`Kind`]): bad input, numerical, interrupted, internal.

pub mod error;
pub mod execute;
pub mod experiment;
pub mod hall_plan;
pub mod localize;
pub mod output;
pub mod parts;
pub mod plot;
pub mod region;
pub mod report;
pub mod runner;
pub mod sense;
pub mod studies;
pub mod ticks;
pub mod trace;
pub mod track;

pub use error::{Context, Error, Kind, Result};
pub use execute::{Job, Observer, RunOptions};
