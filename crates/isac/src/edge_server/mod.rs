//! The edge server: Algorithm 1 as one loop over range reports, with the paper's methods as
//! strategies over that loop.
//!
//! The edge server knows the AP positions, K and its solvers; it never sees the target. Each
//! sensing iteration is: plan (which subnetworks sense, with how many RBs) → the world senses
//! ([`RangeSource`](crate::report::RangeSource)) → reports → WLS estimate (P2) → next plan.
//! A [`Method`] differs from another only in how it plans ([`Planning`]), where its WLS starts
//! ([`Method::warm_start`]) and how its occasions' estimates make the final one
//! ([`OccasionFusion`]).
//!
//! [`EdgeServer::run`] is that loop against a source of reports; a [`Session`] is the same run
//! driven by its caller one sensing occasion at a time, which is how the Monte Carlo engine
//! solves the P2 problems of many trials in one batch, and how reports that arrive one
//! occasion at a time can be fed in.
//!
//! | concept | file |
//! |---|---|
//! | the methods and their strategies | `method.rs` |
//! | the edge server of a scenario ([`ServerModel`]) | `model.rs` |
//! | the edge server over a deployment's APs ([`EdgeServer`]) | `server.rs` |
//! | a run occasion by occasion, its state machine ([`Session`]) | `session.rs` |
//! | blocked links: the screen, the residual test, robust fusion, the map's exclusion | `nlos.rs` |
//! | the hall's floor plan: predicted visibility, coverage of the first subset | `map.rs` |
//! | what a run leaves ([`Step`], [`Outcome`], [`IterationTrace`]) | `outcome.rs` |
//! | the edge server's counts of degenerate events ([`Diagnostics`]) | `diagnostics.rs` |

mod diagnostics;
pub mod map;
mod method;
mod model;
pub mod nlos;
mod outcome;
mod server;
mod session;

pub use diagnostics::Diagnostics;
pub use map::HallMap;
pub use method::{Method, OccasionFusion, Planning};
pub use model::ServerModel;
pub use nlos::ROBUST_ITERATIONS;
pub use outcome::{IterationTrace, Outcome, Step};
pub use server::{EdgeServer, MapUse};
pub use session::Session;
