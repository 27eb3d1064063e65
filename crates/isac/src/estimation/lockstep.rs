//! Every Gauss-Newton start of one P2 solve, or of a batch of solves, advanced in lock-step.
//!
//! The starts of the multi-start estimator are independent runs of eqs. (15)-(17) with the
//! line search and projection of [`super::WlsEstimator::run`]. Laid out as structure of
//! arrays, one round advances every run by one evaluation, so the square roots and
//! divisions that bound a single run's latency are issued for a vector's width of runs at
//! once (4 in AVX2 registers, 8 in AVX-512's) and vectorise. Every run performs exactly the
//! IEEE operations of a run on its own, in the same order, so the result is bit-identical to
//! [`reference::run`] whatever the batching or the instruction set (no fused multiply-add,
//! no reordered sums).
//!
//! At the end of a solve a few runs are often left halving their line-search steps for tens
//! of rounds, one evaluation per round; there [`halving_round`] spends the idle lanes on the
//! halvings that those runs would try next, which changes the number of rounds, not the runs.
//!
//! A batch ([`run_batch`]: the solves of many trials, [`super::WlsEstimator::estimate_batch`])
//! puts the runs of many solves through one block: the lanes freed by one solve's runs take
//! the next solve's, so the rounds stay full until the batch ends instead of thinning out at
//! the end of every solve. Each lane then carries its own run's observations ([`PerLane`])
//! instead of sharing those of the one solve ([`Shared`]); the arithmetic is the same.

use super::{Linearisation, MAX_HALVINGS, Observation, Run, StopReason};
use crate::geometry::{Area, Point};
use crate::params::EstimatorParams;

/// Runs advanced together; further starts take the place of finished runs. A block is `C`
/// chunks of `W` lanes (`W · C = BLOCK`), one chunk per vector register.
pub const BLOCK: usize = 32;
const _: () = assert!(BLOCK <= 64, "a block's ended lanes are a u64 bit set");

type Lanes<const W: usize, const C: usize> = [[f64; W]; C];

/// How a run left the last round (0: still running).
/// (Lane state is kept as `f64`, flags and counts included, so that a round is one vector
/// width throughout; counts up to 2⁵³ are exact.)
const RUNNING: f64 = 0.0;
const CONVERGED: f64 = 1.0;
const MAX_ITERATIONS: f64 = 2.0;
const SINGULAR: f64 = 3.0;
const ESCAPED: f64 = 4.0;

/// The estimator settings as the inner loop reads them.
#[derive(Debug, Clone, Copy)]
pub(super) struct Settings {
    pub(super) tolerance: f64,
    pub(super) singular_rel_tol: f64,
    pub(super) max_iterations: u32,
    pub(super) line_search: bool,
    pub(super) clip: bool,
    width: f64,
    height: f64,
    pub(super) centre: Point,
    pub(super) escape_radius: f64,
    pub(super) min_scale: f64,
    /// The squared distances whose rounded square root is ≤ `tolerance`, resp. ≤
    /// `escape_radius`, are those ≤ these thresholds ([`sqrt_le_threshold`]).
    tolerance_sq: f64,
    escape_radius_sq: f64,
}

impl Settings {
    pub(super) fn new(p: &EstimatorParams, area: Area, escape_diagonals: f64) -> Self {
        let escape_radius = escape_diagonals * Point::new(area.width, area.height).norm();
        Settings {
            tolerance: p.tolerance_m,
            singular_rel_tol: p.singular_rel_tol,
            max_iterations: p.max_iterations,
            line_search: p.line_search,
            clip: p.clip_to_area,
            width: area.width,
            height: area.height,
            centre: area.centre(),
            escape_radius,
            min_scale: 0.5f64.powi(MAX_HALVINGS),
            tolerance_sq: sqrt_le_threshold(p.tolerance_m),
            escape_radius_sq: sqrt_le_threshold(escape_radius),
        }
    }

    /// [`Area::clamp`] when clipping is on (the same comparisons as `f64::clamp`, whose
    /// bounds assertion would keep the round from vectorising).
    #[inline(always)]
    fn project(&self, x: f64, y: f64) -> (f64, f64) {
        let clamp = |v: f64, hi: f64, nan: f64| {
            let v = if v.is_nan() { nan } else { v };
            let v = if v < 0.0 { 0.0 } else { v };
            if v > hi { hi } else { v }
        };
        let (cx, cy) = (clamp(x, self.width, self.centre.x), clamp(y, self.height, self.centre.y));
        if self.clip { (cx, cy) } else { (x, y) }
    }

    /// The projection of a point (the starts' and the runs' end points).
    pub(super) fn project_point(&self, q: Point) -> Point {
        let (x, y) = self.project(q.x, q.y);
        Point::new(x, y)
    }
}

