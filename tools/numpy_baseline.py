#!/usr/bin/env python3
"""A second implementation of the proposed method, in numpy, as a speed baseline.

Issue 3 states its trials/s target against "a well-vectorised numpy implementation of the
same algorithm". This is such an implementation, so that the ratio can be measured on the
machine at hand and the Rust simulator's error statistics checked against a second one. It
follows docs/model.md's defaults and the Rust estimator's Gauss-Newton state machine, but shares
no code with it: its own random draws, vectorisation and exhaustive selection.

One point of Fig. 3: the proposed method, AWGN, M = 1, rho = K, J_max = 3, N = 40 APs in a
200 m x 200 m square, multi-start Gauss-Newton WLS (linearised LS, previous estimate,
centroid and a 5 x 5 grid; lowest cost wins; clipped to the area), exhaustive WGDOP
selection over all C(N, K) subsets (ties to the lexicographically first), stop when the
chosen subset repeats. Everything is vectorised across the trials of a batch and, in the
WLS, across all starts of all trials (the Gauss-Newton state machine advances every live run
by one evaluation per round, and the finished runs are compacted away).

The random draws differ from the Rust simulator's, so the errors agree in distribution, not
trial by trial. Users (the sum-rate) are not drawn: the Rust throughput example does not draw
them either. After the last sensing iteration no subset is selected (the simulator selects
one, to record whether the subset repeated), so this side does slightly less work.

    pip install numpy
    python3 tools/numpy_baseline.py --trials 20000 --k 3
    cargo run --release -p isac --example throughput -- 20000 3
"""

import argparse
import itertools
import math
import time

import numpy as np

# Table I and docs/model.md defaults.
SIDE_M = 200.0
N_APS = 40
WAVELENGTH_M = 0.03
TX_POWER_W = 10 ** (23.0 / 10) * 1e-3
NOISE_W = 10 ** (-174.0 / 10) * 1e-3 * 15e3
RADAR_CONSTANT = TX_POWER_W * WAVELENGTH_M**2 / (4 * math.pi) ** 3
RES_PER_RB = 168
RSS_FLOOR_W = 1e-6 * NOISE_W
MIN_SENSING_RANGE_M = 1e-3
# Estimator (docs/model.md): I_max, epsilon, halvings, guards.
MAX_ITERATIONS = 50
TOLERANCE_M = 1e-6
MIN_SCALE = 0.5**20
SINGULAR_REL_TOL = 1e-14
MIN_JACOBIAN_RANGE_M = 1e-12
GRID = 5
# The grid starts: the centres of GRID x GRID equal cells of the area.
_CELLS = (np.arange(GRID) + 0.5) * (SIDE_M / GRID)
GRID_STARTS = np.stack(np.meshgrid(_CELLS, _CELLS), axis=-1).reshape(-1, 2)
# Selection: full-rank tolerance of eq. (13), direction guard.
FULL_RANK_TOL = 1e-12
MIN_RANGE_M = 1e-9


def random_full_rank_subsets(rng, aps, k):
    """A uniformly random K-subset per trial (sorted), redrawn while its APs are collinear."""
    b, n, _ = aps.shape
    subsets = np.empty((b, k), dtype=np.int64)
    todo = np.arange(b)
    while todo.size:
        draw = np.sort(np.argsort(rng.random((todo.size, n)), axis=1)[:, :k], axis=1)
        pts = np.take_along_axis(aps[todo], draw[:, :, None], axis=1)
        centred = pts - pts.mean(axis=1, keepdims=True)
        det = np.zeros(todo.size)
        for i, j in itertools.combinations(range(k), 2):
            det += (centred[:, i, 0] * centred[:, j, 1] - centred[:, i, 1] * centred[:, j, 0]) ** 2
        trace = (centred**2).sum(axis=(1, 2))
        ok = det > FULL_RANK_TOL * trace**2
        subsets[todo[ok]] = draw[ok]
        todo = todo[~ok]
    return subsets


