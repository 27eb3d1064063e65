//! Benchmarks: `cargo bench -p isac` (divan). Compare rows within one run: the exhaustive
//! selector is the baseline of the branch-and-bound one, the per-RE sampler the baseline of the
//! exact one.

#![allow(clippy::unwrap_used, clippy::expect_used)] // benchmarks fail by panicking
#![allow(missing_docs)] // divan generates the items

use divan::Bencher;
use isac::edge_server::Method;
use isac::geometry::Point;
use isac::montecarlo::{PointRunner, PointSpec};
use isac::params::{FadingKind, MusicOrder, PilotKind, Ranging, Sampler, ToaEstimatorKind};
use isac::scenario::Scenario;
use isac::selection::{BranchAndBound, Candidates, Exhaustive, Selector};
use isac::sensing::{EchoScratch, Sensor};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

fn main() {
    divan::main();
}

const TOL: f64 = 1e-12;

/// 64 random deployments of `n` APs in the paper's area, each with a random estimate.
fn deployments(n: usize) -> Vec<(Vec<Point>, Point)> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(n as u64);
    let mut point = move || Point::new(200.0 * rng.random::<f64>(), 200.0 * rng.random::<f64>());
    (0..64).map(|_| ((0..n).map(|_| point()).collect(), point())).collect()
}

mod selection {
    use super::*;

    const EXACT: &[(usize, usize)] = &[(40, 3), (40, 4), (200, 3), (400, 4), (1000, 4), (10_000, 4)];
    const ENUMERABLE: &[(usize, usize)] = &[(40, 3), (40, 4), (200, 3)];

    fn bench_selector(bencher: Bencher, selector: &dyn Selector, n: usize, k: usize) {
        let cases = deployments(n);
        let mut c = Candidates::default();
        let mut i = 0;
        bencher.bench_local(|| {
            i = (i + 1) % cases.len();
            c.update(&cases[i].0, cases[i].1);
            selector.select(&c, k, TOL).unwrap()
        });
    }

    /// P1.1 at an estimate, including the weights and directions of all N candidates.
    #[divan::bench(args = EXACT)]
    fn branch_and_bound(bencher: Bencher, &(n, k): &(usize, usize)) {
        bench_selector(bencher, &BranchAndBound, n, k);
    }

    /// The baseline: the paper's exhaustive search over all C(N, K) subsets.
    #[divan::bench(args = ENUMERABLE, sample_count = 20)]
    fn exhaustive(bencher: Bencher, &(n, k): &(usize, usize)) {
        bench_selector(bencher, &Exhaustive, n, k);
    }

    /// P1.1 with angles (docs/angles.md): ToA + AoA with ULAs at random axes under Rician
    /// fading, the rank-two terms of all N candidates and the exact search of tr(J⁻¹). Compare
    /// with `branch_and_bound` (ranges alone) of the same run.
    fn bench_angles(bencher: Bencher, selector: &dyn Selector, n: usize, k: usize) {
        let mut s = Scenario::default();
        s.sensing.ranging = Ranging::ToaAoa;
        s.sensing.pilots = PilotKind::Comb;
        s.channel.fading = FadingKind::Rician;
        s.channel.antennas = 8;
        let model = isac::weights::WeightModel::new(&s).unwrap();
        let cases = deployments(n);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let axes: Vec<f64> = (0..n).map(|_| std::f64::consts::TAU * rng.random::<f64>()).collect();
        let mut c = Candidates::default();
        let mut i = 0;
        bencher.bench_local(|| {
            i = (i + 1) % cases.len();
            model.candidates_with_axes(&cases[i].0, &axes, cases[i].1, 1, &mut c).unwrap();
            selector.select(&c, k, TOL).unwrap()
        });
    }

    #[divan::bench(args = [(40, 1), (40, 2), (40, 3), (10_000, 2), (10_000, 3)])]
    fn branch_and_bound_angles(bencher: Bencher, &(n, k): &(usize, usize)) {
        bench_angles(bencher, &BranchAndBound, n, k);
    }