/// The largest `x` with `fl(√x) ≤ t` (t ≥ 0 finite): since the correctly rounded square
/// root is monotone, `x ≤ threshold` ⟺ `fl(√x) ≤ t` for every `x` (NaN fails both), so a
/// distance test needs no square root and gives the same answer bit for bit.
pub(super) fn sqrt_le_threshold(t: f64) -> f64 {
    if !(t.is_finite() && t >= 0.0) {
        return t;
    }
    let mut x = t * t;
    while x.sqrt() <= t && x < f64::INFINITY {
        x = x.next_up();
    }
    while x.sqrt() > t {
        x = x.next_down();
    }
    x
}

/// One P2 solve of a batch: its observations and its starts (already projected when
/// clipping is on).
#[derive(Debug, Clone, Copy)]
pub(super) struct Solve<'a> {
    pub obs: &'a [Observation],
    pub starts: &'a [Point],
}

/// Where the lanes of a block find the observations of their runs: shared by every lane when
/// the block runs one solve ([`Shared`]), each lane its own in a batch of solves ([`PerLane`]).
trait LaneObservations<const W: usize, const C: usize> {
    /// The number of observations of every run.
    fn len(&self) -> usize;
    /// Observation `k` of the lanes of chunk `c`: anchor x, anchor y, range and weight.
    fn chunk(&self, k: usize, c: usize) -> [[f64; W]; 4];
    /// Lane `lane` takes on the observations `obs` of its new run.
    fn set(&mut self, lane: usize, obs: &[Observation]);
    /// Lane `to` takes on the observations of lane `from`.
    fn relocate(&mut self, from: (usize, usize), to: (usize, usize));
    /// Lane `l` of chunk 0 takes on the observations of lane `l mod N` ([`seed_halvings`]).
    fn spread<const N: usize>(&mut self);
}

/// The observations of the one solve that a block runs.
struct Shared<'a>(&'a [Observation]);

impl<const W: usize, const C: usize> LaneObservations<W, C> for Shared<'_> {
    fn len(&self) -> usize {
        self.0.len()
    }

    #[inline(always)]
    fn chunk(&self, k: usize, _: usize) -> [[f64; W]; 4] {
        let o = &self.0[k];
        [[o.anchor.x; W], [o.anchor.y; W], [o.range; W], [o.weight; W]]
    }

    fn set(&mut self, _: usize, _: &[Observation]) {}

    fn relocate(&mut self, _: (usize, usize), _: (usize, usize)) {}

    fn spread<const N: usize>(&mut self) {}
}

/// The observations of each lane's run in a batch of solves (as many for every solve), lane-wise:
/// per observation, anchor x, anchor y, range and weight.
struct PerLane<const W: usize, const C: usize>(Vec<[Lanes<W, C>; 4]>);

impl<const W: usize, const C: usize> PerLane<W, C> {
    fn new(observations: usize) -> Self {
        PerLane(vec![[[[0.0; W]; C]; 4]; observations])
    }
}

impl<const W: usize, const C: usize> LaneObservations<W, C> for PerLane<W, C> {
    fn len(&self) -> usize {
        self.0.len()
    }

    #[inline(always)]
    fn chunk(&self, k: usize, c: usize) -> [[f64; W]; 4] {
        let [x, y, r, w] = &self.0[k];
        [x[c], y[c], r[c], w[c]]
    }

    fn set(&mut self, lane: usize, obs: &[Observation]) {
        let (c, l) = (lane / W, lane % W);
        for ([x, y, r, w], o) in self.0.iter_mut().zip(obs) {
            (x[c][l], y[c][l], r[c][l], w[c][l]) = (o.anchor.x, o.anchor.y, o.range, o.weight);
        }
    }

    fn relocate(&mut self, (fc, fl): (usize, usize), (tc, tl): (usize, usize)) {
        for lanes in self.0.iter_mut().flatten() {
            lanes[tc][tl] = lanes[fc][fl];
        }
    }

    #[inline(always)]
    fn spread<const N: usize>(&mut self) {
        for lanes in self.0.iter_mut().flatten() {
            lanes[0] = std::array::from_fn(|l| lanes[0][l % N]);
        }
    }
}

/// The runs of a batch of solves in order: solve by solve, start by start.
struct Queue<'a> {
    solves: &'a [Solve<'a>],
    solve: usize,
    start: usize,
    index: usize,
}

impl<'a> Queue<'a> {
    fn new(solves: &'a [Solve<'a>]) -> Self {
        Queue { solves, solve: 0, start: 0, index: 0 }
    }

    /// The next run: its index in the batch, its start and its solve's observations.
    fn pop(&mut self) -> Option<(usize, Point, &'a [Observation])> {
        while let Some(solve) = self.solves.get(self.solve) {
            if let Some(&p) = solve.starts.get(self.start) {
                self.start += 1;
                self.index += 1;
                return Some((self.index - 1, p, solve.obs));
            }
            (self.solve, self.start) = (self.solve + 1, 0);
        }
        None
    }
}