def sense(rng, true_ranges, res):
    """Eqs. (2)-(5) with the exact sampler: |a sqrt(R) + w|^2 + sigma^2 Gamma(R - 1)."""
    amplitude = np.sqrt(RADAR_CONSTANT / np.maximum(true_ranges, MIN_SENSING_RANGE_M) ** 4)
    w = rng.normal(scale=math.sqrt(NOISE_W / 2), size=true_ranges.shape + (2,))
    energy = (amplitude * math.sqrt(res) + w[..., 0]) ** 2 + w[..., 1] ** 2
    energy += NOISE_W * rng.standard_gamma(res - 1.0, size=true_ranges.shape)
    power = energy / res - NOISE_W
    power = np.where(power > RSS_FLOOR_W, power, RSS_FLOOR_W)
    return np.sqrt(np.sqrt(RADAR_CONSTANT / power))


def project(p):
    return np.clip(p, 0.0, SIDE_M)


def linearise(obs, px, py):
    """Cost, H^T W H and H^T W e at the points (px, py), one per run; obs holds one
    (anchor x, anchor y, range, weight) tuple of run-length arrays per observation."""
    cost = axx = axy = ayy = bx = by = 0.0
    for sx, sy, rng, w in obs:
        vx, vy = px - sx, py - sy
        d = np.sqrt(vx * vx + vy * vy)
        e = d - rng
        cost = cost + w * (e * e)
        r = np.maximum(d, MIN_JACOBIAN_RANGE_M)
        ux, uy = vx / r, vy / r
        wux = w * ux
        axx = axx + wux * ux
        axy = axy + wux * uy
        ayy = ayy + w * uy * uy
        f = w * (rng - r)
        bx = bx + ux * f
        by = by + uy * f
    return cost, axx, axy, ayy, bx, by


