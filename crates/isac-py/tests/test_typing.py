"""The type stubs, checked: mypy --strict on the examples and on a sample of the API."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

SAMPLE = '''
from typing import List, Optional, Tuple
import numpy as np
import isac

r: isac.RunResult = isac.reproduce("fig3", trials=10)
col: np.ndarray = r.table["error_mean_m"]
server = isac.EdgeServer(np.zeros((4, 2)), k=3)
subset: List[int]
w: float
subset, w = server.select((1.0, 2.0))
s: isac.Session = server.session("proposed", seed=1)
plan: Optional[isac.Plan] = s.plan
step: isac.Step = s.submit([isac.Report(0, 1.0), {"ap": 1, "range_m": 2.0}])
est: Optional[Tuple[float, float]] = s.estimate
world = isac.World(seed=1, trial=0)
reports: List[isac.Report] = world.sense(isac.Plan([0, 1, 2], 1))
err: type = isac.InvalidParameterError
'''


def test_mypy_accepts_the_examples_and_the_api(tmp_path: Path) -> None:
    sample = tmp_path / "sample.py"
    sample.write_text(SAMPLE)
    mypy = [sys.executable, "-m", "mypy"]
    assert shutil.which("mypy") or subprocess.run([*mypy, "--version"], capture_output=True).returncode == 0, (
        "mypy is part of the test extra: pip install ./crates/isac-py[test]"
    )
    out = subprocess.run(
        [*mypy, "--strict", "--no-incremental", str(sample), str(HERE.parent / "examples")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_a_wrong_call_is_a_type_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("import isac\nisac.EdgeServer([(0.0, 0.0)]).select('here')\n")
    out = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental", str(bad)], capture_output=True, text=True
    )
    assert out.returncode == 1 and "select" in out.stdout, out.stdout