/// The state of up to [`BLOCK`] runs, `C` chunks of `W` lanes; lanes `0..active` are running.
struct Block<const W: usize, const C: usize, O> {
    active: usize,
    /// Which run of the batch each lane runs.
    index: [usize; BLOCK],
    /// The observations of each lane's run.
    obs: O,
    /// Whether `p` is a trial step from `q` (else it is the run's start).
    trial: Lanes<W, C>,
    iterations: Lanes<W, C>,
    outcome: Lanes<W, C>,
    /// Where the next linearisation is wanted.
    px: Lanes<W, C>,
    py: Lanes<W, C>,
    /// The current iterate and its cost.
    qx: Lanes<W, C>,
    qy: Lanes<W, C>,
    cost_q: Lanes<W, C>,
    /// The Gauss-Newton step from q and the line-search scale on it.
    sx: Lanes<W, C>,
    sy: Lanes<W, C>,
    scale: Lanes<W, C>,
}

impl<const W: usize, const C: usize, O: LaneObservations<W, C>> Block<W, C, O> {
    const SHAPE: () =
        assert!(W * C == BLOCK && W <= HALVINGS.len(), "a block is BLOCK lanes, ≤ 8 to a chunk");

    const fn at(lane: usize) -> (usize, usize) {
        (lane / W, lane % W)
    }

    fn new(obs: O) -> Self {
        let () = Self::SHAPE;
        Block {
            active: 0,
            index: [0; BLOCK],
            obs,
            trial: [[0.0; W]; C],
            iterations: [[0.0; W]; C],
            outcome: [[RUNNING; W]; C],
            px: [[0.0; W]; C],
            py: [[0.0; W]; C],
            qx: [[0.0; W]; C],
            qy: [[0.0; W]; C],
            cost_q: [[0.0; W]; C],
            sx: [[0.0; W]; C],
            sy: [[0.0; W]; C],
            scale: [[1.0; W]; C],
        }
    }

    /// Lane `lane` starts run `index` at the (projected) point `p`, with observations `obs`.
    fn start(&mut self, lane: usize, (index, p, obs): (usize, Point, &[Observation])) {
        let (c, l) = Self::at(lane);
        self.index[lane] = index;
        self.obs.set(lane, obs);
        self.trial[c][l] = 0.0;
        self.iterations[c][l] = 0.0;
        self.outcome[c][l] = RUNNING;
        self.px[c][l] = p.x;
        self.py[c][l] = p.y;
    }

    /// Moves the run in lane `from` to lane `to`.
    fn relocate(&mut self, from: usize, to: usize) {
        let ((fc, fl), (tc, tl)) = (Self::at(from), Self::at(to));
        self.index[to] = self.index[from];
        for lanes in self.state() {
            lanes[tc][tl] = lanes[fc][fl];
        }
        self.obs.relocate((fc, fl), (tc, tl));
    }

    /// Every per-lane state array.
    fn state(&mut self) -> [&mut Lanes<W, C>; 11] {
        [
            &mut self.trial,
            &mut self.iterations,
            &mut self.outcome,
            &mut self.px,
            &mut self.py,
            &mut self.qx,
            &mut self.qy,
            &mut self.cost_q,
            &mut self.sx,
            &mut self.sy,
            &mut self.scale,
        ]
    }

    /// The run that ended in lane `lane`.
    fn finished(&self, lane: usize, s: &Settings) -> Run {
        let (c, l) = Self::at(lane);
        let outcome = self.outcome[c][l];
        let stop = if outcome == CONVERGED {
            StopReason::Converged
        } else if outcome == MAX_ITERATIONS {
            StopReason::MaxIterations
        } else if outcome == SINGULAR {
            StopReason::Singular
        } else {
            StopReason::Escaped
        };
        Run {
            position: s.project_point(Point::new(self.qx[c][l], self.qy[c][l])),
            cost: self.cost_q[c][l],
            stop,
            iterations: self.iterations[c][l] as u32,
        }
    }
}

/// Gauss-Newton runs from every start (already projected when clipping is on), in start
/// order: the same runs as [`reference::run`] from each start.
///
/// On x86-64 CPUs with AVX2 the rounds run in 256-bit registers, 4 lanes to a chunk, and
/// with AVX-512 in 512-bit registers, 8 lanes to a chunk ([`crate::simd`]); the results are
/// the same bits either way.
pub(super) fn run_all(s: &Settings, obs: &[Observation], starts: &[Point], out: &mut Vec<Run>) {
    let solves = [Solve { obs, starts }];
    crate::simd::dispatch_by_width(
        out,
        #[inline(always)]
        |out| run_chunked::<4, 8, _>(s, &solves, Shared(obs), out),
        #[inline(always)]
        |out| run_chunked::<8, 4, _>(s, &solves, Shared(obs), out),
    )
}

/// The runs of every start of every solve, solve by solve in start order, advanced together:
/// lanes freed by one solve's runs take the next solve's, so that the rounds stay full until
/// the batch ends. Every solve must have as many observations.
pub(super) fn run_batch(s: &Settings, solves: &[Solve], out: &mut Vec<Run>) {
    if let [solve] = solves {
        // the lanes share the one solve's observations
        return run_all(s, solve.obs, solve.starts, out);
    }
    let observations = solves.first().map_or(0, |solve| solve.obs.len());
    crate::simd::dispatch_by_width(
        out,
        #[inline(always)]
        |out| run_chunked::<4, 8, _>(s, solves, PerLane::new(observations), out),
        #[inline(always)]
        |out| run_chunked::<8, 4, _>(s, solves, PerLane::new(observations), out),
    )
}