def gauss_newton(anchors, ranges, weights, starts):
    """Eqs. (15)-(17) with step halving, from every start: end points and costs.

    anchors, ranges, weights: (runs, K, ...); starts: (runs, 2), projected. The state machine
    of one run: evaluate the pending point; a trial that raised the cost halves the step (a
    point where 20 halvings do not descend is stationary); an accepted trial becomes the
    iterate, converged when it moved by <= epsilon; else the next step is solved there.
    Every live run advances by one evaluation per round; finished runs are compacted away."""
    n = starts.shape[0]
    k = anchors.shape[1]
    obs = [(anchors[:, i, 0], anchors[:, i, 1], ranges[:, i], weights[:, i]) for i in range(k)]
    px, py = starts[:, 0].copy(), starts[:, 1].copy()
    qx, qy = px.copy(), py.copy()
    cost_q = np.full(n, np.inf)
    sx, sy = np.zeros(n), np.zeros(n)
    scale = np.ones(n)
    iterations = np.zeros(n)
    trial = np.zeros(n, dtype=bool)
    end_q = np.empty((n, 2))
    end_cost = np.empty(n)
    live = np.arange(n)
    while live.size:
        cost, axx, axy, ayy, bx, by = linearise(obs, px, py)
        reject = trial & (cost > cost_q)
        halved = scale * 0.5
        stationary = reject & (halved < MIN_SCALE)
        dx, dy = px - qx, py - qy
        converged = ~reject & trial & (dx * dx + dy * dy <= TOLERANCE_M**2)
        exhausted = ~reject & ~converged & (iterations >= MAX_ITERATIONS)
        stepping = ~reject & ~converged & ~exhausted
        det = axx * ayy - axy * axy
        singular = stepping & ~((det > SINGULAR_REL_TOL * axx * ayy) & (det > 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            sx = np.where(reject, sx, (ayy * bx - axy * by) / det)
            sy = np.where(reject, sy, (axx * by - axy * bx) / det)
        scale = np.where(reject, halved, 1.0)
        qx, qy = np.where(reject, qx, px), np.where(reject, qy, py)
        cost_q = np.where(reject, cost_q, cost)
        iterations = iterations + stepping
        trial = np.ones_like(trial)
        with np.errstate(invalid="ignore"):
            px, py = project(qx + sx * scale), project(qy + sy * scale)
        ended = stationary | converged | exhausted | singular | ~(np.isfinite(px) & np.isfinite(py))
        if ended.any():
            done = live[ended]
            end_q[done, 0], end_q[done, 1] = qx[ended], qy[ended]
            end_cost[done] = cost_q[ended]
            keep = ~ended
            live, px, py, qx, qy = live[keep], px[keep], py[keep], qx[keep], qy[keep]
            cost_q, sx, sy, scale = cost_q[keep], sx[keep], sy[keep], scale[keep]
            iterations, trial = iterations[keep], trial[keep]
            obs = [tuple(a[keep] for a in o) for o in obs]
    return project(end_q), end_cost


def linearised_ls(anchors, ranges, weights):
    """Differences against the most reliable anchor, solved in the weighted LS sense;
    returns the solutions and whether each exists (a well-conditioned 2 x 2 system)."""
    b = anchors.shape[0]
    ref = np.argmax(weights, axis=1)
    rows = np.arange(b)
    s_r, d_r = anchors[rows, ref], ranges[rows, ref]
    g = 2.0 * (anchors - s_r[:, None, :])
    rhs = d_r[:, None] ** 2 - ranges**2 + (anchors**2).sum(axis=2) - (s_r**2).sum(axis=1)[:, None]
    w = weights.copy()
    w[rows, ref] = 0.0
    axx = (w * g[:, :, 0] ** 2).sum(axis=1)
    axy = (w * g[:, :, 0] * g[:, :, 1]).sum(axis=1)
    ayy = (w * g[:, :, 1] ** 2).sum(axis=1)
    bx = (w * g[:, :, 0] * rhs).sum(axis=1)
    by = (w * g[:, :, 1] * rhs).sum(axis=1)
    det = axx * ayy - axy * axy
    ok = (det > 1e-12 * axx * ayy) & (det > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.stack([(ayy * bx - axy * by) / det, (axx * by - axy * bx) / det], axis=1)
    ok &= np.isfinite(q).all(axis=1)
    return q, ok


def estimate(anchors, ranges, samples, previous):
    """P2 by multi-start Gauss-Newton; previous is None in the first iteration."""
    b = anchors.shape[0]
    weights = samples / ranges**6
    weights = weights / weights.max(axis=1, keepdims=True)
    centroid = anchors.mean(axis=1)
    lls, lls_ok = linearised_ls(anchors, ranges, weights)
    # start order as docs/model.md lists them; a missing LS solution is replaced by the centroid
    # (the same run twice: the winner does not change)
    starts = [np.where(lls_ok[:, None], lls, centroid)[:, None, :]]
    if previous is not None:
        starts.append(previous[:, None, :])
    starts += [centroid[:, None, :], np.broadcast_to(GRID_STARTS, (b,) + GRID_STARTS.shape)]
    starts = project(np.concatenate(starts, axis=1))
    s = starts.shape[1]
    rep = lambda x: np.repeat(x, s, axis=0)  # noqa: E731
    ends, costs = gauss_newton(rep(anchors), rep(ranges), rep(weights), starts.reshape(-1, 2))
    best = np.argmin(costs.reshape(b, s), axis=1)
    return ends.reshape(b, s, 2)[np.arange(b), best]


class Wgdop:
    """P1.1 by exhaustive search: pair terms hoisted, then one sum per subset."""

    def __init__(self, n, k, chunk):
        self.subsets = np.array(list(itertools.combinations(range(n), k)))
        # per member pair (i, j) of a subset, the flat index of its pair term in an n x n table
        pairs = itertools.combinations(range(k), 2)
        self.pair_terms = [self.subsets[:, i] * n + self.subsets[:, j] for i, j in pairs]
        self.chunk = chunk

    def select(self, aps, q):
        v = q[:, None, :] - aps
        d2 = (v**2).sum(axis=2)
        far = d2 >= MIN_RANGE_M**2
        u = v / np.sqrt(np.where(far, d2, 1.0))[:, :, None]
        d2_min = np.where(far, d2, np.inf).min(axis=1, keepdims=True)
        w = np.where(far, (d2_min / np.where(far, d2, 1.0)) ** 3, 0.0)
        cross = u[:, :, None, 0] * u[:, None, :, 1] - u[:, :, None, 1] * u[:, None, :, 0]
        ww = w[:, :, None] * w[:, None, :]
        det_terms = ww * cross**2
        n = aps.shape[1]
        det_terms = det_terms.reshape(q.shape[0], n * n)
        ww = ww.reshape(q.shape[0], n * n)
        out = np.empty((q.shape[0], self.subsets.shape[1]), dtype=np.int64)
        for lo in range(0, q.shape[0], self.chunk):
            hi = min(lo + self.chunk, q.shape[0])
            det = np.zeros((hi - lo, self.subsets.shape[0]))
            norm = np.zeros_like(det)
            trace = np.zeros_like(det)
            for flat in self.pair_terms:
                det += np.take(det_terms[lo:hi], flat, axis=1)
                norm += np.take(ww[lo:hi], flat, axis=1)
            for i in range(self.subsets.shape[1]):
                trace += np.take(w[lo:hi], self.subsets[:, i], axis=1)
            feasible = det > FULL_RANK_TOL * norm
            with np.errstate(divide="ignore", invalid="ignore"):
                score = np.where(feasible, trace / det, np.inf)
            out[lo:hi] = self.subsets[np.argmin(score, axis=1)]
        return out


def run_batch(rng, wgdop, b, k, j_max):
    """Errors of b trials of the proposed method."""
    aps = rng.random((b, N_APS, 2)) * SIDE_M
    target = rng.random((b, 2)) * SIDE_M
    true_ranges = np.sqrt(((aps - target[:, None, :]) ** 2).sum(axis=2))
    res = RES_PER_RB  # rho / K = 1 RB per sensing AP
    subset = random_full_rank_subsets(rng, aps, k)
    final = np.empty((b, 2))
    live = np.arange(b)
    previous = None
    for j in range(1, j_max + 1):
        ranges = sense(rng, np.take_along_axis(true_ranges[live], subset, axis=1), res)
        anchors = np.take_along_axis(aps[live], subset[:, :, None], axis=1)
        q = estimate(anchors, ranges, float(res), previous)
        final[live] = q
        if j == j_max:
            break
        chosen = wgdop.select(aps[live], q)
        go_on = ~(chosen == subset).all(axis=1)
        live, subset, previous = live[go_on], chosen[go_on], q[go_on]
        if not live.size:
            break
    return np.sqrt(((final - target) ** 2).sum(axis=1))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=20000)
    ap.add_argument("--k", type=int, default=3)
    ap.add_argument("--j-max", type=int, default=3)
    ap.add_argument("--batch", type=int, default=2000, help="trials vectorised together")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    # trials per selection chunk: about 3·10⁵ subset scores at a time (2.4 MB per array)
    chunk = max(1, 300_000 // math.comb(N_APS, args.k))
    wgdop = Wgdop(N_APS, args.k, chunk)
    start = time.perf_counter()
    errors = []
    done = 0
    while done < args.trials:
        b = min(args.batch, args.trials - done)
        errors.append(run_batch(rng, wgdop, b, args.k, args.j_max))
        done += b
    elapsed = time.perf_counter() - start
    e = np.concatenate(errors)
    half = 1.6449 * e.std(ddof=1) / math.sqrt(e.size)
    # the median's 90 % interval from the order statistics (binomial ranks)
    ranked = np.sort(e)
    spread = 1.6449 * math.sqrt(e.size) / 2
    lo, hi = ranked[max(0, int(e.size / 2 - spread))], ranked[min(e.size - 1, int(math.ceil(e.size / 2 + spread)))]
    print(
        f"numpy {np.__version__}, K = {args.k}, J_max = {args.j_max}: {e.size / elapsed:.0f} trials/s "
        f"({elapsed:.1f} s); mean error {e.mean():.6f} m [90 % CI {e.mean() - half:.6f}, "
        f"{e.mean() + half:.6f}], median {np.median(e):.6f} m [90 % CI {lo:.6f}, {hi:.6f}]"
    )


if __name__ == "__main__":
    main()
