"""Benchmarks of the Python package against baselines measured in the same run.

1. `isac.run` against the `isac` command on the same experiment file (the paper's Fig. 3 at
   10^5 trials by default), alternating, `--repeats` times each: wall time from the call to
   its return (Python) and of the whole process (CLI, which also writes its CSV, JSON and
   plots). Both compute the same numbers (the tests check it); the ratio is the overhead.
2. `EdgeServer.select` called from a Python loop at N = 40, K = 3, estimates drawn uniformly
   in the area, against the native selection time that `isac bench-select` measures on the
   same machine.
   The same at estimates given as numpy rows (coerced with numpy.asarray) instead of tuples.
3. `EdgeServer.select_batch` on numpy arrays of estimates.

    python crates/isac-py/bench/bench.py [--trials 100000] [--repeats 3] [--isac target/release/isac]
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import isac

ROOT = Path(__file__).resolve().parents[3]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--experiment", default=str(ROOT / "configs" / "fig3.toml"))
    ap.add_argument("--isac", default=str(ROOT / "target" / "release" / "isac"))
    ap.add_argument("--calls", type=int, default=300_000)
    args = ap.parse_args()

    print(f"1. {Path(args.experiment).name}, {args.trials} trials per point, {args.repeats} runs each (alternating)")
    cli_s, py_s = [], []
    with tempfile.TemporaryDirectory() as out:
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            subprocess.run(
                [args.isac, "run", args.experiment, "--trials", str(args.trials), "--out", out],
                check=True,
                capture_output=True,
            )
            cli_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            r = isac.run(args.experiment, trials=args.trials)
            py_s.append(time.perf_counter() - t0)
            same = r.csv() == (Path(out) / f"{r.name}.csv").read_text()
            assert same, "isac.run and the CLI disagree"
    cm, pm = statistics.median(cli_s), statistics.median(py_s)
    print(f"   CLI `isac run`: {', '.join(f'{t:.2f}' for t in cli_s)} s (median {cm:.2f} s)")
    print(f"   isac.run:       {', '.join(f'{t:.2f}' for t in py_s)} s (median {pm:.2f} s)")
    print(f"   isac.run / CLI = {pm / cm:.3f} (median of each); identical CSVs")

    rng = np.random.default_rng(1)
    aps = rng.uniform(0.0, 200.0, size=(40, 2))
    server = isac.EdgeServer(aps, k=3)
    est = rng.uniform(0.0, 200.0, size=(args.calls, 2))
    points = [(float(x), float(y)) for x, y in est]
    select = server.select
    for p in points[:1000]:  # warm up
        select(p)
    rates = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        for p in points:
            select(p)
        rates.append(len(points) / (time.perf_counter() - t0))
    native = subprocess.run(
        [args.isac, "bench-select", "--n", "40", "--k", "3", "--trials", "20000"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    m = re.search(r"branch-and-bound: median ([0-9.]+) us, mean ([0-9.]+) us", native)
    assert m, native
    native_rate = 1e6 / float(m.group(2))
    rate = statistics.median(rates)
    print(f"2. EdgeServer.select from a Python loop, N = 40, K = 3, {len(points)} calls, {args.repeats} runs:")
    print(f"   {', '.join(f'{r:,.0f}' for r in rates)} calls/s (median {rate:,.0f}/s, {1e6 / rate:.2f} us per call)")
    print(f"   native (isac bench-select, branch-and-bound, mean {float(m.group(2)):.3f} us): {native_rate:,.0f}/s;"
          f" Python / native = {rate / native_rate:.3f}")

    arrays = list(est[: len(points) // 10])  # each row a length-2 numpy array
    try:
        select(arrays[0])
    except Exception as e:  # a build before numpy-native input refused them
        print(f"   at numpy rows: refused by this build ({type(e).__name__})")
    else:
        arates = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            for p in arrays:
                select(p)
            arates.append(len(arrays) / (time.perf_counter() - t0))
        arate = statistics.median(arates)
        print(f"   at numpy rows (np.ndarray of shape (2,)), {len(arrays)} calls: median {arate:,.0f}/s;"
              f" rows / tuples = {arate / rate:.3f}")

    brates = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        subsets, wgdop = server.select_batch(est)
        brates.append(len(est) / (time.perf_counter() - t0))
    assert subsets.shape == (len(est), 3) and np.isfinite(wgdop).all()
    brate = statistics.median(brates)
    print(f"3. EdgeServer.select_batch on a ({len(est)}, 2) array, {args.repeats} runs:")
    print(f"   {', '.join(f'{r:,.0f}' for r in brates)} selections/s (median {brate:,.0f}/s);"
          f" batch / loop = {brate / rate:.2f}")


if __name__ == "__main__":
    main()
