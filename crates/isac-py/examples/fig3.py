"""Fig. 3 of the paper from Python: the average localization error vs. J_max under AWGN for
the proposed method (rho = K, 2K) and the three benchmarks, at 10^4 trials per point.

    python crates/isac-py/examples/fig3.py [--trials N] [--out fig3.png]

Prints the table; draws the figure with matplotlib when it is installed.
"""

from __future__ import annotations

import argparse
from typing import Dict, List, Tuple

import numpy as np

import isac


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10_000)
    parser.add_argument("--out", default="fig3.png")
    args = parser.parse_args()

    result = isac.reproduce("fig3", trials=args.trials, progress=True)
    t = result.table
    series: Dict[str, List[Tuple[int, float, float, float]]] = {}
    for j, method, mean, lo, hi in zip(
        t["frame.j_max"], t["method"], t["error_mean_m"], t["error_ci90_lo_m"], t["error_ci90_hi_m"]
    ):
        series.setdefault(str(method), []).append((int(j), float(mean), float(lo), float(hi)))
    print(f"Fig. 3, {result.trials} trials per point, seed {result.seed} ({result.elapsed_s:.1f} s)")
    for method, rows in series.items():
        means = " ".join(f"{m:8.4f}" for _, m, _, _ in rows)
        print(f"{method:22s} {means}")

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("(matplotlib is not installed: no figure)")
        return
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for method, rows in series.items():
        j = np.array([r[0] for r in rows])
        mean = np.array([r[1] for r in rows])
        err = np.array([[r[1] - r[2] for r in rows], [r[3] - r[1] for r in rows]])
        ax.errorbar(j, mean, yerr=err, marker="o", capsize=3, label=method)
    ax.set_yscale("log")
    ax.set_xlabel("maximum number of iterations $J_{max}$")
    ax.set_ylabel("average localization error (m)")
    ax.set_title(f"Fig. 3 (AWGN, M = 1, K = 3), {result.trials} trials")
    ax.axhline(0.1, color="0.3", linestyle=":", label="10 cm target")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