/// [`run_batch`] (or [`run_all`], with `obs` shared by all lanes) with chunks of `W` lanes,
/// for any CPU (inlined into the dispatched builds).
#[inline(always)]
fn run_chunked<const W: usize, const C: usize, O: LaneObservations<W, C>>(
    s: &Settings,
    solves: &[Solve],
    obs: O,
    out: &mut Vec<Run>,
) {
    // a local copy: the compiler then knows that no store to the block changes a setting
    // (through the dispatch closure's captures it cannot), which the rounds need to vectorise
    let settings = *s;
    let s = &settings;
    assert!(
        solves.iter().all(|solve| solve.obs.len() == obs.len()),
        "a batch's solves have as many observations"
    );
    out.clear();
    out.resize(
        solves.iter().map(|solve| solve.starts.len()).sum(),
        Run { position: Point::default(), cost: 0.0, stop: StopReason::Singular, iterations: 0 },
    );
    let mut block = Block::<W, C, O>::new(obs);
    let mut queue = Queue::new(solves);
    while block.active < BLOCK {
        let Some(run) = queue.pop() else { break };
        block.start(block.active, run);
        block.active += 1;
    }
    while block.active > 0 {
        #[cfg(test)]
        tests::count(|c| c.rounds += 1);
        let ended = if s.line_search && block.active < W {
            halving_round(s, &mut block)
        } else {
            let mut ended: u64 = 0;
            for c in 0..block.active.div_ceil(W) {
                ended |= advance_chunk(s, &mut block, c).0 << (c * W);
            }
            ended & lanes_below(block.active)
        };
        if ended != 0 {
            retire_finished(s, &mut block, ended, &mut queue, out);
        }
    }
}

/// The bit set of lanes `0..n`.
const fn lanes_below(n: usize) -> u64 {
    if n >= 64 { u64::MAX } else { (1 << n) - 1 }
}

/// A round in the tail of a solve, when the `n < W` runs left all sit in chunk 0: its idle
/// lanes try ahead the halvings of the line search.
///
/// A rejected trial keeps q, its cost and the step and halves the scale, so the points that
/// a run will try next if its trials go on being rejected are known before the round. Lane
/// `l ≥ n` becomes a copy of run `l mod n` that is `⌊l / n⌋` halvings further on; after the
/// round each run takes on the state of its first copy (itself included) that did not end in
/// a rejection followed by a further halving, or of its deepest copy. A copy performs exactly
/// the operations that its run would perform in the later rounds, so every run is the same
/// bit for bit; it needs fewer rounds. (One or two runs are often left halving for tens of
/// rounds at the end of a solve, each round then waiting on the square roots and divisions of
/// a single evaluation.)
#[inline(always)]
fn halving_round<const W: usize, const C: usize, O: LaneObservations<W, C>>(
    s: &Settings,
    b: &mut Block<W, C, O>,
) -> u64 {
    // `$f::<W, C, n, _>` with the run count n (1 ≤ n < W ≤ 8) as a constant
    macro_rules! with_runs {
        ($n:expr, $f:ident ( $($arg:expr),* )) => {
            match $n {
                1 => $f::<W, C, 1, _>($($arg),*),
                2 => $f::<W, C, 2, _>($($arg),*),
                3 => $f::<W, C, 3, _>($($arg),*),
                4 => $f::<W, C, 4, _>($($arg),*),
                5 => $f::<W, C, 5, _>($($arg),*),
                6 => $f::<W, C, 6, _>($($arg),*),
                _ => $f::<W, C, 7, _>($($arg),*),
            }
        };
    }
    let n = b.active;
    with_runs!(n, seed_halvings(s, b));
    let (ended, continued) = advance_chunk(s, b, 0);
    with_runs!(n, adopt_halvings(b, ended, continued))
}

/// 0.5^d, exactly.
const HALVINGS: [f64; 8] = [1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125, 0.015625, 0.0078125];

/// Lanes `N..W` of chunk 0 become the copies of [`halving_round`]: lane `l` copies lane
/// `l mod N` with the scale multiplied by `0.5^⌊l / N⌋` (exact, as repeated halving is) and
/// the trial point at that scale, computed as a rejected trial computes it. (The outcome is
/// not copied: a round writes it without reading it.)
#[inline(always)]
fn seed_halvings<const W: usize, const C: usize, const N: usize, O: LaneObservations<W, C>>(
    s: &Settings,
    b: &mut Block<W, C, O>,
) {
    let spread = |v: [f64; W]| -> [f64; W] { std::array::from_fn(|l| v[l % N]) };
    for lanes in [&mut b.trial, &mut b.iterations, &mut b.qx, &mut b.qy, &mut b.cost_q, &mut b.sx, &mut b.sy]
    {
        lanes[0] = spread(lanes[0]);
    }
    b.obs.spread::<N>();
    let scale = spread(b.scale[0]);
    let (px, py) = (b.px[0], b.py[0]);
    for l in 0..W {
        let depth_scale = scale[l] * HALVINGS[l / N];
        let (x, y) = trial_point(s, b.qx[0][l], b.qy[0][l], b.sx[0][l], b.sy[0][l], depth_scale);
        b.scale[0][l] = depth_scale;
        b.px[0][l] = if l < N { px[l] } else { x };
        b.py[0][l] = if l < N { py[l] } else { y };
    }
}