    /// Its baseline: exhaustive search with the same angle terms.
    #[divan::bench(args = [(40, 2), (40, 3)], sample_count = 20)]
    fn exhaustive_angles(bencher: Bencher, &(n, k): &(usize, usize)) {
        bench_angles(bencher, &Exhaustive, n, k);
    }
}

mod trial {
    use super::*;

    /// Consecutive trials timed as one sample (trials differ a lot: one sample each would make
    /// a noisy median); the times shown are per trial.
    pub const TRIALS_PER_SAMPLE: u32 = 64;

    pub fn spec(fading: FadingKind, antennas: u32, k: usize) -> PointSpec {
        let mut s = Scenario::default();
        s.channel.fading = fading;
        s.channel.antennas = antennas;
        s.selection.k = k;
        s.frame.j_max = Some(3);
        PointSpec::new(s, vec![Method::proposed(1)])
    }

    /// Times `per_call` consecutive trials per iteration (the next ones each time).
    pub fn bench_trials(bencher: Bencher, spec: &PointSpec, per_call: u64) {
        let runner = PointRunner::new(spec, 1, 0).unwrap();
        let mut t = 0;
        bencher.bench_local(|| {
            t += per_call;
            runner.run_trials(t..t + per_call).unwrap()
        });
    }

    /// One trial of the proposed method (J_max = 3, multi-start WLS), AWGN, M = 1.
    #[divan::bench(args = [3, 4], sample_size = TRIALS_PER_SAMPLE)]
    fn proposed_awgn_m1(bencher: Bencher, k: usize) {
        bench_trials(bencher, &spec(FadingKind::Awgn, 1, k), 1);
    }

    /// 64 trials of the proposed method (AWGN, M = 1) in one call, as the Monte Carlo engine
    /// runs them: one batch, whose P2 problems share the lock-step rounds (divide by 64).
    #[divan::bench(args = [3, 4])]
    fn proposed_awgn_m1_batch_of_64(bencher: Bencher, k: usize) {
        bench_trials(bencher, &spec(FadingKind::Awgn, 1, k), 64);
    }

    /// One trial of the proposed method (J_max = 3), Rayleigh, M = 64.
    #[divan::bench(sample_size = TRIALS_PER_SAMPLE)]
    fn proposed_rayleigh_m64(bencher: Bencher) {
        bench_trials(bencher, &spec(FadingKind::Rayleigh, 64, 3), 1);
    }
}

/// The same trials (proposed, M = 1, K = 3, J_max = 3; AWGN and Rayleigh) with the registers
/// capped at the baseline (SSE2), AVX2 and AVX-512 (`isac::simd`; a CPU without one runs the
/// next narrower): identical results, the ratios are what the two `unsafe` calls buy.
mod simd {
    use super::*;
    use isac::simd::{Registers, with_register_limit};

    fn bench_capped(bencher: Bencher, limit: Registers, fading: FadingKind) {
        with_register_limit(limit, || trial::bench_trials(bencher, &trial::spec(fading, 1, 3), 1));
    }

    #[divan::bench(args = Registers::ALL, sample_size = trial::TRIALS_PER_SAMPLE)]
    fn awgn(bencher: Bencher, limit: Registers) {
        bench_capped(bencher, limit, FadingKind::Awgn);
    }

    #[divan::bench(args = Registers::ALL, sample_size = trial::TRIALS_PER_SAMPLE)]
    fn rayleigh(bencher: Bencher, limit: Registers) {
        bench_capped(bencher, limit, FadingKind::Rayleigh);
    }
}

/// One multi-start P2 solve (eqs. 14-17: the linearised LS solution, the centroid and the 5 × 5
/// grid, lock-step Gauss-Newton) per observation set, over the same 256 sets in every sample:
/// the range reports of a random K-subset of a random deployment, AWGN, M = 1.
mod estimation {
    use super::*;
    use isac::deployment::Deployment;
    use isac::estimation::{Observation, Problem, WlsEstimator};
    use isac::params::StartKind;
    use isac::report::{RangeSource, SensingPlan};
    use isac::selection::random_subset;
    use isac::sensing::SimulatedWorld;

