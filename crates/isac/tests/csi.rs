//! CSI in (docs/csi.md): the world's own echoes, handed out as CSI and sensed again, give its
//! reports bit for bit; the symbol-by-symbol sampler draws the same laws as the exact one; a
//! hand-made noise-free echo is ranged exactly; bad arrays are bad input naming the field.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

use isac::deployment::Deployment;
use isac::montecarlo::trial_deployment;
use isac::params::{FadingKind, InfSubscenario, LosMode, PilotKind, Ranging, Sampler, ToaEstimatorKind};
use isac::report::{RangeReport, RangeSource, SensingPlan};
use isac::scenario::Scenario;
use isac::sensing::csi::Csi;
use isac::sensing::{EchoScratch, Sensor, SimulatedWorld};
use isac::units::SPEED_OF_LIGHT;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rustfft::num_complex::Complex64;

/// The scenarios of the round trip: every ranging, pilot layout, channel and estimator that
/// reads the echo differently.
fn scenarios() -> Vec<(&'static str, Scenario)> {
    let base = || {
        let mut s = Scenario::default();
        s.sensing.sampler = Sampler::Symbols;
        s
    };
    let mut out = Vec::new();
    out.push(("rss awgn", base()));
    let mut s = base();
    s.sensing.ranging = Ranging::Toa;
    s.channel.fading = FadingKind::Rician;
    out.push(("toa rician comb", s));
    let mut s = base();
    s.sensing.ranging = Ranging::Hybrid;
    s.sensing.pilots = PilotKind::Contiguous;
    s.channel.fading = FadingKind::Tdl;
    s.sensing.toa_estimator = ToaEstimatorKind::FirstPath;
    s.sensing.echo_features = true;
    out.push(("hybrid tdl first path features", s));
    let mut s = base();
    s.sensing.ranging = Ranging::ToaAoa;
    s.channel.antennas = 4;
    s.sensing.toa_estimator = ToaEstimatorKind::Music;
    out.push(("toa_aoa music 4 antennas", s));
    let mut s = base();
    s.sensing.ranging = Ranging::Toa;
    s.sensing.comb_symbols = 4;
    s.sensing.doppler = true;
    s.sensing.sampler = Sampler::Exact; // doppler keeps the symbols whatever the sampler
    out.push(("toa doppler", s));
    let mut s = base();
    s.channel.fading = FadingKind::Inf;
    s.channel.inf_subscenario = InfSubscenario::Sl;
    s.channel.inf_los = LosMode::Drawn;
    s.deployment.area_width_m = 120.0;
    s.deployment.area_height_m = 60.0;
    s.sensing.ranging = Ranging::Toa;
    s.sensing.toa_estimator = ToaEstimatorKind::WindowedFirstPath;
    out.push(("toa inf-sl windowed", s));
    out
}

fn occasion(s: &Scenario, d: &Deployment, keep: bool, seed: u64) -> (Vec<RangeReport>, Vec<Csi>) {
    let sensor = Sensor::new(s);
    let mut world = SimulatedWorld::new(d, &sensor, Xoshiro256PlusPlus::seed_from_u64(seed));
    world.set_velocity((2.0, -1.0));
    world.keep_echoes(keep).unwrap();
    let plan = SensingPlan { subset: vec![0, 1, 2, 3], rbs_per_ap: 2 };
    let mut reports = Vec::new();
    world.sense(&plan, &mut reports).unwrap();
    // a second occasion, so that the kept echoes follow the world's stream
    world.sense(&SensingPlan { subset: vec![4, 5, 6], rbs_per_ap: 1 }, &mut reports).unwrap();
    (reports, world.take_echoes())
}

