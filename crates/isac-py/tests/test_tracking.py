"""A moving target from Python (docs/tracking.md): a World with motion and a clock, and the edge
server's Tracker fed epoch by epoch — the CLI's `isac track` of the same track, epoch for
epoch, bit for bit."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any, Dict

import pytest

import isac

from conftest import run_cli


KALMAN_TOA_RICIAN: Dict[str, Any] = {
    "channel": {"fading": "rician"},
    "sensing": {"ranging": "toa", "pilots": "comb", "comb_symbols": 1},
    "frame": {"j_max": 2},
    "target": {"motion": "constant_velocity", "speed_mps": 3.0},
    "track": {"epochs": 30, "burn_in": 5},
    "estimator": {"tracker": "kalman"},
}

EKF_RSS_K2: Dict[str, Any] = {
    "selection": {"k": 2},
    "frame": {"j_max": 3},
    "target": {"motion": "random_waypoint", "speed_min_mps": 1.0, "speed_mps": 5.0},
    "track": {"epochs": 30},
    "estimator": {"tracker": "ekf"},
}

EKF_TOA_DOPPLER: Dict[str, Any] = {
    "sensing": {"ranging": "toa", "doppler": True},
    "frame": {"j_max": 2},
    "target": {"motion": "constant_velocity", "speed_mps": 10.0},
    "track": {"epochs": 20},
    "estimator": {"tracker": "ekf"},
}

ROUTE_NONE: Dict[str, Any] = {
    "target": {"motion": "waypoints", "speed_mps": 10.0, "waypoints": [[50.0, 50.0], [150.0, 60.0]]},
    "track": {"epochs": 20, "epoch_ms": 5.0},
    "frame": {"j_max": 4},
}


@pytest.mark.parametrize(
    "scenario",
    [KALMAN_TOA_RICIAN, EKF_RSS_K2, EKF_TOA_DOPPLER, ROUTE_NONE],
    ids=["kalman-toa-rician", "ekf-rss-k2", "ekf-toa-doppler", "route-none"],
)
def test_a_tracker_fed_by_a_moving_world_is_the_cli_track(
    cli: Path, tmp_path: Path, scenario: Dict[str, Any]
) -> None:
    config = tmp_path / "track.toml"
    config.write_text(
        isac._isac.toml_from_json(
            json.dumps({"experiment": {"name": "t", "seed": 4}, "scenario": scenario, "method": [{"preset": "proposed"}]})
        )
    )
    out = run_cli(cli, ["track", str(config), "--trial", "3", "--out", str(tmp_path)], tmp_path)
    assert out.returncode == 0, out.stderr
    with open(tmp_path / "track-seed4-trial3.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == scenario["track"]["epochs"]

    world = isac.World(scenario, seed=4, trial=3)
    tracker = world.edge_server().tracker("proposed", seed=4, trial=3)
    for e, row in enumerate(rows):
        tracker.begin_epoch()
        while tracker.plan is not None:
            world.advance_to(tracker.occasion_time)
            tracker.submit(world.sense(tracker.plan))
        epoch = tracker.end_epoch()
        assert epoch.time_s == float(row["time_s"]) == world.time_s
        assert world.target == (float(row["true_x_m"]), float(row["true_y_m"])), f"epoch {e}"
        assert epoch.estimate == (float(row["estimate_x_m"]), float(row["estimate_y_m"])), f"epoch {e}"
        assert epoch.iterations == int(row["occasions"])
        assert ";".join(map(str, epoch.subsets[-1])) == row["subset"]
    assert tracker.epochs == len(rows)
    if scenario.get("sensing", {}).get("doppler", False):
        rates = [r.range_rate_mps for r in world.sense(isac.Plan([0, 1, 2], 1))]
        assert all(r is not None and abs(r) <= 10.5 for r in rates)
    # a filter (Kalman, EKF) has a state; localizing every epoch has none
    assert (tracker.state is not None) == (scenario.get("estimator", {}).get("tracker", "none") != "none")


def test_a_static_world_does_not_move_and_the_clock_only_goes_forward() -> None:
    world = isac.World(seed=2, trial=1)
    start = world.target
    world.advance_to(0.5)
    assert world.target == start and world.velocity == (0.0, 0.0) and world.time_s == 0.5
    with pytest.raises(isac.InvalidParameterError, match="time_s"):
        world.advance_to(0.1)
    moving = isac.World({"target": {"motion": "constant_velocity", "speed_mps": 2.0}}, seed=2, trial=1)
    assert moving.target == start
    moving.advance_to(1.0)
    assert moving.target != start and abs(sum(v * v for v in moving.velocity) ** 0.5 - 2.0) < 1.0


def test_a_tracker_refuses_what_is_out_of_order() -> None:
    world = isac.World({"estimator": {"tracker": "kalman"}, "track": {"epochs": 5}}, seed=1, trial=0)
    tracker = world.edge_server().tracker("proposed", seed=1, trial=0)
    assert tracker.plan is None
    with pytest.raises(isac.IsacError, match="begin_epoch"):
        tracker.end_epoch()
    tracker.begin_epoch(0.0)
    plan = tracker.plan
    assert plan is not None
    with pytest.raises(isac.IsacError, match="end_epoch"):
        tracker.begin_epoch(0.01)
    with pytest.raises(isac.InvalidParameterError, match="time_s"):
        tracker.submit(world.sense(plan), time_s=float("nan"))
    tracker.submit(world.sense(plan), time_s=0.0)
    epoch = tracker.end_epoch()
    assert epoch.covariance is not None and epoch.covariance[0][1] == epoch.covariance[1][0]
    with pytest.raises(isac.InvalidParameterError, match="time_s"):
        tracker.begin_epoch(-1.0)
    with pytest.raises(isac.InvalidParameterError, match="target.speed_mps"):
        isac.World({"target": {"motion": "constant_velocity", "speed_mps": -1.0}})
    with pytest.raises(isac.InvalidParameterError, match="target.waypoints"):
        isac.World({"target": {"motion": "waypoints"}})