    /// The estimator of the default scenario and 256 observation sets for K = `k`.
    fn fixture(k: usize) -> (WlsEstimator, Vec<Vec<Observation>>) {
        let s = Scenario::default();
        let estimator = WlsEstimator::new(s.estimator.clone(), s.deployment.area());
        (estimator, observation_sets(&s, k))
    }

    fn observation_sets(s: &Scenario, k: usize) -> Vec<Vec<Observation>> {
        let sensor = Sensor::new(s);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(k as u64);
        (0..256)
            .map(|_| {
                let d = Deployment::random(&s.deployment, &mut rng);
                let subset = random_subset(&d.aps, k, TOL, &mut rng).unwrap();
                let mut world = SimulatedWorld::new(&d, &sensor, &mut rng);
                let mut reports = Vec::new();
                world.sense(&SensingPlan { subset, rbs_per_ap: 1 }, &mut reports).unwrap();
                let mut obs = Vec::new();
                WlsEstimator::observations(&d.aps, &reports, &mut obs).unwrap();
                obs
            })
            .collect()
    }

    /// The multi-start P2 problem of each observation set (no previous estimate).
    fn multistart(sets: &[Vec<Observation>]) -> Vec<Problem<'_>> {
        sets.iter().map(|obs| Problem::ranges(obs, StartKind::MultiStart, None)).collect()
    }

    /// 256 solves per iteration (divide the time by 256).
    #[divan::bench(args = [3, 4])]
    fn multistart_256_solves(bencher: Bencher, k: usize) {
        let (estimator, sets) = fixture(k);
        let problems = multistart(&sets);
        bencher
            .bench_local(|| problems.iter().map(|p| estimator.solve(p).unwrap().position().x).sum::<f64>());
    }

    /// The same 256 solves as one batch (`estimate_batch`, as the Monte Carlo engine solves the
    /// problems of 64 trials at a time): the same estimates, fuller lock-step rounds.
    #[divan::bench(args = [3, 4])]
    fn multistart_256_solves_batched(bencher: Bencher, k: usize) {
        let (estimator, sets) = fixture(k);
        let problems = multistart(&sets);
        bencher.bench_local(|| {
            estimator.estimate_batch(&problems).into_iter().map(|e| e.unwrap().position().x).sum::<f64>()
        });
    }
}

mod sensing {
    use super::*;

    fn sensor(sampler: Sampler, antennas: u32) -> Sensor {
        let mut s = Scenario::default();
        s.channel.fading = FadingKind::Rayleigh;
        s.channel.antennas = antennas;
        s.sensing.sampler = sampler;
        Sensor::new(&s)
    }

    /// One AP's range report (ρ/K = 1 RB: 168 REs per antenna), exact O(1) sampler.
    #[divan::bench(args = [1, 64])]
    fn exact(bencher: Bencher, antennas: u32) {
        let s = sensor(Sampler::Exact, antennas);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        bencher.bench_local(|| s.measure(0, 120.0, 168, &mut rng));
    }

    /// The baseline: every antenna's α and every RE's noise drawn, O(M·R).
    #[divan::bench(args = [1, 64])]
    fn per_re(bencher: Bencher, antennas: u32) {
        let s = sensor(Sampler::PerRe, antennas);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        bencher.bench_local(|| s.measure(0, 120.0, 168, &mut rng));
    }

    fn toa_sensor(antennas: u32, pilots: PilotKind, fading: FadingKind) -> Sensor {
        let mut s = Scenario::default();
        s.channel.fading = fading;
        s.channel.antennas = antennas;
        s.sensing.ranging = Ranging::Toa;
        s.sensing.pilots = pilots;
        s.sensing.comb_symbols = 1;
        Sensor::new(&s)
    }