/// Two samples of one law: their means within 4 standard errors of their difference, and their
/// variances too (Var(s²) ≈ (m₄ − σ⁴)/n).
fn assert_same_law(what: &str, a: &[f64], b: &[f64]) {
    let stats = |x: &[f64]| {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        let v = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
        let m4 = x.iter().map(|v| (v - m).powi(4)).sum::<f64>() / n;
        (m, v, m4, n)
    };
    let ((ma, va, ka, na), (mb, vb, kb, nb)) = (stats(a), stats(b));
    let se_mean = (va / na + vb / nb).sqrt();
    assert!((ma - mb).abs() < 4.0 * se_mean, "{what}: means {ma} vs {mb} (SE {se_mean})");
    let se_var = ((ka - va * va) / na + (kb - vb * vb) / nb).sqrt();
    assert!((va - vb).abs() < 4.0 * se_var, "{what}: variances {va} vs {vb} (SE {se_var})");
}

#[test]
fn the_worlds_echo_sensed_again_is_its_report_bit_for_bit() {
    for (name, s) in scenarios() {
        s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        let sensor = Sensor::new(&s);
        for trial in 0..4 {
            let d = trial_deployment(&s, 11, 0, trial).unwrap();
            let (reports, echoes) = occasion(&s, &d, true, trial);
            assert_eq!(echoes.len(), reports.len(), "{name}");
            // keeping the echoes draws nothing
            let (plain, none) = occasion(&s, &d, false, trial);
            assert_eq!(plain, reports, "{name}");
            assert!(none.is_empty());
            let mut scratch = EchoScratch::default();
            for (i, (r, csi)) in reports.iter().zip(&echoes).enumerate() {
                let rbs = if i < 4 { 2 } else { 1 };
                let again = sensor.sense_csi(r.ap, csi, rbs, d.axis(r.ap), &mut scratch).unwrap();
                assert_eq!(&again, r, "{name}, trial {trial}, report {i}");
                // and the comparison can fail: one RE moved by a part in 10⁶ moves the report
                let mut moved = csi.clone();
                moved.y[0] *= 1.0 + 1e-6;
                let other = sensor.sense_csi(r.ap, &moved, rbs, d.axis(r.ap), &mut scratch).unwrap();
                assert_ne!(&other, r, "{name}, trial {trial}, report {i}");
            }
        }
    }
}

#[test]
fn the_symbol_sampler_draws_the_exact_samplers_laws() {
    // the RSS and ToA ranges of an AP at 80 m, 3000 occasions each: the two samplers' means and
    // variances within 4 of their standard errors (a difference of means: SE √(v₁/n + v₂/n))
    let n = 3000;
    let draw = |sampler: Sampler, seed: u64| -> (Vec<f64>, Vec<f64>) {
        let mut s = Scenario::default();
        s.sensing.ranging = Ranging::Hybrid;
        s.channel.fading = FadingKind::Rician;
        s.sensing.sampler = sampler;
        let sensor = Sensor::new(&s);
        let mut scratch = EchoScratch::default();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let (mut rss, mut toa) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let (r, _) = sensor.measure_echo(0, 80.0, 1, &mut rng, &mut scratch).unwrap();
            rss.push(r.range_m);
            toa.push(r.toa.unwrap().range_m);
        }
        (rss, toa)
    };
    let (a_rss, a_toa) = draw(Sampler::Exact, 1);
    let (b_rss, b_toa) = draw(Sampler::Symbols, 2);
    for (what, a, b) in [("rss", a_rss, b_rss), ("toa", a_toa, b_toa)] {
        assert_same_law(what, &a, &b);
    }
}

