"""The edge server as a component: selection, localize, sessions driven by a World (the CLI's
trace, report for report) or by the user's own ranges."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Dict, Optional

import numpy as np
import pytest

import isac

from conftest import ROOT, run_cli


TOA_RAYLEIGH = {
    "sensing": {"ranging": "toa", "pilots": "comb"},
    "channel": {"fading": "rayleigh"},
    "frame": {"j_max": 5},
}


TOA_AOA_ULA = {
    "sensing": {"ranging": "toa_aoa", "pilots": "comb"},
    "channel": {"fading": "rician", "antennas": 8},
    "selection": {"k": 2},
    "frame": {"j_max": 5},
}


RSS_AOA_ULA_K1 = {
    "sensing": {"ranging": "rss_aoa"},
    "channel": {"antennas": 8},
    "selection": {"k": 1},
    "frame": {"j_max": 6},
}


INF_SH_TOA = {
    "channel": {"fading": "inf", "inf_subscenario": "sh"},
    "deployment": {"area_width_m": 120.0, "area_height_m": 60.0},
    "sensing": {"ranging": "toa", "pilots": "comb"},
    "frame": {"j_max": 5},
}


@pytest.mark.parametrize(
    "scenario",
    [None, TOA_RAYLEIGH, TOA_AOA_ULA, RSS_AOA_ULA_K1, INF_SH_TOA],
    ids=["paper", "toa-comb-rayleigh", "toa-aoa-ula-k2", "rss-aoa-ula-k1", "factory-sh-toa"],
)
def test_a_session_driven_by_world_is_the_cli_trace_of_the_same_trial(
    cli: Path, tmp_path: Path, scenario: Optional[Dict[str, Any]]
) -> None:
    args = ["trace", "--seed", "3", "--trial", "5", "--out", str(tmp_path)]
    if scenario is None:
        # the trace's default configuration: the paper's AWGN setting, J_max = 10, proposed
        scenario = {"frame": {"j_max": 10}}
    else:
        config = tmp_path / "exp.toml"
        config.write_text(isac._isac.toml_from_json(json.dumps({"experiment": {"name": "t"}, "scenario": scenario})))
        args += ["--config", str(config), "--point", "0"]
    out = run_cli(cli, args, tmp_path)
    assert out.returncode == 0, out.stderr
    trace = json.loads((tmp_path / "trace-seed3-trial5.json").read_text())
    world = isac.World(scenario, seed=3, trial=5)
    assert world.target == (trace["target"]["x"], trace["target"]["y"])
    assert world.aps.tolist() == [[a["x"], a["y"]] for a in trace["aps"]]
    session = world.edge_server().session("proposed", seed=3, trial=5)
    for it in trace["iterations"]:
        plan = session.plan
        assert plan is not None and plan.subset == it["subset"] and plan.rbs_per_ap == it["rbs_per_ap"]
        reports = world.sense(plan)
        assert [(r.ap, r.range_m, r.samples, r.floored) for r in reports] == [
            (r["ap"], r["range_m"], r["samples"], r["floored"]) for r in it["reports"]
        ]
        assert [(r.toa_range_m, r.rms_bandwidth_hz) for r in reports] == [
            (r["toa"]["range_m"], r["toa"]["rms_bandwidth_hz"]) if "toa" in r else (None, None)
            for r in it["reports"]
        ]
        assert [(r.bearing_rad, r.mirror_rad, r.angular_information, r.endfire_alias) for r in reports] == [
            (
                r["aoa"]["bearing_rad"],
                r["aoa"].get("mirror_rad"),
                r["aoa"]["angular_information"],
                r["aoa"].get("endfire_alias", False),
            )
            if "aoa" in r
            else (None, None, None, False)
            for r in it["reports"]
        ]
        step = session.submit(reports)
        assert step.estimate == (it["estimate"]["x"], it["estimate"]["y"])
        assert step.ambiguous == it["ambiguous"]
    assert session.plan is None and session.done
    assert session.estimate == (trace["final_estimate"]["x"], trace["final_estimate"]["y"])
    assert session.converged_at == trace["converged_at"]


def test_a_late_range_is_excluded_and_the_step_says_which() -> None:
    # five APs all sensing, AP 2's range 5 m late (500 σ of the reports' own 1 cm): the residual
    # test of estimator.nlos excludes it, the step names it, the estimate is the target
    aps = [(10.0, 10.0), (110.0, 15.0), (60.0, 55.0), (15.0, 50.0), (105.0, 45.0)]
    target = (52.0, 31.0)
    server = isac.EdgeServer(aps, k=5, scenario={"estimator.nlos": "residual_test", "deployment": {"area_width_m": 120.0, "area_height_m": 60.0}})
    session = server.session("benchmark1", seed=1, j_max=1)
    plan = session.plan
    assert plan is not None
    reports = [
        isac.Report(ap, math.dist(aps[ap], target) + (5.0 if ap == 2 else 0.0), variance_m2=1e-4) for ap in plan.subset
    ]
    step = session.submit(reports)
    assert step.excluded == [2] and "excluded=[2]" in repr(step)
    assert math.dist(step.estimate, target) < 0.01
    # the step's cost is that of the solve it ended with: the consistent ranges, fitted exactly
    assert step.cost < 1e-9 and step.stop == "Converged"
    import pickle

    assert pickle.loads(pickle.dumps(step)) == step


def test_a_factory_hall_from_python_names_its_bad_parameters() -> None:
    # the hall's parameters reach World and EdgeServer as every parameter does; bad ones name
    # themselves (an AP above the ceiling, a target below the floor, heights without a hall)
    hall = {"channel": {"fading": "inf", "inf_subscenario": "dl"}, "deployment": {"area_width_m": 120.0, "area_height_m": 60.0}}
    world = isac.World(hall, seed=1)
    assert world.aps.shape == (40, 2)
    for bad, named in [
        ({"deployment.ap_height_m": 12.0}, "deployment.ap_height_m"),
        ({"deployment.target_height_m": -1.0}, "deployment.target_height_m"),
        ({"channel.inf_subscenario": "xl"}, "inf_subscenario"),
        ({"channel.clutter_density": 1.5}, "channel.clutter_density"),
    ]:
        with pytest.raises(isac.InvalidParameterError, match=named):
            isac.World({**hall, **bad})
    with pytest.raises(isac.InvalidParameterError, match="deployment.ap_height_m"):
        isac.EdgeServer([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)], scenario={"deployment": {"ap_height_m": 3.0}})


def test_a_hall_with_machines_gives_its_floor_plan_to_the_edge_server() -> None:
    # a drawn hall: World.hall holds its boxes (B, 5), none under an AP's antenna or the target;
    # its edge server takes them (map-aware selection), and so does one built from the boxes
    # by hand; a map-aware option without a hall, and a box outside the hall, name themselves
    hall = {
        "channel": {"fading": "inf", "inf_subscenario": "sl", "hall_layout": "drawn"},
        "deployment": {"area_width_m": 120.0, "area_height_m": 60.0},
        "sensing": {"ranging": "toa", "pilots": "comb"},
        "selection": {"los_aware": "map"},
    }
    world = isac.World(hall, seed=2)
    boxes = world.hall
    assert boxes.ndim == 2 and boxes.shape[1] == 5 and len(boxes) > 10
    assert np.all(boxes[:, 2] > boxes[:, 0]) and np.all(boxes[:, 4] == 2.0)
    tx, ty = world.target
    assert not np.any((boxes[:, 0] <= tx) & (tx <= boxes[:, 2]) & (boxes[:, 1] <= ty) & (ty <= boxes[:, 3]))
    world.edge_server()
    plan = {**hall, "channel": {"fading": "inf", "inf_subscenario": "sl"}}
    server = isac.EdgeServer(world.aps, scenario=plan, hall=boxes)
    assert server.aps.shape == (40, 2)
    with pytest.raises(isac.InvalidParameterError, match="selection.los_aware"):
        isac.EdgeServer(world.aps, scenario=plan)
    with pytest.raises(isac.InvalidParameterError, match="channel.machines"):
        isac.EdgeServer(world.aps, scenario=plan, hall=[[100.0, 10.0, 130.0, 20.0, 2.0]])
    flat = isac.World({"channel": {"fading": "inf"}, "deployment": {"area_width_m": 120.0, "area_height_m": 60.0}})
    assert flat.hall.shape == (0, 5)


def test_echo_features_travel_in_reports_and_set_blocked_ones_aside() -> None:
    # a hall at 400 MHz whose APs report their echo features; the edge server of the same
    # scenario sets aside the reports whose first path carries less than 0.3 of the echo
    hall = {
        "channel": {"fading": "inf", "inf_subscenario": "sl"},
        "deployment": {"area_width_m": 120.0, "area_height_m": 60.0},
        "radio": {"numerology": 3},
        "sensing": {"ranging": "toa", "pilots": "comb", "toa_estimator": "windowed_first_path", "echo_features": True},
        "selection": {"k": 6},
        "estimator": {"los_ratio_min": 0.3},
    }
    set_aside = 0
    for trial in range(6):
        world = isac.World(hall, seed=4, trial=trial)
        server = world.edge_server()
        session = server.session("benchmark1", seed=4, trial=trial, j_max=1, rbs_per_ap=7)
        plan = session.plan
        assert plan is not None
        reports = world.sense(plan)
        for r in reports:
            assert r.first_path_ratio is not None and 0.0 <= r.first_path_ratio <= 1.0
            assert r.delay_spread_s is not None and r.delay_spread_s >= 0.0
            assert r.multipath_variance_m2 is not None and r.multipath_variance_m2 >= 0.0
            assert "first_path_ratio=" in repr(r) and "multipath_variance_m2=" in repr(r)
            import pickle

            assert pickle.loads(pickle.dumps(r)) == r
        low = sorted(r.ap for r in reports if r.first_path_ratio < 0.3)
        step = session.submit(reports)
        # the lowest ratios go first while 3 ranges remain
        assert set(step.excluded) <= set(low) and len(step.excluded) == min(len(low), len(reports) - 3)
        set_aside += len(step.excluded)
    assert set_aside > 0
    # the features come as a pair, and a ratio outside [0, 1] is refused
    with pytest.raises(isac.InvalidReportError, match="delay_spread_s"):
        isac.Report(0, 10.0, first_path_ratio=0.5)
    with pytest.raises(isac.InvalidReportError, match="first_path_ratio"):
        isac.Report(0, 10.0, multipath_variance_m2=0.01)
    session = server.session("benchmark1", seed=1, j_max=1, rbs_per_ap=7)
    with pytest.raises(isac.InvalidReportError, match=r"reports\[0\]\.first_path_ratio"):
        session.submit([{"ap": 0, "range_m": 10.0, "delay_spread_s": 1e-8}])
    plan = session.plan
    assert plan is not None
    bad = [
        isac.Report(ap, 10.0, 7 * 168, toa_range_m=10.0, rms_bandwidth_hz=1e8, first_path_ratio=1.5, delay_spread_s=0.0)
        for ap in plan.subset
    ]
    with pytest.raises(isac.InvalidReportError, match="first_path_ratio = 1.5"):
        session.submit(bad)
    with pytest.raises(isac.InvalidParameterError, match="estimator.los_ratio_min"):
        isac.EdgeServer(world.aps, scenario={**hall, "sensing": {**hall["sensing"], "echo_features": False}})


def test_angles_need_their_arrays_and_flag_the_mirror() -> None:
    # one AP with a ULA: the first estimate has two mirror solutions unless the area rules one
    # out; the session flags it instead of guessing silently
    scenario = {"sensing": {"ranging": "rss_aoa"}, "channel": {"antennas": 8}, "selection": {"k": 1}, "frame": {"j_max": 1}}
    flagged = 0
    for trial in range(20):
        world = isac.World(scenario, seed=2, trial=trial)
        assert len(world.axes) == len(world.aps)
        session = world.edge_server().session("proposed", seed=2, trial=trial)
        plan = session.plan
        assert plan is not None
        step = session.submit(world.sense(plan))
        flagged += step.ambiguous
    assert 0 < flagged < 20
    assert isac.World(None).axes == []
    # a bearing sent to a range-only edge server is an error, not silently dropped
    ranges_only = isac.EdgeServer([(0.0, 0.0), (100.0, 0.0), (0.0, 100.0)], k=3).session("proposed", seed=1)
    plan = ranges_only.plan
    assert plan is not None
    with pytest.raises(isac.InvalidReportError, match="bearing"):
        ranges_only.submit([isac.Report(ap, 50.0, 168, bearing_rad=0.3, angular_information=10.0) for ap in plan.subset])
    with pytest.raises(isac.InvalidParameterError, match="axes"):
        isac.EdgeServer([(0.0, 0.0), (1.0, 5.0), (7.0, 2.0)], scenario=scenario, axes=[0.0])
    with pytest.raises(isac.InvalidParameterError, match="channel.antennas"):
        isac.EdgeServer([(0.0, 0.0)], scenario={"sensing": {"ranging": "rss_aoa"}, "selection": {"k": 1}})


def test_own_noise_free_ranges_converge_on_the_target() -> None:
    rng = np.random.default_rng(4)
    aps = rng.uniform(0, 200, size=(40, 2))
    target = np.array([83.0, 121.0])
    server = isac.EdgeServer(aps, k=3)
    session = server.session("proposed", seed=11)
    while (plan := session.plan) is not None:
        d = np.linalg.norm(aps[plan.subset] - target, axis=1)
        session.submit([isac.Report(int(ap), float(r), 168) for ap, r in zip(plan.subset, d)])
    assert session.converged_at is not None and session.iterations == session.converged_at
    assert session.estimate is not None
    assert math.dist(session.estimate, target) < 1e-6


def test_reports_must_answer_the_plan() -> None:
    server = isac.EdgeServer([(0, 0), (100, 0), (0, 100), (100, 100)], k=3)
    session = server.session(seed=2)
    plan = session.plan
    assert plan is not None
    with pytest.raises(isac.InvalidReportError, match="must answer the plan"):
        session.submit([{"ap": plan.subset[0], "range_m": 50.0}])
    with pytest.raises(isac.InvalidReportError, match="not a finite positive number"):
        session.submit([{"ap": ap, "range_m": float("nan")} for ap in plan.subset])
    # a plan answered correctly afterwards still works
    step = session.submit([{"ap": ap, "range_m": 70.0} for ap in plan.subset])
    assert step.iteration == 1 and step.subset == plan.subset


def test_localize_equals_isac_localize_on_the_example(cli: Path, tmp_path: Path) -> None:
    example = ROOT / "examples" / "reports.json"
    out = run_cli(cli, ["localize", str(example), "--json"], tmp_path)
    assert out.returncode == 0, out.stderr
    expected = json.loads(out.stdout)
    given = json.loads(example.read_text())
    aps = [(a["x"], a["y"]) for a in given["aps"]]
    server = isac.EdgeServer(aps, k=given.get("k"), scenario=given.get("scenario"))
    got = server.localize(given["reports"], previous=None)
    # the keys of `isac localize --json`, with the estimate a point (x, y) as everywhere in Python
    assert got["estimate"] == (expected["estimate"]["x"], expected["estimate"]["y"])
    assert {**got, "estimate": expected["estimate"]} == expected


def test_localize_on_a_real_deployment_finds_and_flags() -> None:
    # APs spread over [300, 600] m: the region is theirs, not the simulation's 200 x 200 m
    aps = [(300.0, 300.0), (600.0, 320.0), (450.0, 600.0), (320.0, 580.0), (580.0, 560.0)]
    target = (451.0, 448.0)
    reports = [{"ap": i, "range_m": float(np.hypot(a[0] - target[0], a[1] - target[1]))} for i, a in enumerate(aps)]
    server = isac.EdgeServer(aps, k=3)
    got = server.localize(reports)
    assert abs(got["estimate"][0] - 451.0) < 1e-6 and abs(got["estimate"][1] - 448.0) < 1e-6
    assert got["fit"]["consistent"] and not got["on_boundary"] and got["warnings"] == []
    # a region that excludes the target: the estimate is on its boundary, a field and a warning
    with pytest.warns(UserWarning, match="boundary"):
        fenced = server.localize(reports, region=(0.0, 400.0, 0.0, 400.0))
    assert fenced["on_boundary"] and fenced["region"] == {"x_min": 0.0, "x_max": 400.0, "y_min": 0.0, "y_max": 400.0}
    # inconsistent reports: a warning naming the worst, and the field
    tri = isac.EdgeServer([(0.0, 0.0), (100.0, 0.0), (0.0, 100.0)], k=3)
    with pytest.warns(UserWarning, match="inconsistent with their variances"):
        bad = tri.localize([{"ap": i, "range_m": 1.0} for i in range(3)])
    assert not bad["fit"]["consistent"] and bad["fit"]["p_value"] < 1e-3
    # your own variances: the σ of every residual and the ellipse follow them
    own = server.localize([isac.Report(r["ap"], r["range_m"], variance_m2=4e-4) for r in reports])
    assert all(abs(r["sigma_m"] - 0.02) < 1e-15 for r in own["residuals"])
    assert repr(isac.Report(0, 5.0, variance_m2=4e-4)).endswith("variance_m2=0.0004)")
    same = server.localize([dict(r, variance_m2=4e-4) for r in reports])
    assert same == own
    with pytest.raises(isac.InvalidReportError, match=r"reports\[0\]\.variance_m2"):
        server.localize([dict(r, variance_m2=-1.0) for r in reports])
    # a range no target in the region can give is bad input, naming the report
    huge = list(reports)
    huge[3] = {"ap": 3, "range_m": 1e9}
    with pytest.raises(isac.InvalidReportError, match=r"reports\[3\]\.range_m"):
        server.localize(huge)


@pytest.mark.parametrize(
    "aps, target",
    [
        ([(300.0, 300.0), (600.0, 320.0), (450.0, 600.0), (320.0, 580.0), (580.0, 560.0)], (451.0, 448.0)),
        ([(-50.0, -40.0), (40.0, -50.0), (50.0, 45.0), (-45.0, 50.0), (0.0, 5.0)], (-20.0, 10.0)),
    ],
    ids=["aps-far-from-the-origin", "aps-around-the-origin"],
)
def test_sessions_and_localize_solve_on_the_aps_region(aps: Any, target: Any) -> None:
    # before: (200, 200), (0, 0) or (0, 49.5), the simulation's default area; now the target
    server = isac.EdgeServer(aps, k=3)
    x0, x1, y0, y1 = server.region
    assert x0 < min(a[0] for a in aps) and x1 > max(a[0] for a in aps) and "bounding box" in server.region_source
    exact = [{"ap": i, "range_m": math.dist(a, target)} for i, a in enumerate(aps)]
    assert np.allclose(server.localize(exact)["estimate"], target, atol=1e-6)
    for method in ("proposed", "benchmark2"):
        session = server.session(method, seed=1, j_max=4)
        while not session.done:
            plan = session.plan
            assert plan is not None
            step = session.submit([exact[ap] for ap in plan.subset])
            assert not step.on_boundary
        assert session.estimate is not None and np.allclose(session.estimate, target, atol=1e-4)
    # a region that fences the target out: the session's step says so
    fenced = isac.EdgeServer(aps, k=3, region=(target[0] + 5, target[0] + 100, target[1] - 50, target[1] + 50))
    session = fenced.session("proposed", seed=1, j_max=1)
    plan = session.plan
    assert plan is not None
    assert session.submit([exact[ap] for ap in plan.subset]).on_boundary
    # and pickling keeps the region given
    import pickle

    assert pickle.loads(pickle.dumps(fenced)).region == fenced.region


def test_select_and_its_batched_form_agree() -> None:
    rng = np.random.default_rng(1)
    aps = rng.uniform(0, 200, size=(40, 2))
    server = isac.EdgeServer(aps, k=3)
    n = 2500  # more rows than one parallel work unit (1024), so the order of the units counts
    estimates = rng.uniform(0, 200, size=(n, 2))
    subsets, wgdop = server.select_batch(estimates)
    assert subsets.shape == (n, 3) and subsets.dtype == np.int64 and wgdop.shape == (n,)
    for q, s, w in zip(estimates, subsets, wgdop):
        one, w1 = server.select((float(q[0]), float(q[1])))
        assert one == s.tolist() and w1 == w
    # ToA weights select by d^-4: the ranging is a scenario parameter
    toa = isac.EdgeServer(aps, k=3, scenario={"sensing": {"ranging": "toa", "pilots": "comb"}})
    assert toa.select((100.0, 100.0))[1] < server.select((100.0, 100.0))[1]


def test_bad_input_and_a_panic_reach_python_as_exceptions() -> None:
    with pytest.raises(isac.InvalidParameterError, match="selection.k"):
        isac.EdgeServer([(0, 0), (1, 0), (0, 1)], k=2)
    with pytest.raises(isac.InvalidParameterError, match="aps"):
        isac.EdgeServer([(0, 0), (float("inf"), 0), (0, 1)])
    with pytest.raises(isac.InvalidParameterError, match="did you mean `channel.fading`"):
        isac.EdgeServer([(0, 0), (1, 0), (0, 1)], scenario={"channel": {"fadin": "awgn"}})
    with pytest.raises(isac.InvalidParameterError, match="method"):
        isac.EdgeServer([(0, 0), (1, 0), (0, 1)]).session("best")
    with pytest.raises(isac.NumericalError, match="no feasible subset"):
        isac.EdgeServer([(0, 0), (1, 0), (2, 0), (3, 0)], k=3).select((10.0, 0.0))
    server = isac.EdgeServer([(0, 0), (100, 0), (0, 100), (100, 100)])
    for rbs in (0, 36):  # K = 3 APs share the 106 RBs of a sensing period: 1..=35 each
        with pytest.raises(isac.InvalidParameterError, match="rbs_per_ap"):
            server.select((30.0, 30.0), rbs_per_ap=rbs)
        with pytest.raises(isac.InvalidParameterError, match="rbs_per_ap"):
            server.session("proposed", rbs_per_ap=rbs)
    with pytest.raises(isac.InvalidParameterError, match="estimates"):
        server.select_batch(np.array([[30.0, 30.0], [np.nan, 1.0]]))
    with pytest.raises(isac.InvalidParameterError, match="estimates"):
        server.select_batch(np.zeros((4, 3)))
    world = isac.World(seed=1)
    for plan in (isac.Plan([0, 1, 99], 1), isac.Plan([0, 0, 2], 1), isac.Plan([], 1), isac.Plan([0, 1, 2], 0)):
        with pytest.raises(isac.InvalidParameterError, match="plan"):
            world.sense(plan)
    for j in (0, 10**6):
        with pytest.raises(isac.InvalidParameterError, match="frame.j_max"):
            server.session("proposed", j_max=j)
    from isac import _isac

    with pytest.raises(BaseException) as e:
        _isac._panic_for_tests()
    assert type(e.value).__name__ == "PanicException" and "deliberate panic" in str(e.value)
    # the interpreter and the package still work
    assert isac.EdgeServer([(0, 0), (100, 0), (0, 100)]).select((30.0, 30.0))[0] == [0, 1, 2]


def test_toa_reports_are_fused_by_a_toa_server_and_never_dropped() -> None:
    toa = {"sensing": {"ranging": "toa", "pilots": "comb"}, "frame": {"j_max": 5}}
    world = isac.World(toa, seed=2, trial=1)
    session = world.edge_server().session("proposed", seed=2, trial=1)
    while (plan := session.plan) is not None:
        reports = world.sense(plan)
        assert all(r.toa_range_m is not None and r.rms_bandwidth_hz is not None for r in reports)
        session.submit(reports)
    assert session.estimate is not None and math.dist(session.estimate, world.target) < 0.1
    # an RSS server would use only range_m: a ToA report is refused, not silently cut short
    rss_server = isac.EdgeServer(world.aps)
    rss_session = rss_server.session("proposed", seed=2, trial=1)
    plan = rss_session.plan
    assert plan is not None
    with pytest.raises(isac.InvalidReportError, match="ToA range"):
        rss_session.submit(world.sense(plan))
    with pytest.raises(isac.InvalidReportError, match="session"):
        rss_server.localize(world.sense(isac.Plan([0, 1, 2], 1)))
    # a misspelt key of a report dict is an error, not a default
    with pytest.raises(isac.InvalidReportError, match="unknown key `range`"):
        rss_session.submit([{"ap": a, "range": 50.0} for a in plan.subset])
    with pytest.raises(isac.InvalidReportError, match="unknown key `sample`"):
        rss_server.localize([{"ap": a, "range_m": 50.0, "sample": 168} for a in range(3)])


def test_value_classes_and_the_edge_server_pickle_and_copy() -> None:
    import copy
    import pickle

    report = isac.Report(2, 41.5, 336, toa_range_m=41.4, rms_bandwidth_hz=5e6, variance_m2=1e-4)
    plan = isac.Plan([0, 3, 5], 2)
    for value in (report, plan):
        assert pickle.loads(pickle.dumps(value)) == value
        assert copy.copy(value) == value and copy.deepcopy(value) == value
    aps = [(0.0, 0.0), (100.0, 0.0), (0.0, 100.0), (100.0, 100.0)]
    server = isac.EdgeServer(aps, k=3, scenario={"radio": {"tx_power_dbm": 20.0}})
    again = pickle.loads(pickle.dumps(server))
    assert again.k == 3 and again.scenario_json == server.scenario_json
    assert np.array_equal(again.aps, server.aps)
    assert again.select((30.0, 40.0)) == server.select((30.0, 40.0))
    session = server.session("proposed", seed=1)
    step = session.submit([{"ap": ap, "range_m": 50.0} for ap in session.plan.subset])
    assert pickle.loads(pickle.dumps(step)) == step and copy.copy(step) == step
    # what holds a run in progress or a random stream says why it does not pickle
    with pytest.raises(TypeError, match="run in progress"):
        pickle.dumps(session)
    with pytest.raises(TypeError, match="random stream"):
        copy.copy(isac.World(seed=1))
    # a session's steps are Steps, and pickle
    assert session.steps == [step] and pickle.loads(pickle.dumps(session.steps)) == [step]


def test_run_results_pickle_and_an_unpickled_shard_still_merges(tmp_path: Path) -> None:
    import copy
    import pickle

    exp = {"experiment": {"name": "p", "trials": 60}, "sweep": [{"parameter": "selection.k", "values": [3, 4]}]}
    whole = isac.run(exp)
    again = pickle.loads(pickle.dumps(whole))
    assert again.csv() == whole.csv() and again.provenance == whole.provenance
    assert (again.name, again.trials, again.seed, again.shard, again.plots) == (
        whole.name, whole.trials, whole.seed, whole.shard, whole.plots
    )
    assert again.columns == whole.columns and repr(again) == repr(whole)
    assert copy.deepcopy(again).csv() == whole.csv()
    # a shard pickled (e.g. returned by a multiprocessing worker) writes the same part file,
    # and the parts merge into the unsharded run, bit for bit
    paths = []
    for i in range(2):
        shard = pickle.loads(pickle.dumps(isac.run(exp, shard=(i, 2))))
        assert shard.shard == (i, 2)
        paths.append(tmp_path / f"p{i}.part")
        shard.write_part(paths[-1])
    assert isac.merge(paths)[0].csv() == whole.csv()
    # a Reproduction pickles with its runs
    rep = pickle.loads(pickle.dumps(isac.reproduce("fig3", trials=50)))
    assert rep.csv("fig3") == isac.reproduce("fig3", trials=50).csv("fig3")
    with pytest.raises(KeyError, match="plots"):
        again.csv("nope")
    with pytest.raises(TypeError, match="RunResult"):
        pickle.dumps(whole._run)
