//! System parameters (Table I and Section IV of the paper), one module per concept, each
//! validating its own part and naming the offending parameter by its dotted path
//! (`selection.k`). [`crate::scenario::Scenario`] composes them and checks what involves
//! several parts; its default is the paper's configuration, with the choices of
//! docs/model.md where the paper is ambiguous.
//!
//! These modules import nothing of the rest of the library but errors, geometry and units,
//! so every other module (the world's and the edge server's) can depend on them.

pub mod channel;
pub mod deployment;
pub mod estimator;
pub mod frame;
pub mod radio;
pub mod selection;
pub mod sensing;
pub mod tracking;

pub use channel::{ChannelParams, FadingKind, HallLayout, InfSubscenario, LinkBudget, LosMode, TdlProfile};
pub use deployment::{ApPlacement, ArrayKind, ArrayOrientation, DeploymentParams};
pub use estimator::{
    EstimatorParams, NlosMode, ReportFusion, StartKind, ToaVariance, TrackerKind, WeightsKind,
};
pub use frame::FrameParams;
pub use radio::RadioParams;
pub use selection::{FirstSubset, LosAware, SelectionParams, SelectorKind};
pub use sensing::{
    BiasCorrection, MusicOrder, PilotKind, Ranging, Sampler, SensingParams, Taper, ToaEstimatorKind,
};
pub use tracking::{MotionKind, TargetParams, TrackParams};

/// Largest RMS delay spread accepted, ns.
pub const MAX_DELAY_SPREAD_NS: f64 = 100_000.0;

/// Largest J_max accepted.
pub const MAX_ITERATIONS: u32 = 100_000;

/// Largest N accepted.
pub const MAX_APS: u64 = 1_000_000;

/// Largest number of subsets the exhaustive selector accepts.
pub const EXHAUSTIVE_LIMIT: f64 = 1e10;