#[test]
fn a_noise_free_echo_made_by_hand_is_ranged_where_it_was_put() {
    // Y[m, k, l] = a·e^{−j2π f_k τ}, τ = 2d/c, with the scenario's link: the RSS range inverts
    // the radar equation to d, the ToA range finds τ (noise σ² a millionth of the scenario's)
    let mut s = Scenario::default();
    s.sensing.ranging = Ranging::Hybrid;
    s.sensing.comb_symbols = 2;
    let sensor = Sensor::new(&s);
    let rbs = 4;
    let f = sensor.pilot_frequencies_hz(rbs).unwrap();
    let layout = sensor.layout(rbs).unwrap();
    for d in [12.5, 61.0, 140.0] {
        let a = sensor.amplitude(d);
        let tau = 2.0 * d / SPEED_OF_LIGHT;
        let mut y = Vec::new();
        for fk in &f {
            for _ in 0..layout.symbols {
                y.push(Complex64::from_polar(a, -std::f64::consts::TAU * fk * tau));
            }
        }
        let noise_w = sensor.link.noise_w * 1e-6;
        let csi = Csi { y, antennas: 1, subcarriers: f.len(), symbols: layout.symbols, noise_w };
        let r = sensor.sense_csi(3, &csi, rbs, 0.0, &mut EchoScratch::default()).unwrap();
        assert_eq!(r.ap, 3);
        assert_eq!(r.samples, layout.res());
        // P̂ = a² − σ² exactly: the range is d (1 + σ²/a²)^(-1/4)
        let expected = d * (1.0 - noise_w / (a * a)).powf(-0.25);
        assert!((r.range_m / expected - 1.0).abs() < 1e-9, "d = {d}: RSS range {}", r.range_m);
        let toa = r.toa.unwrap().range_m;
        assert!((toa - d).abs() < 1e-3, "d = {d}: ToA range {toa}");
    }
}

#[test]
fn bad_csi_is_bad_input_naming_the_field() {
    let mut s = Scenario::default();
    s.sensing.ranging = Ranging::Toa;
    let sensor = Sensor::new(&s);
    let layout = sensor.layout(1).unwrap();
    let (n, l) = (layout.subcarriers as usize, layout.symbols);
    let good = Csi {
        y: vec![Complex64::new(1e-6, 0.0); n * l as usize],
        antennas: 1,
        subcarriers: n,
        symbols: l,
        noise_w: sensor.link.noise_w,
    };
    let mut scratch = EchoScratch::default();
    assert!(sensor.sense_csi(0, &good, 1, 0.0, &mut scratch).is_ok());
    let error = |csi: &Csi, rbs: u32| {
        sensor.sense_csi(0, csi, rbs, 0.0, &mut EchoScratch::default()).unwrap_err().to_string()
    };
    let mut c = good.clone();
    c.y.pop();
    assert!(error(&c, 1).contains("`csi.y`"), "{}", error(&c, 1));
    let mut c = good.clone();
    let at = (2 * l as usize) + 1; // antenna 0, subcarrier 2, symbol 1
    c.y[at] = Complex64::new(f64::NAN, 0.0);
    assert!(error(&c, 1).contains("`csi[0, 2, 1]`"), "{}", error(&c, 1));
    for bad in [0.0, -1.0, f64::INFINITY] {
        let mut c = good.clone();
        c.noise_w = bad;
        assert!(error(&c, 1).contains("`csi.noise_w`"), "{}", error(&c, 1));
    }
    // another layout's shape
    let e = error(&good, 2);
    assert!(e.contains("`csi`") && e.contains("2 RB(s)"), "{e}");
    let mut c = good.clone();
    c.antennas = 2;
    c.y.extend(good.y.iter().copied());
    assert!(error(&c, 1).contains("`csi`"), "{}", error(&c, 1));
    // a world that does not keep its symbols says what to set
    let d = trial_deployment(&s, 1, 0, 0).unwrap();
    let mut world = SimulatedWorld::new(&d, &sensor, Xoshiro256PlusPlus::seed_from_u64(1));
    let e = world.keep_echoes(true).unwrap_err().to_string();
    assert!(e.contains("`sensing.sampler`") && e.contains("\"symbols\""), "{e}");
}

/// One free-space path of length d: |g| = λ/(4πd), delay d/c, arriving from `azimuth`.
fn free_space(sensor: &Sensor, d: f64, azimuth: f64) -> isac::sensing::csi::PropagationPath {
    let g = sensor.wavelength_m / (4.0 * std::f64::consts::PI * d);
    isac::sensing::csi::PropagationPath {
        delay_s: d / SPEED_OF_LIGHT,
        gain: Complex64::from_polar(g, -std::f64::consts::TAU * d / sensor.wavelength_m),
        azimuth_rad: azimuth,
    }
}