/// Gives each run `r < N` the state of its copy `r + d·N` for the first depth d whose trial
/// did not continue (`continued`: rejected, with a further halving to try), or of its deepest
/// copy, and returns the runs' `ended` bits taken from the copies they adopted.
#[inline(always)]
fn adopt_halvings<const W: usize, const C: usize, const N: usize, O: LaneObservations<W, C>>(
    b: &mut Block<W, C, O>,
    ended: u64,
    continued: u64,
) -> u64 {
    let mut runs_ended = ended & lanes_below(N);
    for run in 0..N {
        let mut lane = run;
        while continued >> lane & 1 == 1 && lane + N < W {
            lane += N;
        }
        if lane != run {
            for lanes in b.state() {
                lanes[0][run] = lanes[0][lane];
            }
            // the run's own trial continued, so its own bit is clear
            runs_ended |= (ended >> lane & 1) << run;
        }
    }
    runs_ended
}

/// Records the runs that ended (the lanes set in `ended`) and gives their lanes to further
/// starts or, when none is left, to the last running lane, so that lanes `0..active` stay
/// the running ones. Lanes are retired from the highest down, so a lane moved down has
/// already been looked at.
fn retire_finished<const W: usize, const C: usize, O: LaneObservations<W, C>>(
    s: &Settings,
    block: &mut Block<W, C, O>,
    mut ended: u64,
    queue: &mut Queue,
    out: &mut [Run],
) {
    while ended != 0 {
        let lane = 63 - ended.leading_zeros() as usize;
        ended &= !(1 << lane);
        out[block.index[lane]] = block.finished(lane, s);
        if let Some(run) = queue.pop() {
            block.start(lane, run);
        } else {
            block.active -= 1;
            block.relocate(block.active, lane);
        }
    }
}

/// One round for the `W` lanes of chunk `c`: the linearisation at each lane's pending
/// point, then the step of [`super::WlsEstimator::run`]'s state machine. Every quantity is
/// computed for every lane and the outcome selected (`&`/`|`, not `&&`/`||`), so that the
/// round vectorises; the values a lane keeps are those of its own branch. Returns the lanes
/// (bit l for lane l of the chunk, idle lanes included) whose run ended, and those whose trial
/// was rejected with a further halving to try.
#[inline(always)]
fn advance_chunk<const W: usize, const C: usize, O: LaneObservations<W, C>>(
    s: &Settings,
    b: &mut Block<W, C, O>,
    c: usize,
) -> (u64, u64) {
    let lin = linearise(&b.obs, c, &b.px[c], &b.py[c]);
    let max_iterations = f64::from(s.max_iterations);
    let (mut ended_lanes, mut continued_lanes) = (0, 0);
    for l in 0..W {
        let (px, py) = (b.px[c][l], b.py[c][l]);
        let (qx, qy) = (b.qx[c][l], b.qy[c][l]);
        let trial = b.trial[c][l] != 0.0;
        let it = b.iterations[c][l];
        let cost = lin.cost[l];
        // a trial step that raised the cost is halved; a start or any other trial is taken
        let reject = trial & s.line_search & (cost > b.cost_q[c][l]);
        let halved = b.scale[c][l] * 0.5;
        let stationary = reject & (halved < s.min_scale);
        let (dx, dy) = (px - qx, py - qy);
        let converged = !reject & trial & (dx * dx + dy * dy <= s.tolerance_sq);
        let exhausted = !reject & !converged & (it >= max_iterations);
        let stepping = !reject & !converged & !exhausted;
        let (axx, axy, ayy) = (lin.xx[l], lin.xy[l], lin.yy[l]);
        let det = axx * ayy - axy * axy;
        let singular = stepping & !((det > s.singular_rel_tol * axx * ayy) & (det > 0.0));
        let (bx, by) = (lin.bx[l], lin.by[l]);
        let nsx = if reject { b.sx[c][l] } else { (ayy * bx - axy * by) / det };
        let nsy = if reject { b.sy[c][l] } else { (axx * by - axy * bx) / det };
        let scale = if reject { halved } else { 1.0 };
        let nqx = if reject { qx } else { px };
        let nqy = if reject { qy } else { py };
        let (cx, cy) = trial_point(s, nqx, nqy, nsx, nsy, scale);
        let ended = stationary | converged | exhausted | singular;
        let (ex, ey) = (cx - s.centre.x, cy - s.centre.y);
        let far = ex * ex + ey * ey > s.escape_radius_sq;
        let escaped = !ended & (!(cx.is_finite() & cy.is_finite()) | (!s.clip & far));
        b.outcome[c][l] = if stationary | converged {
            CONVERGED
        } else if exhausted {
            MAX_ITERATIONS
        } else if singular {
            SINGULAR
        } else if escaped {
            ESCAPED
        } else {
            RUNNING
        };
        b.iterations[c][l] = if stepping { it + 1.0 } else { it };
        b.qx[c][l] = nqx;
        b.qy[c][l] = nqy;
        b.cost_q[c][l] = if reject { b.cost_q[c][l] } else { cost };
        b.sx[c][l] = nsx;
        b.sy[c][l] = nsy;
        b.scale[c][l] = scale;
        b.px[c][l] = cx;
        b.py[c][l] = cy;
        b.trial[c][l] = 1.0;
        ended_lanes |= u64::from(ended | escaped) << l;
        continued_lanes |= u64::from(reject & !(ended | escaped)) << l;
    }
    (ended_lanes, continued_lanes)
}

