"""The type stubs, checked: mypy --strict on the examples and on a script that uses every public
name (it is type-checked, not run)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

SAMPLE = '''
from typing import Any, Dict, List, Optional, Tuple
import numpy as np
import numpy.typing as npt
import isac

rep: isac.Reproduction = isac.reproduce("fig3", trials=10, seed=1, threads=1, progress=None)
r: isac.RunResult = rep.runs[0]
report: Optional[str] = rep.report
names: List[str] = isac.targets() + isac.configs()
col: np.ndarray = r.table["error_mean_m"]
cols: List[str] = r.columns
tab: Dict[str, np.ndarray] = r.table_of(None)
frame: Any = r.to_pandas()
version: str = isac.__version__
plots: List[str] = r.plots
text: str = r.csv("fig3") + r.source + isac.config("fig3")
prov: Dict[str, Any] = r.provenance
cfg: Dict[str, Any] = r.config
meta: Tuple[str, int, int, float] = (r.name, r.trials, r.seed, r.elapsed_s)
part = isac.run({"experiment": {"name": "t"}}, trials=10, shard=(0, 2), progress=lambda d, t: None)
sh: Optional[Tuple[int, int]] = part.shard
digest: str = part.write_part("t.part-0-of-2")
merged: List[isac.RunResult] = isac.merge(["t.part-0-of-2"])
server = isac.EdgeServer(np.zeros((4, 2)), k=3, scenario={"channel": {"antennas": 4}})
aps: npt.NDArray[np.float64] = server.aps
k: int = server.k
subset: List[int]
w: float
subset, w = server.select((1.0, 2.0), rbs_per_ap=1)
subsets, wgdops = server.select_batch(np.zeros((3, 2)))
subset, w = server.select(np.array([1, 2]))
subsets, wgdops = server.select_batch([[1, 2], [3, 4]], rbs_per_ap=np.int64(1))
region: Tuple[float, float, float, float] = server.region
fenced = isac.EdgeServer([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)], k=np.int64(3), region=(0.0, 1.0, 0.0, 1.0))
loc: Dict[str, Any] = server.localize([isac.Report(0, 1.0)], previous=(1.0, 1.0), k=3)
s: isac.Session = server.session("proposed", seed=1, trial=0, stream=0, j_max=3, rbs_per_ap=1)
plan: Optional[isac.Plan] = s.plan
step: isac.Step = s.submit([isac.Report(0, 1.0, 168, toa_range_m=1.0, rms_bandwidth_hz=1e6), {"ap": 1, "range_m": 2.0}])
fields: Tuple[List[int], Tuple[float, float], Tuple[float, float], float, str, int, Optional[int]] = (
    step.subset, step.estimate, step.fused, step.cost, step.stop, step.iteration, step.converged_at)
est: Optional[Tuple[float, float]] = s.estimate
steps: List[isac.Step] = s.steps
edge: bool = step.on_boundary
done: bool = s.done
its: int = s.iterations
world = isac.World({"channel": {"fading": "rician"}}, seed=1, trial=0, stream=0)
target: Tuple[float, float] = world.target
reports: List[isac.Report] = world.sense(isac.Plan([0, 1, 2], 1))
ws: isac.EdgeServer = world.edge_server()
sensor = isac.Sensor({"sensing": {"ranging": "toa"}})
csi_shape: Tuple[int, int, int] = sensor.shape(rbs=2)
freqs: npt.NDArray[np.float64] = sensor.pilot_frequencies_hz(2)
sensed: isac.Report = sensor.report(np.zeros(csi_shape, dtype=complex), rbs=2, noise_w=1e-12, ap=0, axis_rad=0.0)
sigma2: float = sensor.noise_w
paths_csi: npt.NDArray[np.complex128] = sensor.echo_from_paths([1e-7], [1e-4 + 0j], [0.5], rbs=2, axis_rad=0.1, seed=1)
echo_reports, echo_arrays = world.echo(isac.Plan([0, 1, 2], 1))
first_echo: npt.NDArray[np.complex128] = echo_arrays[0]
import isac.dask
job: isac.dask.ShardedRun = isac.dask.submit("fig3.toml", client=None, shards=2, trials=10, seed=1, threads=1, retries=0)
futures: List[Any] = job.futures
shard_parts: List[isac.dask.Part] = job.parts(progress=lambda done, total: None, timeout=60.0)
merged_run: isac.RunResult = isac.dask.run({"experiment": {"name": "t"}}, shards=2, out="o", parts_dir="p")
merged_target: isac.Reproduction = isac.dask.reproduce("fig3", shards=2, progress=True)
errors: Tuple[type, ...] = (isac.IsacError, isac.InvalidParameterError, isac.InvalidReportError, isac.InvalidTypeError,
                            isac.IncompatibleError, isac.NumericalError, isac.InternalError)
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
