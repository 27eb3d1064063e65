"""numpy-native input: array-likes and numpy scalars are taken where they mean what they say,
and every wrong value raises one isac exception class naming its parameter (the hostile-input
table of docs/python.md, a test per row)."""

from __future__ import annotations

import math
from typing import Any, Callable, Dict, List, Tuple, Type

import numpy as np
import pandas as pd
import pytest

import isac

APS = [(0.0, 0.0), (100.0, 0.0), (0.0, 100.0), (100.0, 100.0)]
TARGET = (37.0, 58.0)
EXACT = [{"ap": i, "range_m": math.dist(a, TARGET)} for i, a in enumerate(APS)]
TINY = {"experiment": {"name": "t", "trials": 8}}


def server() -> isac.EdgeServer:
    return isac.EdgeServer(APS, k=3)


def session() -> isac.Session:
    return server().session("proposed", seed=2)


# what a user passes → what it must equal (the canonical spelling)
ACCEPTED: List[Tuple[str, Callable[[], Any], Callable[[], Any]]] = [
    ("aps as int array", lambda: isac.EdgeServer(np.array(APS, dtype=int), k=3).aps, lambda: server().aps),
    ("aps as float32 array", lambda: isac.EdgeServer(np.array(APS, dtype=np.float32), k=3).aps, lambda: server().aps),
    ("aps as DataFrame", lambda: isac.EdgeServer(pd.DataFrame(APS, columns=["x", "y"]), k=3).aps, lambda: server().aps),
    ("aps as lists", lambda: isac.EdgeServer([list(a) for a in APS], k=3).aps, lambda: server().aps),
    ("k as numpy int", lambda: isac.EdgeServer(APS, k=np.int64(3)).k, lambda: 3),
    ("select at an array", lambda: server().select(np.array([37, 58])), lambda: server().select((37.0, 58.0))),
    ("select at a list", lambda: server().select([37.0, 58.0]), lambda: server().select((37.0, 58.0))),
    ("select at numpy scalars", lambda: server().select((np.float32(37), np.int16(58))), lambda: server().select((37.0, 58.0))),
    (
        "select_batch of ints",
        lambda: server().select_batch(np.array([[37, 58], [10, 10]]))[0].tolist(),
        lambda: server().select_batch(np.array([[37.0, 58.0], [10.0, 10.0]]))[0].tolist(),
    ),
    (
        "select_batch of a list",
        lambda: server().select_batch([[37, 58], [10, 10]])[1].tolist(),
        lambda: server().select_batch(np.array([[37.0, 58.0], [10.0, 10.0]]))[1].tolist(),
    ),
    ("rbs_per_ap as numpy int", lambda: server().select((37.0, 58.0), rbs_per_ap=np.uint8(2)), lambda: server().select((37.0, 58.0), 2)),
    (
        "localize numpy fields",
        lambda: server().localize([{"ap": np.int64(r["ap"]), "range_m": np.float64(r["range_m"])} for r in EXACT])["estimate"],
        lambda: server().localize(EXACT)["estimate"],
    ),
    (
        "localize previous as array",
        lambda: server().localize(EXACT, previous=np.array([30, 50]))["estimate"],
        lambda: server().localize(EXACT, previous=(30.0, 50.0))["estimate"],
    ),
    ("World seed as numpy int", lambda: isac.World(seed=np.int32(3)).target, lambda: isac.World(seed=3).target),
    ("trials as numpy int", lambda: isac.run(TINY, trials=np.int64(6)).trials, lambda: 6),
    (
        "numpy values in a dict",
        lambda: isac.run({**TINY, "scenario": {"channel": {"antennas": np.int32(2)}, "radio": {"tx_power_dbm": np.float32(20)}}}).csv(),
        lambda: isac.run({**TINY, "scenario": {"channel": {"antennas": 2}, "radio": {"tx_power_dbm": 20.0}}}).csv(),
    ),
    (
        "dotted keys in an experiment dict",
        lambda: isac.run({**TINY, "scenario": {"channel.antennas": 2, "selection.k": 4}}).csv(),
        lambda: isac.run({**TINY, "scenario": {"channel": {"antennas": 2}, "selection": {"k": 4}}}).csv(),
    ),
    (
        "dotted keys in a scenario dict",
        lambda: isac.World({"channel.antennas": 4, "deployment.n_aps": 12}, seed=5).aps.tolist(),
        lambda: isac.World({"channel": {"antennas": 4}, "deployment": {"n_aps": 12}}, seed=5).aps.tolist(),
    ),
    ("Plan of numpy ints", lambda: isac.Plan(np.array([0, 2, 3]), np.int64(1)), lambda: isac.Plan([0, 2, 3], 1)),
    ("Report of numpy values", lambda: isac.Report(np.int64(1), np.float32(2.5), np.uint16(168)), lambda: isac.Report(1, 2.5, 168)),
]