    fn bench_toa(bencher: Bencher, s: &Sensor) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut scratch = EchoScratch::default();
        bencher.bench_local(|| s.measure_echo(0, 120.0, 1, &mut rng, &mut scratch).unwrap());
    }

    /// One AP's ToA (and RSS) report from the per-subcarrier echo of a comb L = 1 (168
    /// subcarriers, one RB of REs) under Rayleigh fading: the exact echo sampler, the FFT
    /// search and the refinement. Compare with `exact` (the RSS report) of the same run.
    #[divan::bench(args = [1, 8, 64])]
    fn toa_comb(bencher: Bencher, antennas: u32) {
        bench_toa(bencher, &toa_sensor(antennas, PilotKind::Comb, FadingKind::Rayleigh));
    }

    /// The same with contiguous pilots (12 subcarriers × 14 symbols).
    #[divan::bench(args = [1, 64])]
    fn toa_contiguous(bencher: Bencher, antennas: u32) {
        bench_toa(bencher, &toa_sensor(antennas, PilotKind::Contiguous, FadingKind::Rayleigh));
    }

    /// The comb under TDL-A (23 taps), 30 ns.
    #[divan::bench(args = [1, 64])]
    fn toa_comb_tdl(bencher: Bencher, antennas: u32) {
        bench_toa(bencher, &toa_sensor(antennas, PilotKind::Comb, FadingKind::Tdl));
    }

    /// The delay estimate alone (docs/first-path.md), by estimator, of one echo of the comb
    /// L = 1 (168 subcarriers) under TDL-A at 30 ns, 120 m: `peak` is the baseline of the
    /// same run. Args: (estimator, M).
    fn delay_fixture(kind: ToaEstimatorKind, antennas: u32) -> (Sensor, EchoScratch) {
        let mut s = toa_sensor(antennas, PilotKind::Comb, FadingKind::Tdl);
        s.toa.kind = kind;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut scratch = EchoScratch::default();
        s.measure_echo(0, 120.0, 1, &mut rng, &mut scratch).unwrap();
        (s, scratch)
    }

    const ESTIMATORS: [(&str, u32); 8] = [
        ("peak", 1),
        ("first_path", 1),
        ("windowed", 1),
        ("music", 1),
        ("peak", 8),
        ("first_path", 8),
        ("windowed", 8),
        ("music", 8),
    ];

    fn kind(name: &str) -> ToaEstimatorKind {
        match name {
            "peak" => ToaEstimatorKind::Peak,
            "first_path" => ToaEstimatorKind::FirstPath,
            "windowed" => ToaEstimatorKind::WindowedFirstPath,
            _ => ToaEstimatorKind::Music,
        }
    }

    #[divan::bench(args = ESTIMATORS)]
    fn delay_estimate(bencher: Bencher, &(name, antennas): &(&str, u32)) {
        let (s, mut scratch) = delay_fixture(kind(name), antennas);
        let layout = s.layout(1).unwrap();
        let search =
            isac::sensing::toa::DelaySearch::new(&layout, s.toa_oversampling, &s.toa, antennas as usize);
        let mut toa = isac::sensing::toa::ToaScratch::default();
        let echo = std::mem::take(&mut scratch.echo);
        bencher.bench_local(|| isac::sensing::toa::estimate_delay(&echo, &search, &mut toa));
    }

    /// Where MUSIC's time goes on the 168-subcarrier comb, which it takes as D = 2 interleaved
    /// sub-combs of 84 (sub-bands of P = 56): `music_subspace` is the smoothed covariance, its
    /// real transform, the eigendecomposition and the signal vectors; `music_eigen(P)` the P × P
    /// real symmetric eigendecomposition alone (P = 112: what one comb of 168 would cost); the
    /// rest of `delay_estimate(music)` is the rectangular spectrum (for the noise test), the
    /// pseudo-spectrum's FFT search and the refinement.
    #[divan::bench(args = [1, 8])]
    fn music_subspace(bencher: Bencher, antennas: u32) {
        let (_, scratch) = delay_fixture(ToaEstimatorKind::Music, antennas);
        let e = &scratch.echo;
        let (d, width) = (2, e.subcarriers / 2);
        let mut data = Vec::new();
        for m in 0..e.antennas {
            for o in 0..d {
                data.extend((0..width).map(|k| e.antenna(m)[o + d * k]));
            }
        }
        let mut music = isac::sensing::music::MusicScratch::default();
        let mut rows = Vec::new();
        bencher.bench_local(|| {
            isac::sensing::music::signal_subspace(
                &data,
                e.antennas * d,
                width,
                56,
                MusicOrder::Mdl,
                &mut music,
                &mut rows,
            )
        });
    }

    #[divan::bench(args = [56, 112])]
    fn music_eigen(bencher: Bencher, p: usize) {
        // a smoothed covariance of the TDL-A echo's sub-combs
        let (_, scratch) = delay_fixture(ToaEstimatorKind::Music, 1);
        let y = scratch.echo.antenna(0);
        let c = faer::Mat::<f64>::from_fn(p, p, |i, j| {
            (0..168 - p).map(|s| (y[s + i] * y[s + j].conj()).re).sum::<f64>()
                + if i == j { 1e-3 } else { 0.0 }
        });
        bencher.bench_local(|| c.self_adjoint_eigen(faer::Side::Lower).map(|e| e.S().column_vector()[0]));
    }

    /// The angle of arrival of one AP's echo (docs/angles.md) alone: the spatial covariance, the
    /// beam-scan grid and the refinement, on an echo of one RB of pilots (contiguous: 12
    /// subcarriers; comb: 168) under AWGN. Compare with `toa_comb` of the same run.
    fn bench_aoa(bencher: Bencher, array: isac::params::ArrayKind, antennas: u32, pilots: PilotKind) {
        let mut s = Scenario::default();
        s.channel.antennas = antennas;
        s.sensing.ranging = Ranging::RssAoa;
        s.deployment.array = array;
        s.sensing.pilots = pilots;
        let sensor = Sensor::new(&s);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut scratch = EchoScratch::default();
        let look =
            isac::sensing::Look { range_m: 120.0, bearing_rad: 1.1, axis_rad: 0.0, range_rate_mps: 0.0 };
        sensor.measure_echo_at(0, look, 1, &mut rng, &mut scratch).unwrap();
        let search = isac::sensing::aoa::AngleSearch::new(isac::array::ArrayGeometry::new(array, antennas));
        let mut aoa = isac::sensing::aoa::AoaScratch::default();
        bencher.bench_local(|| isac::sensing::aoa::estimate_angle_with(&scratch.echo, &search, &mut aoa));
    }

    #[divan::bench(args = [8, 64])]
    fn aoa_ula_contiguous(bencher: Bencher, antennas: u32) {
        bench_aoa(bencher, isac::params::ArrayKind::Ula, antennas, PilotKind::Contiguous);
    }

    #[divan::bench(args = [8, 64])]
    fn aoa_uca_contiguous(bencher: Bencher, antennas: u32) {
        bench_aoa(bencher, isac::params::ArrayKind::Uca, antennas, PilotKind::Contiguous);
    }

    #[divan::bench(args = [8, 64])]
    fn aoa_ula_comb(bencher: Bencher, antennas: u32) {
        bench_aoa(bencher, isac::params::ArrayKind::Ula, antennas, PilotKind::Comb);
    }

    #[divan::bench(args = [8, 64])]
    fn aoa_uca_comb(bencher: Bencher, antennas: u32) {
        bench_aoa(bencher, isac::params::ArrayKind::Uca, antennas, PilotKind::Comb);
    }
}