/// The trial point `q + scale · Δq`, projected: a round's and a copy's alike.
#[inline(always)]
fn trial_point(s: &Settings, qx: f64, qy: f64, sx: f64, sy: f64, scale: f64) -> (f64, f64) {
    s.project(qx + sx * scale, qy + sy * scale)
}

/// [`Linearisation::at`] at `W` points, lane-wise.
struct ChunkLinearisation<const W: usize> {
    cost: [f64; W],
    xx: [f64; W],
    xy: [f64; W],
    yy: [f64; W],
    bx: [f64; W],
    by: [f64; W],
}

#[inline(always)]
fn linearise<const W: usize, const C: usize, O: LaneObservations<W, C>>(
    obs: &O,
    c: usize,
    qx: &[f64; W],
    qy: &[f64; W],
) -> ChunkLinearisation<W> {
    let mut lin = ChunkLinearisation {
        cost: [0.0; W],
        xx: [0.0; W],
        xy: [0.0; W],
        yy: [0.0; W],
        bx: [0.0; W],
        by: [0.0; W],
    };
    for k in 0..obs.len() {
        let [anchor_x, anchor_y, range, weight] = obs.chunk(k, c);
        for l in 0..W {
            let w = weight[l];
            let vx = qx[l] - anchor_x[l];
            let vy = qy[l] - anchor_y[l];
            let d = (vx * vx + vy * vy).sqrt();
            let e = d - range[l];
            lin.cost[l] += w * (e * e);
            let r = d.max(super::MIN_JACOBIAN_RANGE_M);
            let inv = 1.0 / r;
            let (ux, uy) = (vx * inv, vy * inv);
            lin.xx[l] += w * ux * ux;
            lin.xy[l] += w * ux * uy;
            lin.yy[l] += w * uy * uy;
            let f = w * (range[l] - r);
            lin.bx[l] += ux * f;
            lin.by[l] += uy * f;
        }
    }
    lin
}

/// One run on its own, written as the plain loop of eqs. (15)-(17): the definition that
/// [`run_all`] must reproduce bit for bit.
pub(super) mod reference {
    use super::*;

    /// Gauss-Newton from `start` (already projected when clipping is on).
    pub fn run(s: &Settings, obs: &[Observation], start: Point) -> Run {
        run_with(s, start, |q| {
            #[cfg(test)]
            super::tests::count(|c| c.evaluations += 1);
            Linearisation::at(obs, q)
        })
    }

