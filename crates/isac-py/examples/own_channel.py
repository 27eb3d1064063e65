"""Bring your own channel: drive the edge server with ranges computed in numpy.

The edge server (isac.EdgeServer) runs Algorithm 1 of the paper one sensing occasion at a
time: its session's `plan` names the subnetworks that sense, and `submit` takes their reports.
Here the world is ours: first noise-free ranges (the session must converge on the target),
then ranges with a Gaussian error whose standard deviation grows with the range, and finally
ranges from our own RSS model (log-normal shadowing) turned into distances by eq. (5).

    python crates/isac-py/examples/own_channel.py
"""

from __future__ import annotations

import math
from typing import Callable, List

import numpy as np

import isac

rng = np.random.default_rng(7)
aps = rng.uniform(0.0, 200.0, size=(40, 2))  # 40 subnetworks in 200 m x 200 m
target = np.array([123.4, 56.7])
server = isac.EdgeServer(aps, k=3)


def localize(ranges: Callable[[List[int]], np.ndarray], seed: int) -> isac.Session:
    """Algorithm 1 with our own ranges for each plan."""
    session = server.session("proposed", seed=seed)
    while (plan := session.plan) is not None:
        d = ranges(plan.subset)
        session.submit([isac.Report(ap, float(r), 168) for ap, r in zip(plan.subset, d)])
    return session


def true_ranges(subset: List[int]) -> np.ndarray:
    return np.asarray(np.linalg.norm(aps[subset] - target, axis=1))


# 1. noise-free: the session converges on the target
s = localize(true_ranges, seed=1)
assert s.estimate is not None
err = math.dist(s.estimate, target)
print(f"noise-free: estimate ({s.estimate[0]:.6f}, {s.estimate[1]:.6f}), error {err:.2e} m, "
      f"converged after {s.converged_at} iterations")
assert err < 1e-6, err


# 2. ranges with an error of 1 cm per 10 m of range
def noisy(subset: List[int]) -> np.ndarray:
    d = true_ranges(subset)
    return np.asarray(d + rng.normal(0.0, 1e-3 * d))


errors = []
for seed in range(200):
    s = localize(noisy, seed=seed)
    assert s.estimate is not None
    errors.append(math.dist(s.estimate, target))
print(f"range error 0.1 % of the range: median {np.median(errors) * 100:.2f} cm, mean {np.mean(errors) * 100:.2f} cm")

# 3. our own RSS model: the radar equation with 2 dB log-normal shadowing, inverted by eq. (5)
radar_constant = 10 ** (23 / 10) * 1e-3 * 0.03**2 / (4 * math.pi) ** 3  # p λ² / (4π)³, W m^4


def shadowed(subset: List[int]) -> np.ndarray:
    d = true_ranges(subset)
    power = radar_constant / d**4 * 10 ** (rng.normal(0.0, 2.0, size=d.shape) / 10)
    return np.asarray((radar_constant / power) ** 0.25)


errors = [math.dist(localize(shadowed, seed=seed).estimate or (0.0, 0.0), target) for seed in range(200)]
print(f"2 dB shadowing on the RSS: median {np.median(errors):.2f} m, mean {np.mean(errors):.2f} m")
