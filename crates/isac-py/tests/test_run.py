"""isac.run and isac.reproduce: the CLI's numbers, bit for bit, as numpy columns."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import isac

from conftest import ROOT, run_cli

DENSE = ROOT / "examples" / "dense.toml"


def test_run_equals_the_cli_csv_for_the_same_experiment_and_seed(cli: Path, tmp_path: Path) -> None:
    # an experiment without plots: the CLI writes every point to dense.csv
    out = run_cli(cli, ["run", str(DENSE), "--trials", "300", "--seed", "9", "--out", str(tmp_path)], tmp_path)
    assert out.returncode == 0, out.stderr
    cli_csv = (tmp_path / "dense.csv").read_text()
    r = isac.run(DENSE, trials=300, seed=9)
    assert r.csv() == cli_csv
    # every column, parsed: the same values
    header = cli_csv.splitlines()[0].split(",")
    assert r.columns == header
    assert r.table["trials"].dtype == np.int64 and (r.table["trials"] == 300).all()
    assert r.table["error_mean_m"].dtype == np.float64
    assert r.table["method"].dtype.kind == "U"
    rows = [line.split(",") for line in cli_csv.splitlines()[1:]]
    for j, name in enumerate(header):
        column = r.table[name]
        for i, row in enumerate(rows):
            value = row[j]
            if column.dtype.kind == "U":
                assert column[i] == value, name
            elif value == "":
                assert np.isnan(column[i]), name
            else:
                assert column[i] == float(value), name


def test_reproduce_equals_the_cli_figure_and_its_provenance(cli: Path, tmp_path: Path) -> None:
    out = run_cli(cli, ["reproduce", "fig4b", "--trials", "150", "--out", str(tmp_path)], tmp_path)
    assert out.returncode == 0, out.stderr
    r = isac.reproduce("fig4b", trials=150)
    assert r.csv("fig4b") == (tmp_path / "fig4b.csv").read_text()
    p = r.provenance
    assert p["seed"] == 1 and p["trials_per_point"] == 150 and p["version"] == isac.__version__
    assert p["base_scenario"]["radio"]["wavelength_m"] == 0.03
    assert r.config["methods"][0]["label"] == "Proposed (rho = K)"
    assert len(r.config["points"]) == 14


def test_a_dict_and_toml_text_are_the_file(tmp_path: Path) -> None:
    text = DENSE.read_text()
    as_dict = {
        "experiment": {"name": "dense", "trials": 20000, "seed": 7},
        "scenario": {"deployment": {"n_aps": 100}, "channel": {"fading": "rician", "antennas": 4}},
        "method": [{"preset": "proposed", "rbs_per_ap": 1}, {"preset": "benchmark3"}],
        "sweep": [
            {"parameter": "selection.k", "values": [3, 4, 5]},
            {"parameter": "frame.feedback_ms", "range": {"start": 0, "stop": 3, "step": 1}},
        ],
    }
    a = isac.run(text, trials=80)
    b = isac.run(as_dict, trials=80)
    c = isac.run(str(DENSE), trials=80)
    assert a.csv() == b.csv() == c.csv()
    # one line of TOML is text too, not a file name
    one_line = isac.run('experiment.name = "t"', trials=10)
    assert one_line.name == "t"


def test_threads_do_not_change_any_number() -> None:
    one = isac.reproduce("fig3", trials=300, threads=1)
    two = isac.reproduce("fig3", trials=300, threads=2)
    assert one.csv() == two.csv()
    assert one.provenance["threads"] == 1 and two.provenance["threads"] == 2


def test_shards_merge_into_the_unsharded_run(cli: Path, tmp_path: Path) -> None:
    whole = isac.run(DENSE, trials=90)
    paths = []
    for i in range(3):
        part = isac.run(DENSE, trials=90, shard=(i, 3))
        assert part.shard == (i, 3)
        path = tmp_path / f"dense.part-{i}-of-3"
        assert len(part.write_part(path)) == 64
        paths.append(path)
    (merged,) = isac.merge(paths)
    assert merged.csv() == whole.csv()
    # the CLI merges the parts the package wrote, and writes the same table
    out = run_cli(cli, ["merge", *map(str, paths), "--out", str(tmp_path / "m")], tmp_path)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "m" / "dense.csv").read_text() == whole.csv()
    assert [p["file"] for p in merged.provenance["merged_from"]] == [p.name for p in paths]


def test_a_reproduce_target_shards_and_merges_into_the_unsharded_tables(tmp_path: Path) -> None:
    whole = isac.reproduce("fig3", trials=60)
    paths = []
    for i in range(2):
        for run in isac.reproduce("fig3", trials=60, shard=(i, 2)).runs:
            assert run.shard == (i, 2)
            path = tmp_path / f"{run.name}.part-{i}-of-2"
            run.write_part(path)
            paths.append(path)
    (merged,) = isac.merge(paths)
    assert merged.csv("fig3") == whole.csv("fig3")


def test_streaming_statistics_are_the_clis_and_merge_from_shards(cli: Path, tmp_path: Path) -> None:
    # every trial's values kept up to exact_trials; above it, streaming statistics (a sketch)
    text = DENSE.read_text().replace("[experiment]", "[experiment]\nexact_trials = 0", 1)
    f = tmp_path / "dense.toml"
    f.write_text(text)
    out = run_cli(cli, ["run", str(f), "--trials", "200", "--out", str(tmp_path / "c")], tmp_path)
    assert out.returncode == 0, out.stderr
    whole = isac.run(text, trials=200, threads=1)
    assert whole.csv() == (tmp_path / "c" / "dense.csv").read_text()
    assert whole.provenance["statistics"]["storage"] == "streaming"
    assert isac.run(DENSE, trials=200).provenance["statistics"]["storage"] == "exact"
    paths = []
    for i in range(2):
        path = tmp_path / f"dense.part-{i}-of-2"
        isac.run(text, trials=200, shard=(i, 2)).write_part(path)
        paths.append(path)
    (merged,) = isac.merge(paths)
    assert merged.csv() == whole.csv()


def test_pandas_and_the_progress_callback() -> None:
    pandas = pytest.importorskip("pandas")
    calls = []
    r = isac.reproduce("fig3", trials=400, progress=lambda done, total: calls.append((done, total)))
    frame = r.to_pandas()
    assert isinstance(frame, pandas.DataFrame) and list(frame.columns) == r.columns and len(frame) == 50
    assert calls and calls[-1] == (400, 400)  # one point group of 400 trials
    assert all(b == 400 for _, b in calls) and [a for a, _ in calls] == sorted(a for a, _ in calls)


def test_the_gil_is_released_while_trials_run() -> None:
    # a Python thread keeps counting while a run is in progress
    ticks = []
    stop = threading.Event()

    def count() -> None:
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    started = time.perf_counter()
    isac.reproduce("fig4a", trials=2000, threads=1)
    elapsed = time.perf_counter() - started
    stop.set()
    t.join()
    during = [x for x in ticks if started <= x <= started + elapsed]
    assert elapsed > 0.3, elapsed
    assert len(during) > 0.3 * elapsed / 0.001, f"{len(during)} ticks in {elapsed:.2f} s"


def test_ctrl_c_interrupts_a_long_run() -> None:
    code = (
        "import isac, sys\n"
        "print('ready', flush=True)\n"
        "try:\n"
        "    isac.reproduce('fig4a', trials=10**6, threads=1)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted'); sys.exit(3)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stdout.readline() == "ready\n"
    time.sleep(1.0)  # well into the run (10^6 trials per point take minutes)
    sent = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 3 and "interrupted" in out, (p.returncode, out, err)
    assert time.perf_counter() - sent < 5.0


def test_bad_input_names_the_parameter_as_the_cli_does(cli: Path, tmp_path: Path) -> None:
    body = '[experiment]\nname = "t"\n[scenario]\nchannel.antenas = 4\n'
    with pytest.raises(isac.InvalidParameterError, match="did you mean `channel.antennas`") as e:
        isac.run(body, trials=10)
    assert isinstance(e.value, ValueError) and isinstance(e.value, isac.IsacError)
    f = tmp_path / "t.toml"
    f.write_text(body)
    out = run_cli(cli, ["run", str(f), "--out", str(tmp_path)], tmp_path)
    assert out.returncode == 2
    assert str(e.value) in out.stderr.replace(str(f), "the experiment text")
    with pytest.raises(isac.InvalidParameterError, match="selection.k"):
        isac.run({"experiment": {"name": "t"}, "scenario": {"selection": {"k": 2}}})
    with pytest.raises(isac.InvalidParameterError, match="sensing.comb_symbols"):
        isac.run({"experiment": {"name": "t"}, "scenario": {"sensing": {"pilots": "comb", "comb_symbols": 5}}})
    with pytest.raises(isac.InvalidParameterError, match="trials"):
        isac.reproduce("fig3", trials=0)
    # a size the machine cannot hold is refused up front, naming the count: not an abort (with
    # every trial's values kept: streaming statistics, above exact_trials, need no check)
    huge = {"experiment": {"name": "huge", "exact_trials": 10**13}}
    with pytest.raises(isac.InvalidParameterError, match=r"`trials` \(--trials\) = 1000000000000"):
        isac.run(huge, trials=10**12)
    with pytest.raises(isac.InvalidParameterError, match="trials per point fit"):
        isac.run(huge, trials=10**12)
    with pytest.raises(isac.InvalidParameterError, match="experiment.sketch_accuracy"):
        isac.run({"experiment": {"name": "t", "sketch_accuracy": 0.0}})
    for kw in ({"trials": -1}, {"seed": -1}, {"threads": -2}, {"trials": 2**64}):
        with pytest.raises(isac.InvalidParameterError, match=next(iter(kw))):
            isac.reproduce("fig3", **kw)
    with pytest.raises(isac.InvalidParameterError, match="shard"):
        isac.run(DENSE, trials=10, shard=(0, -1))
    with pytest.raises(TypeError, match="trials"):
        isac.reproduce("fig3", trials=1.5)  # type: ignore[arg-type]
    with pytest.raises(isac.InvalidParameterError, match="target"):
        isac.reproduce("fig9")
    with pytest.raises(isac.InvalidParameterError, match="reading"):
        isac.run(ROOT / "no-such-file.toml")


def test_corrupt_parts_are_refused(tmp_path: Path) -> None:
    part = isac.run(DENSE, trials=30, shard=(0, 1))
    path = tmp_path / "dense.part-0-of-1"
    part.write_part(path)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 1
    path.write_bytes(bytes(data))
    with pytest.raises(isac.IncompatibleError, match="checksum mismatch"):
        isac.merge([path])
    assert os.path.exists(path)
