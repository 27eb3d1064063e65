"""isac.Sensor: the AP's sensing on a user's CSI (docs/csi.md). The world's own echoes, handed
out by World.echo and sensed again, are its reports bit for bit; a hand-made echo on a numpy
array is ranged where it was put; bad arrays name the parameter."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict

import numpy as np
import pytest

import isac

from conftest import run_cli

FIELDS = [
    "ap", "range_m", "samples", "floored", "toa_range_m", "rms_bandwidth_hz", "bearing_rad", "mirror_rad",
    "angular_information", "endfire_alias", "first_path_ratio", "delay_spread_s", "multipath_variance_m2",
    "range_rate_mps", "range_rate_var_m2s2",
]


def fields(r: isac.Report) -> Dict[str, Any]:
    return {f: getattr(r, f) for f in FIELDS}


SCENARIOS = {
    "toa_aoa": {"sensing": {"sampler": "symbols", "ranging": "toa_aoa"}, "channel": {"antennas": 4}},
    "hybrid_tdl_features": {
        "sensing": {"sampler": "symbols", "ranging": "hybrid", "echo_features": True, "toa_estimator": "first_path"},
        "channel": {"fading": "tdl"},
    },
    "doppler": {"sensing": {"ranging": "toa", "doppler": True, "comb_symbols": 4}, "target": {"motion": "constant_velocity"}},
}


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_the_worlds_echo_sensed_again_is_its_report(name: str) -> None:
    scenario = SCENARIOS[name]
    world = isac.World(scenario, seed=3, trial=1)
    twin = isac.World(scenario, seed=3, trial=1)
    sensor = isac.Sensor(scenario)
    for plan in [isac.Plan([0, 1, 2], 2), isac.Plan([5, 7], 1)]:
        reports, echoes = world.echo(plan)
        # the world draws what `sense` draws
        assert [fields(r) for r in twin.sense(plan)] == [fields(r) for r in reports]
        assert len(echoes) == len(reports)
        for r, echo in zip(reports, echoes):
            assert echo.dtype == np.complex128 and echo.shape == sensor.shape(plan.rbs_per_ap)
            axis = world.axes[r.ap] if world.axes else 0.0
            again = sensor.report(echo, rbs=plan.rbs_per_ap, ap=r.ap, axis_rad=axis)
            assert fields(again) == fields(r)
            # a copy in another memory order is the same array
            again = sensor.report(np.asfortranarray(echo), rbs=plan.rbs_per_ap, ap=r.ap, axis_rad=axis)
            assert fields(again) == fields(r)


def test_a_hand_made_echo_is_ranged_where_it_was_put() -> None:
    # a noise-free delay on the pilots: Y[m, k, l] = A e^{-j2π f_k τ}, τ = 2d/c
    sensor = isac.Sensor({"sensing": {"ranging": "toa", "comb_symbols": 2}})
    rbs = 4
    m, n, l = sensor.shape(rbs)
    f = sensor.pilot_frequencies_hz(rbs)
    assert f.shape == (n,) and np.all(np.diff(f) > 0)
    for d in [7.5, 55.0, 130.0]:
        tau = 2 * d / 299_792_458.0
        y = 1e-5 * np.exp(-2j * np.pi * f * tau)
        csi = np.broadcast_to(y[None, :, None], (m, n, l))
        r = sensor.report(csi, rbs=rbs, noise_w=sensor.noise_w * 1e-6, ap=2)
        assert r.ap == 2 and r.samples == m * n * l
        assert r.toa_range_m is not None and abs(r.toa_range_m - d) < 1e-3, (d, r.toa_range_m)
    # as nested lists too
    r = sensor.report(csi.tolist(), rbs=rbs)
    assert r.toa_range_m is not None and abs(r.toa_range_m - 130.0) < 0.05


def test_bad_csi_names_the_parameter() -> None:
    sensor = isac.Sensor({"sensing": {"ranging": "toa"}})
    shape = sensor.shape()
    good = np.full(shape, 1e-6 + 0j)
    assert sensor.report(good).toa_range_m is not None
    with pytest.raises(isac.InvalidParameterError, match="`csi`"):
        sensor.report(good[:, :-1, :])
    with pytest.raises(isac.InvalidParameterError, match="`csi`"):
        sensor.report(good[0])
    bad = good.copy()
    bad[0, 3, 0] = np.nan
    with pytest.raises(isac.InvalidParameterError, match=r"`csi\[0, 3, 0\]`"):
        sensor.report(bad)
    with pytest.raises(isac.InvalidParameterError, match="csi.noise_w"):
        sensor.report(good, noise_w=-1.0)
    with pytest.raises(isac.InvalidParameterError, match="`csi`"):
        sensor.report("not an array")
    with pytest.raises(isac.InvalidParameterError, match="rbs"):
        sensor.report(good, rbs=0)
    with pytest.raises(isac.InvalidParameterError, match="sensing.sampler"):
        isac.World({"sensing": {"ranging": "toa"}}).echo(isac.Plan([0, 1, 2], 1))


def test_isac_sense_reads_an_archive_and_isac_localize_its_output(cli: Path, tmp_path: Path) -> None:
    scenario = {"sensing": {"sampler": "symbols", "ranging": "toa"}}
    world = isac.World(scenario, seed=5, trial=2)
    plan = isac.Plan([0, 3, 5, 8], 2)
    reports, echoes = world.echo(plan)
    archive = tmp_path / "csi.npz"
    np.savez_compressed(archive, csi=np.stack(echoes), ap=np.array(plan.subset), rbs=2, aps=world.aps)
    toml = tmp_path / "scenario.toml"
    toml.write_text('sensing.sampler = "symbols"\nsensing.ranging = "toa"\n')
    out = run_cli(cli, ["sense", str(archive), "--scenario", str(toml), "--full"], tmp_path)
    assert out.returncode == 0, out.stderr
    full = json.loads(out.stdout)
    # the CLI's reports are the world's, bit for bit (JSON keeps every double exactly)
    assert [(f["ap"], f["range_m"], f["samples"], f["toa"]["range_m"]) for f in full] == [
        (r.ap, r.range_m, r.samples, r.toa_range_m) for r in reports
    ]
    out = run_cli(cli, ["sense", str(archive), "--scenario", str(toml)], tmp_path)
    assert out.returncode == 0, out.stderr
    (tmp_path / "reports.json").write_text(out.stdout)
    loc = run_cli(cli, ["localize", str(tmp_path / "reports.json"), "--json"], tmp_path)
    assert loc.returncode == 0, loc.stderr
    fix = json.loads(loc.stdout)
    est = np.array([fix["estimate"]["x"], fix["estimate"]["y"]])
    # the ToA fix lies within 4σ of its own ellipse's major axis of the truth
    assert np.linalg.norm(est - np.array(world.target)) < 4 * fix["ellipse"]["major_m"], (est, world.target)
    # bad archives are bad input naming what is wrong
    np.savez(tmp_path / "no_aps.npz", csi=np.stack(echoes), ap=np.array(plan.subset), rbs=2)
    np.savez(tmp_path / "c64.npz", csi=np.stack(echoes).astype(np.complex64), ap=np.array(plan.subset), rbs=2)
    np.savez(tmp_path / "far.npz", csi=np.stack(echoes), ap=np.array([0, 3, 5, 99]), rbs=2, aps=world.aps)
    np.savez(tmp_path / "shape.npz", csi=np.stack(echoes), ap=np.array(plan.subset), rbs=1)
    # a header that claims 2^40 elements its entry does not hold: an error, never an abort
    import zipfile

    header = "{'descr': '<c16', 'fortran_order': False, 'shape': (1048576, 1048576, 1, 1), }"
    header += " " * ((64 - (10 + len(header) + 1) % 64) % 64) + "\n"
    npy = b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode() + bytes(64)
    with zipfile.ZipFile(tmp_path / "huge.npz", "w") as z:
        z.writestr("csi.npy", npy)
    for name, expected in [
        ("huge.npz", "more than the 192 bytes its entry holds"),
        ("no_aps.npz", "needs the AP positions"),
        ("c64.npz", "`csi`"),
        ("far.npz", "`ap[3]` = 99"),
        ("shape.npz", "`csi`"),
    ]:
        bad = run_cli(cli, ["sense", str(tmp_path / name), "--scenario", str(toml)], tmp_path)
        assert bad.returncode == 2 and expected in bad.stderr, (name, bad.stderr)


def test_an_echo_from_ray_traced_paths() -> None:
    # a direct path from 30 m at azimuth 1.1 rad and a weaker reflection 12 m longer
    sensor = isac.Sensor({"sensing": {"ranging": "toa_aoa", "toa_estimator": "first_path"}, "channel": {"antennas": 4}})
    c = 299_792_458.0
    delay = np.array([30.0 / c, 42.0 / c])
    gain = np.array([2e-4 * np.exp(0.3j), 5e-5 * np.exp(-1.0j)])
    azimuth = np.array([1.1, 2.5])
    clean = sensor.echo_from_paths(delay, gain, azimuth, rbs=4)
    assert clean.shape == sensor.shape(4) and clean.dtype == np.complex128
    assert np.array_equal(clean, sensor.echo_from_paths(delay, gain, azimuth, rbs=4))
    # the direct path alone is ranged and found where it is (the pilots' 720 kHz cannot resolve
    # the reflection 12 m behind it: with it, the peak moves towards the reflection's delays)
    direct = sensor.echo_from_paths(delay[:1], gain[:1], azimuth[:1], rbs=4)
    r = sensor.report(direct, rbs=4, noise_w=sensor.noise_w * 1e-6)
    assert r.toa_range_m is not None and abs(r.toa_range_m - 30.0) < 0.01, r.toa_range_m
    assert r.bearing_rad is not None and min(abs(r.bearing_rad - 1.1), abs((r.mirror_rad or 9.0) - 1.1)) < 0.01
    both = sensor.report(clean, rbs=4, noise_w=sensor.noise_w * 1e-6)
    assert both.toa_range_m is not None and 30.0 < both.toa_range_m < 42.0
    # the noise is drawn from the seed: the same seed, the same array
    noisy = sensor.echo_from_paths(delay, gain, azimuth, rbs=4, seed=7)
    assert np.array_equal(noisy, sensor.echo_from_paths(delay, gain, azimuth, rbs=4, seed=7))
    assert not np.array_equal(noisy, sensor.echo_from_paths(delay, gain, azimuth, rbs=4, seed=8))
    assert not np.array_equal(noisy, clean)
    with pytest.raises(isac.InvalidParameterError, match="delay_s"):
        sensor.echo_from_paths([-1.0], [1e-4])
    with pytest.raises(isac.InvalidParameterError, match="one each per path"):
        sensor.echo_from_paths(delay, gain[:1])