/// The signal subspace of MUSIC on a wide carrier (docs/first-path.md, docs/performance.md): the
/// comb of 1 and 2 RBs per AP at 400 MHz (numerology 3, 264 RBs: 168 and 336 subcarriers, which
/// the channel's tail keeps whole, D = 1) under TDL-A at 30 ns, 40 m, sub-bands of P = 2n/3 (112
/// and 224). `subspace_full` is the whole subspace by the full eigendecomposition (how it was
/// computed before), `subspace_partial` by the Lanczos iteration (now, from P = 96); against
/// them the smoothed covariance alone, faer's partial (Krylov-Schur) eigensolver of the 24
/// largest, the thin SVD of the forward-backward data matrix, and whole delay estimates of the
/// same echo: the peak (the baseline of the run), MUSIC and ESPRIT. Args: (n, M).
mod subspace {
    use super::*;
    use isac::sensing::music::{MusicScratch, RealCovariance};
    use rustfft::num_complex::Complex64;

    const CASES: [(usize, u32); 4] = [(168, 1), (336, 1), (168, 8), (336, 8)];

    fn scenario(antennas: u32, kind: ToaEstimatorKind) -> Scenario {
        let mut s = Scenario::default();
        s.radio.numerology = Some(3);
        s.frame.n_rb = 264;
        s.radio.wavelength_m = 0.0107;
        s.follow_numerology(|_| false);
        s.channel.fading = FadingKind::Tdl;
        s.channel.delay_spread_ns = 30.0;
        s.channel.antennas = antennas;
        s.sensing.ranging = Ranging::Toa;
        s.sensing.pilots = PilotKind::Comb;
        s.sensing.comb_symbols = 1;
        s.sensing.toa_estimator = kind;
        s
    }

