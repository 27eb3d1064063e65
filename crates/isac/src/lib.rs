//! # isac — cooperative localization with ISAC-empowered in-X subnetworks
//!
//! A library implementation of *"Toward ISAC-empowered subnetworks: Cooperative localization
//! and iterative node selection"* (Nozari, Leyva-Mayorga, Saggese, Berardinelli). N
//! subnetworks (APs) are dropped in an area with one target. In every sensing iteration an
//! edge server picks K of them; each estimates its range to the target from the received
//! signal strength of its echo (eqs. 2-5) and reports it; the edge server fuses the ranges by
//! Gauss-Newton weighted least squares (P2, eqs. 14-17) and picks the next subset by
//! minimising the weighted GDOP at the new estimate (P1.1, eqs. 10-13), until the subset
//! repeats or the J_max iterations of the frame (eq. 1) are used up (Algorithm 1).
//!
//! The code keeps the paper's two sides apart:
//! - the **world** — [`deployment`], [`channel`], [`sensing`] — holds the ground truth and
//!   produces [`report::RangeReport`]s;
//! - the **edge server** — [`selection`], [`estimation`], [`weights`], [`edge_server`] — sees
//!   only AP positions, system parameters and reports, so the same code runs on real
//!   measurements.
//!
//! [`montecarlo`] wires both into trials and statistics; [`frame`] computes the
//! communication side (throughput loss, sum-rate); [`pilots`] places the pilot REs on the
//! carrier and [`bounds`] holds the Cramér–Rao bounds, both shared by the two sides.
//! [`scenario::Scenario::default()`] is the paper's configuration (with the choices of
//! docs/model.md where the paper is ambiguous).
//!
//! Beyond the paper (docs/beyond.md), every addition is a parameter whose default is the paper:
//! time-of-arrival and hybrid ranging from the per-subcarrier echo ([`sensing::echo`],
//! [`sensing::toa`]), comb pilot layouts, tapped-delay-line channels ([`channel::tdl`]), fusion
//! of every report of a trial and fading-aware weights ([`weights`]).
//!
//! ```
//! use isac::edge_server::Method;
//! use isac::montecarlo::{run_point, PointSpec, RunConfig};
//! use isac::scenario::Scenario;
//!
//! // Fig. 3 at J_max = 3: the proposed method under AWGN, 200 trials.
//! let mut scenario = Scenario::default();
//! scenario.frame.j_max = Some(3);
//! let spec = PointSpec::new(scenario, vec![Method::proposed(1)]);
//! let cfg = RunConfig::new(1, 0, 0..200);
//! let result = run_point(&spec, &cfg, &|_| {}).unwrap();
//! let summary = &result.summaries(&spec)[0];
//! assert!(summary.error.median < 0.05); // a few centimetres
//! ```

#![deny(missing_docs)]

pub mod array;
pub mod bounds;
pub mod channel;
pub mod deployment;
pub mod edge_server;
pub mod error;
pub mod estimation;
pub mod floor_plan;
pub mod frame;
pub mod geometry;
pub mod information;
pub mod montecarlo;
pub mod params;
pub mod pilots;
pub mod report;
pub mod scenario;
pub mod selection;
pub mod sensing;
pub mod simd;
pub mod special;
pub mod tracking;
pub mod units;
pub mod weights;

pub use error::{Error, Result};

#[cfg(test)]
mod test_support;

/// The Rust examples of the README, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;
