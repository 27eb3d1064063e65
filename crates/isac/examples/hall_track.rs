//! A target driving through a drawn hall (docs/hall.md): per fusion, the number of LOS
//! transitions per track (links whose state changes between consecutive epochs, from the
//! geometry at the true positions), and the tracker's error in the epochs around a transition
//! (an AP the epoch sensed changed state since the epoch before) against the others.
//!
//! InF-SL, 120 × 60 m, N = 100 APs, 400 MHz, K = 4, J_max = 4, ToA with the windowed first path,
//! every report fused with the residual test, constant velocity 3 m/s, the Kalman tracker,
//! epochs of 20 ms (300 epochs: 18 m a track).
//!
//! `cargo run --release -p isac --example hall_track [-- --tracks T]`

// a measurement program on scenarios it builds itself: a failed one is a bug, shown by the panic
#![allow(clippy::expect_used)]

use isac::edge_server::Method;
use isac::montecarlo::{PointRunner, PointSpec, trial_deployment};
use isac::params::{
    FadingKind, HallLayout, InfSubscenario, LosAware, MotionKind, NlosMode, PilotKind, Ranging, ReportFusion,
    ToaEstimatorKind, TrackerKind,
};
use isac::scenario::Scenario;

fn scenario(los_aware: LosAware, nlos: NlosMode) -> Scenario {
    let mut s = Scenario::default();
    s.channel.fading = FadingKind::Inf;
    s.channel.inf_subscenario = InfSubscenario::Sl;
    s.channel.hall_layout = HallLayout::Drawn;
    s.deployment.area_width_m = 120.0;
    s.deployment.area_height_m = 60.0;
    s.deployment.n_aps = 100;
    s.radio.numerology = Some(3);
    s.follow_numerology(|p| p == "radio.numerology");
    s.frame.j_max = Some(4);
    s.sensing.ranging = Ranging::Toa;
    s.sensing.pilots = PilotKind::Comb;
    s.sensing.comb_symbols = 1;
    s.sensing.first_path_threshold_db = 20.0;
    s.sensing.toa_estimator = ToaEstimatorKind::WindowedFirstPath;
    s.selection.k = 4;
    s.selection.los_aware = los_aware;
    s.estimator.fuse = ReportFusion::All;
    s.estimator.nlos = nlos;
    s.estimator.tracker = TrackerKind::Kalman;
    s.target.motion = MotionKind::ConstantVelocity;
    s.target.speed_mps = 3.0;
    s.track.epochs = 300;
    s.track.epoch_ms = Some(20.0);
    s.validate().expect("a valid scenario");
    s
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let tracks: u64 = args
        .iter()
        .position(|a| a == "--tracks")
        .and_then(|i| args.get(i + 1))
        .map_or(40, |v| v.parse().expect("--tracks: a count"));
    println!("{tracks} tracks of 300 epochs (20 ms, 3 m/s: 18 m) in drawn InF-SL halls, N = 100\n");
    println!(
        "| fusion | transitions per track | in sensed links | error median | p90 | near a transition: median | p90 | epochs | elsewhere: median | p90 |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (label, los_aware, nlos) in [
        ("LOS-aware (law) + residual test", LosAware::Law, NlosMode::ResidualTest),
        ("map selection + residual test", LosAware::Map, NlosMode::ResidualTest),
        ("map selection + map fusion", LosAware::Map, NlosMode::MapResidualTest),
    ] {
        let s = scenario(los_aware, nlos);
        let j_max = s.frame.j_max().expect("J_max");
        let method = Method::proposed(7);
        let spec = PointSpec::new(s.clone(), vec![method.clone()]);
        let runner = PointRunner::new(&spec, 1, 0).expect("a runner");
        let (mut transitions, mut sensed_transitions) = (0u64, 0u64);
        let (mut all, mut near, mut far) = (Vec::new(), Vec::new(), Vec::new());
        for trial in 0..tracks {
            let d = trial_deployment(&s, 1, 0, trial).expect("a deployment");
            let epochs = runner.run_track(trial, &d, &method, j_max, false).expect("a track");
            let mut before: Option<Vec<bool>> = None;
            for e in &epochs {
                let los: Vec<bool> =
                    (0..d.aps.len()).map(|n| d.los_at(n, e.truth).expect("a hall")).collect();
                let sensed: Vec<usize> =
                    e.server.run.steps.iter().flat_map(|st| st.subset.iter().copied()).collect();
                let (mut changed, mut sensed_changed) = (0, false);
                if let Some(b) = &before {
                    for n in 0..los.len() {
                        if b[n] != los[n] {
                            changed += 1;
                            sensed_changed |= sensed.contains(&n);
                            sensed_transitions += u64::from(sensed.contains(&n));
                        }
                    }
                    transitions += changed;
                    all.push(e.error_m);
                    if sensed_changed { near.push(e.error_m) } else { far.push(e.error_m) }
                }
                before = Some(los);
            }
        }
        let t = tracks as f64;
        println!(
            "| {label} | {:.1} | {:.1} | {:.3} m | {:.3} m | {:.3} m | {:.3} m | {} | {:.3} m | {:.3} m |",
            transitions as f64 / t,
            sensed_transitions as f64 / t,
            quantile(&mut all, 0.5),
            quantile(&mut all, 0.9),
            quantile(&mut near, 0.5),
            quantile(&mut near, 0.9),
            near.len(),
            quantile(&mut far, 0.5),
            quantile(&mut far, 0.9),
        );
    }
}