    /// The echo of `n` subcarriers on `antennas`, and its sensor.
    fn echo(n: usize, antennas: u32, kind: ToaEstimatorKind) -> (Sensor, isac::sensing::echo::Echo) {
        let sensor = Sensor::new(&scenario(antennas, kind));
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut scratch = EchoScratch::default();
        sensor.measure_echo(0, 40.0, (n / 168) as u32, &mut rng, &mut scratch).unwrap();
        let e = std::mem::take(&mut scratch.echo);
        assert_eq!(e.subcarriers, n);
        (sensor, e)
    }

    fn p_of(n: usize) -> usize {
        isac::sensing::music::subband(None, n)
    }

    #[divan::bench(args = CASES)]
    fn covariance_only(bencher: Bencher, &(n, m): &(usize, u32)) {
        let (_, e) = echo(n, m, ToaEstimatorKind::Music);
        let mut scratch = MusicScratch::default();
        bencher
            .bench_local(|| RealCovariance::of(&e.y, e.antennas, n, p_of(n), &mut scratch).map(|c| c.dim()));
    }

    /// The signature of the two subspace estimates.
    type Subspace = fn(
        &[Complex64],
        usize,
        usize,
        usize,
        MusicOrder,
        &mut MusicScratch,
        &mut Vec<Complex64>,
    ) -> Option<usize>;

    /// `subspace` of the echo of case (n, M) with the default sub-band and MDL.
    fn bench_subspace(bencher: Bencher, (n, m): (usize, u32), subspace: Subspace) {
        let (_, e) = echo(n, m, ToaEstimatorKind::Music);
        let (mut scratch, mut out) = (MusicScratch::default(), Vec::new());
        bencher
            .bench_local(|| subspace(&e.y, e.antennas, n, p_of(n), MusicOrder::Mdl, &mut scratch, &mut out));
    }

    #[divan::bench(args = CASES)]
    fn subspace_full(bencher: Bencher, &case: &(usize, u32)) {
        bench_subspace(bencher, case, isac::sensing::music::signal_subspace_full);
    }

    #[divan::bench(args = CASES)]
    fn subspace_partial(bencher: Bencher, &case: &(usize, u32)) {
        bench_subspace(bencher, case, isac::sensing::music::signal_subspace);
    }