@pytest.mark.parametrize("given, canonical", [(g, c) for _, g, c in ACCEPTED], ids=[a[0] for a in ACCEPTED])
def test_array_likes_and_numpy_scalars_are_taken(given: Callable[[], Any], canonical: Callable[[], Any]) -> None:
    got, want = given(), canonical()
    if isinstance(want, np.ndarray):
        assert isinstance(got, np.ndarray) and got.dtype == np.float64 and np.array_equal(got, want)
    else:
        assert got == want


# the hostile-input table: what a user passes → the exception class and the parameter named
HOSTILE: List[Tuple[str, Callable[[], Any], Type[BaseException], str]] = [
    ("aps of shape (4, 3)", lambda: isac.EdgeServer(np.zeros((4, 3)), k=3), isac.InvalidParameterError, r"`aps`.*\(N, 2\)"),
    ("aps as text", lambda: isac.EdgeServer("0,0;1,1", k=3), isac.InvalidTypeError, "`aps`"),
    ("aps with NaN", lambda: isac.EdgeServer([(0.0, 0.0), (1.0, math.nan), (5.0, 1.0)], k=3), isac.InvalidParameterError, "`aps`: row 1"),
    ("k negative", lambda: isac.EdgeServer(APS, k=-1), isac.InvalidParameterError, "`k` = -1"),
    ("k a bool", lambda: isac.EdgeServer(APS, k=True), isac.InvalidTypeError, "`k` = True.*not a bool"),
    ("k a float", lambda: isac.EdgeServer(APS, k=3.0), isac.InvalidTypeError, "`k` = 3.0"),
    ("axes as text", lambda: isac.EdgeServer(APS, k=3, axes="x"), isac.InvalidTypeError, "`axes`"),
    ("region of 3 numbers", lambda: isac.EdgeServer(APS, k=3, region=(0, 1, 2)), isac.InvalidParameterError, "`region`"),
    ("region upside down", lambda: isac.EdgeServer(APS, k=3, region=(10, 0, 0, 10)), isac.InvalidParameterError, "`region`"),
    ("estimate of 3 numbers", lambda: server().select([1.0, 2.0, 3.0]), isac.InvalidParameterError, "`estimate`.*3 numbers"),
    ("estimate as text", lambda: server().select("here"), isac.InvalidTypeError, "`estimate`"),
    ("estimate infinite", lambda: server().select((math.inf, 0.0)), isac.InvalidParameterError, "`estimate`.*not finite"),
    ("estimates of shape (2,)", lambda: server().select_batch(np.array([1.0, 2.0])), isac.InvalidParameterError, "`estimates`"),
    ("rbs_per_ap negative", lambda: server().select((1.0, 2.0), rbs_per_ap=-1), isac.InvalidParameterError, "`rbs_per_ap` = -1"),
    ("rbs_per_ap a bool", lambda: server().select((1.0, 2.0), rbs_per_ap=True), isac.InvalidTypeError, "`rbs_per_ap`"),
    ("session seed negative", lambda: server().session(seed=-1), isac.InvalidParameterError, "`seed` = -1"),
    ("session trial a float", lambda: server().session(trial=1.5), isac.InvalidTypeError, "`trial` = 1.5"),
    ("session j_max negative", lambda: server().session(j_max=-1), isac.InvalidParameterError, "`j_max` = -1"),
    ("session rbs_per_ap negative", lambda: server().session(rbs_per_ap=-2), isac.InvalidParameterError, "`rbs_per_ap` = -2"),
    ("session of an unknown method", lambda: server().session("best"), isac.InvalidParameterError, "`method`"),
    ("World seed negative", lambda: isac.World(seed=-1), isac.InvalidParameterError, "`seed` = -1"),
    ("World stream a bool", lambda: isac.World(stream=False), isac.InvalidTypeError, "`stream`"),
    ("Report ap negative", lambda: isac.Report(-1, 10.0), isac.InvalidReportError, "`ap` = -1"),
    ("Report samples negative", lambda: isac.Report(0, 10.0, -1), isac.InvalidReportError, "`samples` = -1"),
    ("Report range as text", lambda: isac.Report(0, "10"), isac.InvalidReportError, "`range_m`"),
    ("Report ap a bool", lambda: isac.Report(True, 10.0), isac.InvalidReportError, "`ap` = True"),
    ("Plan with a negative AP", lambda: isac.Plan([0, -1, 2], 1), isac.InvalidParameterError, r"`subset\[1\]` = -1"),
    ("Plan rbs_per_ap negative", lambda: isac.Plan([0, 1, 2], -1), isac.InvalidParameterError, "`rbs_per_ap` = -1"),
    ("localize ap negative", lambda: server().localize([{"ap": -1, "range_m": 10.0}]), isac.InvalidReportError, r"`reports\[0\]\.ap` = -1"),
    ("localize ap a bool", lambda: server().localize([{"ap": True, "range_m": 10.0}]), isac.InvalidReportError, r"`reports\[0\]\.ap` = True"),
    ("localize range as text", lambda: server().localize([{"ap": 0, "range_m": "10"}]), isac.InvalidReportError, r"`reports\[0\]\.range_m`"),
    ("localize samples negative", lambda: server().localize([{"ap": 0, "range_m": 1.0, "samples": -3}]), isac.InvalidReportError, r"`reports\[0\]\.samples`"),
    ("localize an AP that is not there", lambda: server().localize([{"ap": 9, "range_m": 50.0}] * 3), isac.InvalidReportError, r"reports\[0\]\.ap = 9"),
    ("localize a misspelt key", lambda: server().localize([{"ap": 0, "range": 50.0}]), isac.InvalidReportError, "unknown key `range`"),
    ("localize k negative", lambda: server().localize(EXACT, k=-1), isac.InvalidParameterError, "`k` = -1"),
    ("localize previous of 1 number", lambda: server().localize(EXACT, previous=[1.0]), isac.InvalidParameterError, "`previous`"),
    ("localize fit_false_alarm as text", lambda: server().localize(EXACT, fit_false_alarm="low"), isac.InvalidTypeError, "`fit_false_alarm`"),
    ("localize fit_false_alarm 2", lambda: server().localize(EXACT, fit_false_alarm=2.0), isac.InvalidParameterError, "`fit_false_alarm`"),
    ("submit ap negative", lambda: session().submit([{"ap": -1, "range_m": 50.0}]), isac.InvalidReportError, r"`reports\[0\]\.ap` = -1"),
    ("submit range as text", lambda: session().submit([{"ap": 0, "range_m": "a"}]), isac.InvalidReportError, r"`reports\[0\]\.range_m`"),
    ("submit range and rss", lambda: session().submit([{"ap": 0, "range_m": 5.0, "rss_dbm": -90.0}]), isac.InvalidReportError, r"reports\[0\].*not both"),
    ("submit the wrong APs", lambda: session().submit([{"ap": 9, "range_m": 50.0}]), isac.InvalidReportError, "must answer the plan"),
    ("submit a misspelt key", lambda: session().submit([{"ap": 0, "range": 50.0}]), isac.InvalidReportError, "unknown key `range`"),
    ("submit a flag as text", lambda: session().submit([{"ap": 0, "range_m": 5.0, "floored": "no"}]), isac.InvalidReportError, r"`reports\[0\]\.floored`"),
    ("trials a bool", lambda: isac.run(TINY, trials=True), isac.InvalidTypeError, "`trials` = True"),
    ("trials negative", lambda: isac.run(TINY, trials=-5), isac.InvalidParameterError, "`trials` = -5"),
    ("seed a float", lambda: isac.run(TINY, seed=1.0), isac.InvalidTypeError, "`seed` = 1.0"),
    ("threads negative", lambda: isac.reproduce("fig3", threads=-1), isac.InvalidParameterError, "`threads` = -1"),
    ("shard of one number", lambda: isac.run(TINY, shard=(1,)), isac.InvalidTypeError, "`shard`"),
    ("progress as text", lambda: isac.run(TINY, progress="yes"), isac.InvalidTypeError, "`progress` = 'yes'"),
    ("a dotted key given twice", lambda: isac.World({"channel.antennas": 4, "channel": {"antennas": 2}}), isac.InvalidParameterError, "`channel.antennas` is given twice"),
    ("a dotted key misspelt", lambda: isac.World({"channel.antenas": 4}), isac.InvalidParameterError, "channel.antennas"),
    ("a value JSON cannot hold", lambda: isac.run({**TINY, "scenario": {"radio": {"tx_power_dbm": object()}}}), isac.InvalidParameterError, "cannot be parameters"),
    ("NaN in a dict", lambda: isac.World({"radio": {"tx_power_dbm": math.nan}}), isac.InvalidParameterError, "cannot be parameters"),
]