#[test]
fn one_free_space_path_is_the_flat_channels_echo() {
    // noise-free: every RE has the radar equation's amplitude and the round trip's phase slope
    let mut s = Scenario::default();
    s.sensing.ranging = Ranging::Hybrid;
    s.sensing.sampler = Sampler::Symbols;
    let sensor = Sensor::new(&s);
    let f = sensor.pilot_frequencies_hz(1).unwrap();
    let d = 70.0;
    let csi = sensor
        .echo_from_paths::<Xoshiro256PlusPlus>(&[free_space(&sensor, d, 0.0)], 1, 0.0, 0.0, None)
        .unwrap();
    let l = csi.symbols as usize;
    let a = sensor.amplitude(d);
    for (k, fk) in f.iter().enumerate() {
        let y = csi.y[k * l];
        assert!((y.norm() / a - 1.0).abs() < 1e-12, "|Y| = {} against a = {a}", y.norm());
        let rotated = y * Complex64::from_polar(1.0, std::f64::consts::TAU * fk * 2.0 * d / SPEED_OF_LIGHT);
        let first =
            csi.y[0] * Complex64::from_polar(1.0, std::f64::consts::TAU * f[0] * 2.0 * d / SPEED_OF_LIGHT);
        assert!((rotated - first).norm() < 1e-9 * a, "subcarrier {k}: the phase is not e^(-j2π f 2d/c)");
    }
    // with noise: its RSS and ToA ranges have the AWGN echo's mean and variance (4 SE)
    let n = 3000;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(8);
    let mut scratch = EchoScratch::default();
    let (mut a_rss, mut a_toa, mut b_rss, mut b_toa) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        let csi =
            sensor.echo_from_paths(&[free_space(&sensor, d, 0.0)], 1, 0.0, 0.0, Some(&mut rng)).unwrap();
        let r = sensor.sense_csi(0, &csi, 1, 0.0, &mut scratch).unwrap();
        a_rss.push(r.range_m);
        a_toa.push(r.toa.unwrap().range_m);
        let (w, _) = sensor.measure_echo(0, d, 1, &mut rng, &mut scratch).unwrap();
        b_rss.push(w.range_m);
        b_toa.push(w.toa.unwrap().range_m);
    }
    for (what, a, b) in [("rss", a_rss, b_rss), ("toa", a_toa, b_toa)] {
        assert_same_law(what, &a, &b);
    }
}

#[test]
fn a_path_from_the_side_is_found_there_by_the_array() {
    let mut s = Scenario::default();
    s.sensing.ranging = Ranging::ToaAoa;
    s.channel.antennas = 8;
    let sensor = Sensor::new(&s);
    for (axis, azimuth) in [(0.0, 1.2), (0.4, 2.0), (-1.0, -0.2)] {
        let paths = [free_space(&sensor, 40.0, azimuth)];
        let csi = sensor.echo_from_paths::<Xoshiro256PlusPlus>(&paths, 2, axis, 0.0, None).unwrap();
        let r = sensor.sense_csi(0, &csi, 2, axis, &mut EchoScratch::default()).unwrap();
        let aoa = r.aoa.unwrap();
        // a ULA sees φ and its mirror about the axis: one of the two is the path's azimuth
        let wrap =
            |x: f64| (x + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        let off = wrap(aoa.bearing_rad - azimuth)
            .abs()
            .min(aoa.mirror_rad.map_or(f64::INFINITY, |m| wrap(m - azimuth).abs()));
        assert!(
            off < 0.02,
            "axis {axis}, azimuth {azimuth}: bearing {} (mirror {:?})",
            aoa.bearing_rad,
            aoa.mirror_rad
        );
        assert!((r.toa.unwrap().range_m - 40.0).abs() < 0.01);
    }
    let bad = isac::sensing::csi::PropagationPath { delay_s: -1.0, ..free_space(&sensor, 10.0, 0.0) };
    let e = sensor.echo_from_paths::<Xoshiro256PlusPlus>(&[bad], 1, 0.0, 0.0, None).unwrap_err().to_string();
    assert!(e.contains("`paths[0].delay_s`"), "{e}");
}