    /// faer's partial eigensolver of the 24 largest eigenpairs of C (covariance excluded).
    #[divan::bench(args = CASES)]
    fn faer_partial_24(bencher: Bencher, &(n, m): &(usize, u32)) {
        use faer::dyn_stack::{MemBuffer, MemStack};
        use faer::matrix_free::eigen::{
            PartialEigenParams, partial_eigen_scratch, partial_self_adjoint_eigen,
        };
        let (_, e) = echo(n, m, ToaEstimatorKind::Music);
        let p = p_of(n);
        let c = RealCovariance::of(&e.y, e.antennas, n, p, &mut MusicScratch::default()).unwrap();
        let a = c.c.as_ref();
        let params = PartialEigenParams::default();
        let mut buf = MemBuffer::new(partial_eigen_scratch(&a, 24, faer::Par::Seq, params));
        let v0 = faer::Col::<f64>::from_fn(p, |i| 1.0 + (i as f64 * 0.37).sin());
        let mut vecs = faer::Mat::<f64>::zeros(p, 24);
        let mut vals = vec![0.0; 24];
        bencher.bench_local(|| {
            partial_self_adjoint_eigen(
                vecs.as_mut(),
                &mut vals,
                &a,
                v0.as_ref(),
                1e-12,
                faer::Par::Seq,
                MemStack::new(&mut buf),
                params,
            )
            .n_converged_eigen
        });
    }

    /// The thin SVD of the forward-backward data matrix [Y_f, J Y_f*] (P × 2M(n − P + 1)),
    /// whose left singular vectors are the covariance's eigenvectors.
    #[divan::bench(args = CASES)]
    fn thin_svd(bencher: Bencher, &(n, m): &(usize, u32)) {
        let (_, e) = echo(n, m, ToaEstimatorKind::Music);
        let p = p_of(n);
        let k = n + 1 - p;
        let columns = 2 * e.antennas * k;
        let data = faer::Mat::<Complex64>::from_fn(p, columns, |i, j| {
            let (back, j) = (j >= e.antennas * k, j % (e.antennas * k));
            let (a, s) = (j / k, j % k);
            if back { e.antenna(a)[s + p - 1 - i].conj() } else { e.antenna(a)[s + i] }
        });
        bencher.bench_local(|| data.thin_svd().map(|svd| svd.S().column_vector()[0]));
    }

    fn delay(bencher: Bencher, n: usize, m: u32, kind: ToaEstimatorKind) {
        let (s, e) = echo(n, m, kind);
        let layout = s.layout((n / 168) as u32).unwrap();
        let search = isac::sensing::toa::DelaySearch::new(&layout, s.toa_oversampling, &s.toa, m as usize);
        let mut toa = isac::sensing::toa::ToaScratch::default();
        bencher.bench_local(|| isac::sensing::toa::estimate_delay(&e, &search, &mut toa));
    }

    #[divan::bench(args = CASES)]
    fn report_peak(bencher: Bencher, &(n, m): &(usize, u32)) {
        delay(bencher, n, m, ToaEstimatorKind::Peak);
    }

    #[divan::bench(args = CASES)]
    fn report_music(bencher: Bencher, &(n, m): &(usize, u32)) {
        delay(bencher, n, m, ToaEstimatorKind::Music);
    }

    #[divan::bench(args = CASES)]
    fn report_esprit(bencher: Bencher, &(n, m): &(usize, u32)) {
        delay(bencher, n, m, ToaEstimatorKind::Esprit);
    }
}

/// A hall with machines (docs/hall.md): the segment test over the grid against testing every
/// box (the baseline, same run), in the dense halls of TR 38.901 (InF-DH's 120 × 60 m, about
/// 1,650 boxes; InF-DL's 300 × 150 m, about 10,000), and the coverage subset at N = 400.
mod hall {
    use super::*;
    use isac::channel::machines::MachineModel;
    use isac::edge_server::HallMap;
    use isac::floor_plan::FloorPlan;
    use isac::geometry::Area;

    const HALLS: &[(f64, f64)] = &[(120.0, 60.0), (300.0, 150.0)];

    /// A dense hall (r = 0.6, 2 m boxes, 6 m high) and 256 segments between points of its free
    /// floor at 1.5 m.
    fn dense(l: f64, w: f64) -> (FloorPlan, Vec<(Point, Point)>) {
        let area = Area::new(l, w);
        let model = MachineModel { area, density: 0.6, size_m: 2.0, height_m: 6.0 };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let plan = FloorPlan::new(area, 10.0, model.draw(&mut rng), "bench").unwrap();
        let mut free = || loop {
            let p = Point::new(l * rng.random::<f64>(), w * rng.random::<f64>());
            if !plan.inside(p, 1.5) {
                return p;
            }
        };
        let segments = (0..256).map(|_| (free(), free())).collect();
        (plan, segments)
    }