    /// The run of [`run`] for any cost and its normal equations, `linearise(q)` (the
    /// range-and-bearing WLS uses it with bearings, `super::super::bearing`).
    pub fn run_with(s: &Settings, start: Point, linearise: impl Fn(Point) -> Linearisation) -> Run {
        let mut q = start;
        let mut here = linearise(q);
        let mut iterations = 0;
        let end = |q: Point, here: &Linearisation, stop, iterations| Run {
            position: s.project_point(q),
            cost: here.cost,
            stop,
            iterations,
        };
        loop {
            if iterations >= s.max_iterations {
                return end(q, &here, StopReason::MaxIterations, iterations);
            }
            iterations += 1;
            let Some(step) = here.step(s.singular_rel_tol) else {
                return end(q, &here, StopReason::Singular, iterations);
            };
            let mut scale = 1.0;
            loop {
                let candidate = s.project_point(q + step * scale);
                let escaped = !s.clip && candidate.distance(s.centre) > s.escape_radius;
                if !candidate.is_finite() || escaped {
                    return end(q, &here, StopReason::Escaped, iterations);
                }
                let lin = linearise(candidate);
                if s.line_search && lin.cost > here.cost {
                    scale *= 0.5;
                    if scale < s.min_scale {
                        return end(q, &here, StopReason::Converged, iterations);
                    }
                    continue;
                }
                let moved = candidate.distance(q);
                (q, here) = (candidate, lin);
                if moved <= s.tolerance {
                    return end(q, &here, StopReason::Converged, iterations);
                }
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::Registers;
    use proptest::prelude::*;
    use proptest::test_runner::Config;

    fn config() -> Config {
        crate::test_support::proptest_config(3000)
    }

    fn coordinate() -> impl Strategy<Value = f64> {
        prop_oneof![4 => -50.0..250.0f64, 1 => Just(0.0), 1 => Just(100.0), 1 => Just(200.0)]
    }

    fn point() -> impl Strategy<Value = Point> {
        (coordinate(), coordinate()).prop_map(|(x, y)| Point::new(x, y))
    }

    /// Observations of a target from 2-6 anchors (duplicates and collinear sets included),
    /// with noise from none to far beyond the ranges.
    fn observations() -> impl Strategy<Value = Vec<Observation>> {
        (
            prop::collection::vec((point(), -3.0..3.0f64, -12.0..0.0f64), 2..7),
            point(),
            0.0..2.5f64,
            any::<bool>(),
        )
            .prop_map(|(anchors, target, noise_exp, collinear)| {
                let noise = 10f64.powf(noise_exp) - 1.0;
                anchors
                    .iter()
                    .map(|&(a, z, w)| {
                        let anchor = if collinear { Point::new(a.x, 50.0) } else { a };
                        let range = (anchor.distance(target) + noise * z).abs().max(1e-6);
                        Observation { anchor, range, weight: 10f64.powf(w) }
                    })
                    .collect()
            })
    }

    fn settings() -> impl Strategy<Value = Settings> {
        (any::<bool>(), any::<bool>(), 1..60u32, -9.0..-2.0f64).prop_map(
            |(clip, line_search, max_it, tol)| {
                let p = EstimatorParams {
                    clip_to_area: clip,
                    line_search,
                    max_iterations: max_it,
                    tolerance_m: 10f64.powf(tol),
                    ..EstimatorParams::default()
                };
                Settings::new(&p, Area::new(200.0, 200.0), 10.0)
            },
        )
    }

    /// The portable lock-step at both chunk widths, with the observations shared by the lanes
    /// of one solve and with each lane's own (as in a batch).
    fn portable_runs(s: &Settings, solves: &[Solve]) -> Vec<(String, Vec<Run>)> {
        let n = solves.first().map_or(0, |solve| solve.obs.len());
        let mut all = Vec::new();
        let mut run = |name: &str, f: &dyn Fn(&mut Vec<Run>)| {
            let mut out = Vec::new();
            f(&mut out);
            all.push((name.to_string(), out));
        };
        if let [solve] = solves {
            run("W=4, shared", &|out| run_chunked::<4, 8, _>(s, solves, Shared(solve.obs), out));
            run("W=8, shared", &|out| run_chunked::<8, 4, _>(s, solves, Shared(solve.obs), out));
        }
        run("W=4, per lane", &|out| run_chunked::<4, 8, _>(s, solves, PerLane::new(n), out));
        run("W=8, per lane", &|out| run_chunked::<8, 4, _>(s, solves, PerLane::new(n), out));
        all
    }

    /// Rounds of the lock-step loop and evaluations of the reference runs on this thread.
    #[derive(Clone, Copy, Default)]
    pub(super) struct Counts {
        pub rounds: u64,
        pub evaluations: u64,
    }

    thread_local! {
        static COUNTS: std::cell::Cell<Counts> = const { std::cell::Cell::new(Counts { rounds: 0, evaluations: 0 }) };
    }

    pub(super) fn count(f: impl FnOnce(&mut Counts)) {
        COUNTS.with(|c| {
            let mut counts = c.get();
            f(&mut counts);
            c.set(counts);
        });
    }

    fn counted(f: impl FnOnce()) -> Counts {
        COUNTS.with(|c| c.set(Counts::default()));
        f();
        COUNTS.with(|c| c.get())
    }

    fn same_bits(a: &Run, b: &Run) -> bool {
        a.position.x.to_bits() == b.position.x.to_bits()
            && a.position.y.to_bits() == b.position.y.to_bits()
            && a.cost.to_bits() == b.cost.to_bits()
            && a.stop == b.stop
            && a.iterations == b.iterations
    }

    /// Every named list of runs has the runs `expected`, bit for bit, in order.
    fn all_same_bits(runs: Vec<(String, Vec<Run>)>, expected: &[Run]) -> Result<(), TestCaseError> {
        for (name, got) in runs {
            prop_assert_eq!(got.len(), expected.len(), "{}", name);
            for (i, (g, e)) in got.iter().zip(expected).enumerate() {
                prop_assert!(same_bits(g, e), "{name}, run {i}: {g:?} vs {e:?}");
            }
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(config())]

        /// The lock-step runs (portable with 4 and with 8 lanes to a chunk, and dispatched to the
        /// widest registers the CPU has) are the reference runs bit for bit, whatever the number
        /// of starts (one block, several, refills).
        #[test]
        fn lockstep_runs_are_the_reference_runs(
            obs in observations(),
            s in settings(),
            starts in prop::collection::vec(point(), 1..80),
        ) {
            let starts: Vec<Point> = starts.iter().map(|&q| s.project_point(q)).collect();
            let expected: Vec<Run> = starts.iter().map(|&q| reference::run(&s, &obs, q)).collect();
            let mut runs = portable_runs(&s, &[Solve { obs: &obs, starts: &starts }]);
            for limit in [Registers::Avx2, Registers::Avx512] {
                let mut got = Vec::new();
                crate::simd::with_register_limit(limit, || run_all(&s, &obs, &starts, &mut got));
                runs.push((format!("dispatched ({limit:?})"), got));
            }
            all_same_bits(runs, &expected)?;
        }
    }

    /// Several solves: one observation set of 2-6 observations and a few starts each, with
    /// the anchors and ranges of each solve its own.
    fn batch() -> impl Strategy<Value = (Vec<Vec<Observation>>, Vec<Vec<Point>>)> {
        (2..7usize, 1..9usize).prop_flat_map(|(n, solves)| {
            let solve =
                (observations(), prop::collection::vec(point(), 0..40)).prop_map(move |(obs, starts)| {
                    // as many observations in every solve (repeated or cut)
                    let obs: Vec<Observation> = (0..n).map(|k| obs[k % obs.len()]).collect();
                    (obs, starts)
                });
            prop::collection::vec(solve, solves).prop_map(|v| v.into_iter().unzip())
        })
    }

    proptest! {
        #![proptest_config(crate::test_support::proptest_config(500))]

        /// A batch of solves in one lock-step (runs of one solve taking the lanes that another's
        /// runs left) gives every run of every solve bit for bit as the reference, in order.
        #[test]
        fn batched_runs_are_the_reference_runs((obs, starts) in batch(), s in settings()) {
            let starts: Vec<Vec<Point>> =
                starts.iter().map(|st| st.iter().map(|&q| s.project_point(q)).collect()).collect();
            let expected: Vec<Run> = obs
                .iter()
                .zip(&starts)
                .flat_map(|(o, st)| st.iter().map(|&q| reference::run(&s, o, q)))
                .collect();
            let solves: Vec<Solve> = obs.iter().zip(&starts).map(|(o, st)| Solve { obs: o, starts: st }).collect();
            let mut runs = portable_runs(&s, &solves);
            let mut dispatched = Vec::new();
            run_batch(&s, &solves, &mut dispatched);
            runs.push(("dispatched".into(), dispatched));
            all_same_bits(runs, &expected)?;
        }
    }

    #[test]
    fn tail_rounds_try_the_halvings_ahead() {
        // one start per solve: every round is a tail round, and without the copies of
        // `halving_round` a run would need one round per evaluation
        use proptest::strategy::ValueTree;
        let mut runner = proptest::test_runner::TestRunner::new(config());
        let s = Settings::new(&EstimatorParams::default(), Area::new(200.0, 200.0), 10.0);
        let (mut rounds, mut evaluations) = (0, 0);
        let mut got = Vec::new();
        for _ in 0..1000 {
            let obs = observations().new_tree(&mut runner).unwrap().current();
            let start = s.project_point(point().new_tree(&mut runner).unwrap().current());
            let mut expected = None;
            evaluations += counted(|| expected = Some(reference::run(&s, &obs, start))).evaluations;
            rounds += counted(|| run_all(&s, &obs, &[start], &mut got)).rounds;
            assert!(same_bits(&got[0], &expected.unwrap()), "{obs:?} from {start:?}");
        }
        // (about 27 % here; 58 % when the copies below the first are wasted, 100 % without them)
        assert!(rounds * 10 < evaluations * 4, "{rounds} rounds for {evaluations} evaluations");
    }

    #[test]
    fn every_stop_reason_is_reached_by_the_generated_cases() {
        // the property above is only as strong as the paths it visits
        use proptest::strategy::ValueTree;
        let mut runner = proptest::test_runner::TestRunner::new(config());
        let mut seen = std::collections::HashSet::new();
        let mut halted = 0;
        for _ in 0..3000 {
            let obs = observations().new_tree(&mut runner).unwrap().current();
            let s = settings().new_tree(&mut runner).unwrap().current();
            let start = s.project_point(point().new_tree(&mut runner).unwrap().current());
            let run = reference::run(&s, &obs, start);
            seen.insert(format!("{:?}", run.stop));
            halted += usize::from(run.stop == StopReason::Converged && run.iterations > 1);
        }
        assert_eq!(seen.len(), 4, "{seen:?}");
        assert!(halted > 100);
    }

    #[test]
    fn sqrt_thresholds_are_exact() {
        for t in [1e-6, 1e-3, 0.1, 1.0, 2000.0 * std::f64::consts::SQRT_2, 1e150, 0.0, 5e-324] {
            let x = sqrt_le_threshold(t);
            assert!(x.sqrt() <= t, "{t}");
            assert!(x.next_up().sqrt() > t, "{t}");
        }
    }
}
