"""The overhead of Dask: `isac.dask.run` on a local cluster against `isac.run` in the same
process and the same session, on the same experiment (the paper's Fig. 3 by default).

A `distributed.LocalCluster` of `--workers` worker processes of one thread each (default 2,
this machine's cores) runs the experiment in `--shards` shards (each task one thread); the
baseline is `isac.run` with as many threads as the cluster has workers. Alternating, `--repeats`
times each; every merged table is checked against the baseline's bytes. Also reported: the
cluster's start-up time (paid once per session) and the time of an empty round trip (a task
that returns at once), the floor of any task's cost.

    python crates/isac-py/bench/dask_bench.py [--trials 50000] [--shards 2 4 8] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import distributed

import isac
import isac.dask

ROOT = Path(__file__).resolve().parents[3]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--experiment", default=str(ROOT / "configs" / "fig3.toml"))
    ap.add_argument("--trials", type=int, default=50_000)
    ap.add_argument("--shards", type=int, nargs="+", default=[2, 4, 8])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    t0 = time.perf_counter()
    cluster = distributed.LocalCluster(
        n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    )
    client = distributed.Client(cluster)
    startup = time.perf_counter() - t0
    rtt = []
    for _ in range(20):
        t0 = time.perf_counter()
        client.submit(int, 1, pure=False).result()
        rtt.append(time.perf_counter() - t0)
    print(f"LocalCluster of {args.workers} worker processes × 1 thread: started in {startup:.2f} s; "
          f"an empty task's round trip {statistics.median(rtt) * 1e3:.1f} ms (median of 20)")
    print(f"{Path(args.experiment).name}, {args.trials} trials per point, {args.repeats} runs each (alternating)")
    base: list[float] = []
    by_shards: dict[int, list[float]] = {s: [] for s in args.shards}
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        whole = isac.run(args.experiment, trials=args.trials, threads=args.workers)
        base.append(time.perf_counter() - t0)
        for s in args.shards:
            t0 = time.perf_counter()
            merged = isac.dask.run(args.experiment, client=client, shards=s, trials=args.trials)
            by_shards[s].append(time.perf_counter() - t0)
            assert merged.csv() == whole.csv(), f"{s} shards: the merged table differs from isac.run's"
    b = statistics.median(base)
    print(f"  isac.run, {args.workers} threads: {', '.join(f'{t:.2f}' for t in base)} s (median {b:.2f} s)")
    for s, times in by_shards.items():
        m = statistics.median(times)
        print(f"  isac.dask.run, {s} shards: {', '.join(f'{t:.2f}' for t in times)} s "
              f"(median {m:.2f} s, {m / b:.2f}× isac.run)")
    print("  every merged table byte-identical to isac.run's")
    client.close()
    cluster.close()


if __name__ == "__main__":
    main()