    /// One LOS test over the grid.
    #[divan::bench(args = HALLS)]
    fn los_test_grid(bencher: Bencher, &(l, w): &(f64, f64)) {
        let (plan, seg) = dense(l, w);
        let mut i = 0;
        bencher.bench_local(|| {
            i = (i + 1) % seg.len();
            plan.clear(seg[i].0, 1.5, seg[i].1, 1.5)
        });
    }

    /// The baseline: one LOS test against every box.
    #[divan::bench(args = HALLS)]
    fn los_test_every_box(bencher: Bencher, &(l, w): &(f64, f64)) {
        let (plan, seg) = dense(l, w);
        let mut i = 0;
        bencher.bench_local(|| {
            i = (i + 1) % seg.len();
            plan.clear_brute_force(seg[i].0, 1.5, seg[i].1, 1.5)
        });
    }

    /// S^(0) for coverage with N = 400 APs on the free floor of the hall (K = 4, ranges).
    #[divan::bench(args = HALLS, sample_count = 10)]
    fn coverage_subset_400(bencher: Bencher, &(l, w): &(f64, f64)) {
        let (plan, seg) = dense(l, w);
        let aps: Vec<Point> = seg.iter().flat_map(|(a, b)| [*a, *b]).take(400).collect();
        let map = HallMap { plan: &plan, ap_height_m: 1.5, target_height_m: 1.5 };
        bencher.bench_local(|| map.coverage_subset(&aps, 4, false, TOL));
    }
}

/// CSI in (docs/csi.md): one AP's report from a given echo against the world's own report
/// (drawing the echo symbol by symbol and estimating from it) in the same run, ToA on the comb
/// of 168 subcarriers, M = 1 / 8; and the echo of one propagation path built from it.
mod csi {
    use super::*;
    use isac::sensing::csi::{Complex64, PropagationPath};

    fn sensor(antennas: u32) -> Sensor {
        let mut s = Scenario::default();
        s.channel.antennas = antennas;
        s.sensing.ranging = Ranging::Toa;
        s.sensing.pilots = PilotKind::Comb;
        s.sensing.comb_symbols = 1;
        s.sensing.sampler = Sampler::Symbols;
        Sensor::new(&s)
    }

    fn path(s: &Sensor) -> [PropagationPath; 1] {
        let d = 120.0;
        let g = s.wavelength_m / (4.0 * std::f64::consts::PI * d);
        [PropagationPath {
            delay_s: d / isac::units::SPEED_OF_LIGHT,
            gain: Complex64::new(g, 0.0),
            azimuth_rad: 0.0,
        }]
    }

    /// The baseline: the world's report (the echo drawn, then the estimators).
    #[divan::bench(args = [1, 8])]
    fn world_report(bencher: Bencher, antennas: u32) {
        let s = sensor(antennas);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut scratch = EchoScratch::default();
        bencher.bench_local(|| s.measure_echo(0, 120.0, 1, &mut rng, &mut scratch).unwrap());
    }

    /// The report from a given echo (loaded, then the same estimators).
    #[divan::bench(args = [1, 8])]
    fn sense_csi(bencher: Bencher, antennas: u32) {
        let s = sensor(antennas);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let csi = s.echo_from_paths(&path(&s), 1, 0.0, 0.0, Some(&mut rng)).unwrap();
        let mut scratch = EchoScratch::default();
        bencher.bench_local(|| s.sense_csi(0, &csi, 1, 0.0, &mut scratch).unwrap());
    }

    /// The echo of one path with its noise drawn.
    #[divan::bench(args = [1, 8])]
    fn echo_from_paths(bencher: Bencher, antennas: u32) {
        let s = sensor(antennas);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        bencher.bench_local(|| s.echo_from_paths(&path(&s), 1, 0.0, 0.0, Some(&mut rng)).unwrap());
    }
}
