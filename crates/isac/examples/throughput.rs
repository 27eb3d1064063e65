//! Trials per second of the proposed method on one core, and what a coarser multi-start grid
//! would change.
//!
//! ```sh
//! cargo run --release -p isac --example throughput -- [trials] [K] [fading] [grid] [other grid]
//! cargo run --release -p isac --example throughput -- 40000 3 awgn 5 2
//! ```
//!
//! Runs the trials of one point (proposed method, ρ = K, M = 1, J_max = 3, seed 1) in order
//! on the calling thread and prints trials/s and the error summary. With a second grid it
//! runs the same trials with that `estimator.grid` and counts the trials whose error changed.

use isac::edge_server::Method;
use isac::montecarlo::stats::Summary;
use isac::montecarlo::{PointResult, PointRunner, PointSpec};
use isac::params::FadingKind;
use isac::scenario::Scenario;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, default: &str| args.get(i).cloned().unwrap_or_else(|| default.to_string());
    let trials: u64 = arg(0, "40000").parse()?;
    if trials == 0 {
        return Err("the number of trials must be at least 1".into());
    }
    let k: usize = arg(1, "3").parse()?;
    let name = arg(2, "awgn");
    let fading = [FadingKind::Awgn, FadingKind::Rayleigh, FadingKind::Rician]
        .into_iter()
        .find(|f| f.name() == name)
        .ok_or_else(|| format!("fading must be awgn, rayleigh or rician, not {name:?}"))?;
    let grid: u32 = arg(3, "5").parse()?;
    let other: Option<u32> = args.get(4).map(|g| g.parse()).transpose()?;

    let (errors, rate) = run(trials, k, fading, grid)?;
    println!("K = {k}, {fading:?}, grid {grid}: {rate:.0} trials/s on one core; {}", summary(&errors));
    if let Some(other) = other {
        let (others, rate) = run(trials, k, fading, other)?;
        println!("K = {k}, {fading:?}, grid {other}: {rate:.0} trials/s on one core; {}", summary(&others));
        let pairs = || errors.iter().zip(&others);
        let same_bits = pairs().filter(|(a, b)| a.to_bits() == b.to_bits()).count();
        let changed: Vec<f64> = pairs().map(|(a, b)| (a - b).abs()).filter(|d| *d > 1e-3).collect();
        let largest = changed.iter().copied().fold(0.0, f64::max);
        println!(
            "of {trials} trials, {same_bits} have the same error bits and {} an error that changed by more than 1 mm (at most {largest:.3} m)",
            changed.len()
        );
    }
    Ok(())
}

/// The per-trial errors of the point and the trials per second.
fn run(trials: u64, k: usize, fading: FadingKind, grid: u32) -> isac::Result<(Vec<f64>, f64)> {
    let mut s = Scenario::default();
    s.frame.j_max = Some(3);
    s.selection.k = k;
    s.channel.fading = fading;
    s.channel.antennas = 1;
    s.estimator.grid = grid;
    let spec = PointSpec::new(s, vec![Method::proposed(1)]);
    let runner = PointRunner::new(&spec, 1, 0)?;
    let start = Instant::now();
    let result: PointResult = runner.run_trials(0..trials)?;
    let rate = trials as f64 / start.elapsed().as_secs_f64();
    Ok((result.cells[0].errors.clone(), rate))
}

fn summary(errors: &[f64]) -> String {
    let s = Summary::of(errors);
    format!(
        "mean error {:.6} m [90 % CI {:.6}, {:.6}], median {:.6} m [90 % CI {:.6}, {:.6}]",
        s.mean, s.ci90_lo, s.ci90_hi, s.median, s.median_ci90_lo, s.median_ci90_hi
    )
}