@pytest.mark.parametrize(
    "call, error, named", [(c, e, n) for _, c, e, n in HOSTILE], ids=[h[0] for h in HOSTILE]
)
def test_hostile_input_names_its_parameter(call: Callable[[], Any], error: Type[BaseException], named: str) -> None:
    with pytest.raises(error, match=named) as e:
        call()
    # one class per kind: every bad input is an isac error and a ValueError; a wrong type is
    # also a TypeError (as Python has it)
    assert isinstance(e.value, isac.IsacError) and isinstance(e.value, ValueError)
    assert isinstance(e.value, TypeError) == isinstance(e.value, isac.InvalidTypeError)


def test_the_same_report_error_is_the_same_class_in_localize_and_submit() -> None:
    bad: Dict[str, Any] = {"ap": 0, "range_m": 5.0, "variance_m2": "small"}
    for call in (lambda: server().localize([bad] * 3), lambda: session().submit([bad])):
        with pytest.raises(isac.InvalidReportError, match=r"`reports\[0\]\.variance_m2`"):
            call()


def test_rss_dbm_is_taken_by_submit_as_by_localize() -> None:
    # the RSS of eq. (5) for a range, then the session's step from it equals the one from the range
    s = isac.EdgeServer(APS, k=3)
    by_range = s.session("proposed", seed=4)
    by_rss = s.session("proposed", seed=4)
    plan = by_range.plan
    assert plan is not None
    local = s.localize([{"ap": 0, "rss_dbm": -100.0}, *EXACT[1:]])
    d0 = local["residuals"][0]["range_m"]
    ranges = {r["ap"]: r["range_m"] for r in EXACT}
    ranges[0] = d0
    a = by_range.submit([{"ap": ap, "range_m": ranges[ap]} for ap in plan.subset])
    b = by_rss.submit([{"ap": ap, "rss_dbm": -100.0} if ap == 0 else {"ap": ap, "range_m": ranges[ap]} for ap in plan.subset])
    assert a == b


def test_points_are_tuples_everywhere() -> None:
    s = server()
    local = s.localize(EXACT)
    sess = s.session("proposed", seed=1)
    plan = sess.plan
    assert plan is not None
    step = sess.submit([EXACT[ap] for ap in plan.subset])
    for p in (local["estimate"], step.estimate, step.fused, sess.estimate, isac.World(seed=1).target):
        assert isinstance(p, tuple) and len(p) == 2 and all(isinstance(v, float) for v in p)
    subset, wgdop = s.select(local["estimate"])
    assert isinstance(subset, list) and isinstance(wgdop, float)
    subsets, wgdops = s.select_batch([local["estimate"]])
    assert subsets.tolist() == [subset] and wgdops.tolist() == [wgdop]
    assert all(isinstance(st, isac.Step) for st in sess.steps)
    for value in (s, sess, step, plan, isac.World(seed=1), isac.Report(0, 1.0)):
        assert repr(value).startswith(type(value).__name__ + "(")
