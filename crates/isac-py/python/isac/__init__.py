"""isac: cooperative localization with ISAC-empowered 6G in-X subnetworks, from Python.

The Monte Carlo engine of the paper *"Toward ISAC-empowered subnetworks: Cooperative
localization and iterative node selection"* (Nozari, Leyva-Mayorga, Saggese, Berardinelli) and
of the study beyond it, and the edge server as a component:

- :func:`run` and :func:`reproduce` run experiments (the TOML experiment files of the ``isac``
  command, or dicts with the same schema) and return a :class:`RunResult` whose tidy table has
  numpy columns; the same seed gives the ``isac`` command's numbers, bit for bit.
- :class:`EdgeServer` selects subsets (P1.1, the WGDOP of eq. 10) and fuses range reports
  (P2, the WLS of eq. 14); :meth:`EdgeServer.session` steps through Algorithm 1 one sensing
  occasion at a time, fed with your own ranges or with a :class:`World`'s.
- :class:`World` is the simulated world of one Monte Carlo trial (deployment, channel,
  sensing, and a moving target with its clock), which produces :class:`Report` s for a
  :class:`Plan`.
- :class:`Sensor` is the AP's sensing as a component: the report an AP sends from the CSI of
  its echo (a complex numpy array; docs/csi.md), from your measurements or ray tracer.
- :meth:`EdgeServer.tracker` follows a moving target epoch by epoch (:class:`Tracker`,
  docs/tracking.md): each epoch a run of Algorithm 1 from the tracker's prediction.

Units are SI: metres, seconds, watts (dBm where a name says so).
"""

from __future__ import annotations

import csv as _csv
import io as _io
import json as _json
import os as _os
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as _np

from . import _isac
from ._errors import (
    IncompatibleError,
    InternalError,
    InvalidParameterError,
    InvalidReportError,
    InvalidTypeError,
    IsacError,
    NumericalError,
)
from ._isac import EdgeServer, Epoch, Plan, Report, Sensor, Session, Step, Tracker, World

__version__: str = _isac.__version__

Progress = Union[None, bool, Callable[[int, int], Any]]
Experiment = Union[str, "_os.PathLike[str]", Mapping[str, Any]]


class RunResult:
    """The results of one experiment: its tidy table (one row per point × method, the columns
    of the ``isac`` command's CSV files), the resolved configuration and the provenance."""

    def __init__(self, run: Union[_isac.Run, "_Snapshot"]) -> None:
        self._run = run
        self._tables: Dict[Optional[str], Dict[str, _np.ndarray]] = {}

    def __reduce__(self) -> Tuple[Any, Tuple[Dict[str, Any]]]:
        """Pickle and copy: the run's tables and sidecars as text (its every output, bit for
        bit), and for a sharded run its part file, so that an unpickled shard still merges."""
        return (_unpickle_run, (_snapshot_state(self),))

    @property
    def name(self) -> str:
        """The experiment's name (the stem of its output files)."""
        return self._run.name

    @property
    def trials(self) -> int:
        """Monte Carlo trials per point."""
        return self._run.trials

    @property
    def seed(self) -> int:
        """The master seed."""
        return self._run.seed

    @property
    def shard(self) -> Optional[Tuple[int, int]]:
        """(I, N) when only shard I of N of the trials was computed."""
        return self._run.shard

    @property
    def elapsed_s(self) -> float:
        """Wall time of the computation, s."""
        return self._run.elapsed_s

    @property
    def plots(self) -> List[str]:
        """The experiment's plots; each has its own table (:meth:`table_of`)."""
        return self._run.plot_names

    def csv(self, plot: Optional[str] = None) -> str:
        """The table as CSV text, exactly what the ``isac`` command writes to ``<name>.csv``
        (``plot=None``: every point) or ``<plot>.csv`` (a plot's points, or its CDF table)."""
        return self._run.csv(plot)

    def table_of(self, plot: Optional[str] = None) -> Dict[str, _np.ndarray]:
        """The table as numpy columns: integers as int64, other numbers as float64 (an empty
        field is NaN), text as str."""
        if plot not in self._tables:
            self._tables[plot] = _columns(self.csv(plot))
        return self._tables[plot]

    @property
    def table(self) -> Dict[str, _np.ndarray]:
        """Every point × method (:meth:`table_of` with ``plot=None``)."""
        return self.table_of(None)

    @property
    def columns(self) -> List[str]:
        """The names of the table's columns, in order."""
        return list(self.table)

    def to_pandas(self, plot: Optional[str] = None) -> Any:
        """The table as a pandas DataFrame (pandas must be installed)."""
        try:
            import pandas
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("RunResult.to_pandas needs pandas: pip install pandas") from e
        return pandas.DataFrame(self.table_of(plot))

    @property
    def provenance(self) -> Dict[str, Any]:
        """The JSON sidecar of the table: the resolved configuration of every point, seed,
        trials, crate version, threads, vector registers, wall time."""
        out: Dict[str, Any] = _json.loads(self._run.sidecar(None))
        return out

    @property
    def config(self) -> Dict[str, Any]:
        """The resolved configuration: the base scenario, the methods, the sweeps and every
        point's scenario (from :attr:`provenance`)."""
        p = self.provenance
        return {k: p[k] for k in ("experiment", "base_scenario", "methods", "sweep", "points")}

    @property
    def source(self) -> str:
        """The experiment file's text."""
        return self._run.source

    def write_part(self, path: Union[str, "_os.PathLike[str]"]) -> str:
        """Writes the part file of a sharded run (``shard=(i, n)``) as ``isac run --shard``
        writes it, for :func:`merge` or ``isac merge``; returns its SHA-256."""
        return self._run.write_part(_os.fspath(path))

    def __repr__(self) -> str:
        shard = f", shard={self.shard}" if self.shard else ""
        return f"RunResult({self.name!r}, trials={self.trials}, seed={self.seed}{shard})"


_SNAPSHOT_VERSION = 1


def _snapshot_state(result: RunResult) -> Dict[str, Any]:
    run = result._run
    if isinstance(run, _Snapshot):
        return run.state
    names: List[Optional[str]] = [None, *run.plot_names]
    state: Dict[str, Any] = {
        "version": _SNAPSHOT_VERSION,
        "isac": __version__,
        "name": run.name,
        "trials": run.trials,
        "seed": run.seed,
        "shard": run.shard,
        "elapsed_s": run.elapsed_s,
        "plot_names": run.plot_names,
        "selected_plots": run.selected_plots,
        "source": run.source,
        "csv": {n: run.csv(n) for n in names},
        "sidecar": {n: run.sidecar(n) for n in names},
        "part": None,
    }
    if run.shard is not None:
        import tempfile

        with tempfile.TemporaryDirectory() as d:
            path = _os.path.join(d, "part")
            sha256 = run.write_part(path)
            with open(path, "rb") as f:
                state["part"] = (f.read(), sha256)
    return state


def _unpickle_run(state: Dict[str, Any]) -> RunResult:
    if state.get("version") != _SNAPSHOT_VERSION:
        raise IncompatibleError(
            f"this pickled RunResult has format {state.get('version')!r}; isac {__version__} reads "
            f"format {_SNAPSHOT_VERSION} (re-run or re-pickle it with this version)"
        )
    return RunResult(_Snapshot(state))


class _Snapshot:
    """What an unpickled :class:`RunResult` answers from: the run's outputs as they were
    pickled (the same interface as the extension's ``Run``)."""

    def __init__(self, state: Dict[str, Any]) -> None:
        self.state = state

    def __getattr__(self, name: str) -> Any:
        state = self.__dict__.get("state", {})
        if name in ("name", "trials", "seed", "elapsed_s", "plot_names", "selected_plots", "source"):
            return state[name]
        if name == "shard":
            shard = state["shard"]
            return None if shard is None else tuple(shard)
        raise AttributeError(name)

    def _text(self, kind: str, plot: Optional[str]) -> str:
        texts: Dict[Optional[str], str] = self.state[kind]
        if plot not in texts:
            raise KeyError(f"`{plot}`: the plots of `{self.state['name']}` are {self.state['plot_names']}")
        return texts[plot]

    def csv(self, plot: Optional[str] = None) -> str:
        return self._text("csv", plot)

    def sidecar(self, plot: Optional[str] = None) -> str:
        return self._text("sidecar", plot)

    def write_part(self, path: str) -> str:
        part = self.state["part"]
        if part is None:
            raise ValueError("write_part: this run is not sharded (run it with shard=(i, n))")
        data, sha256 = part
        tmp = f"{path}.tmp{_os.getpid()}"
        with open(tmp, "wb") as f:
            f.write(data)
        _os.replace(tmp, path)
        return str(sha256)


def _columns(text: str) -> Dict[str, _np.ndarray]:
    """CSV text as numpy columns (int64, float64 with NaN for empty fields, or str)."""
    rows = list(_csv.reader(_io.StringIO(text)))
    header, body = rows[0], rows[1:]
    out: Dict[str, _np.ndarray] = {}
    for i, name in enumerate(header):
        values = [r[i] for r in body]
        out[name] = _column(values)
    return out


def _column(values: List[str]) -> _np.ndarray:
    try:
        if values and all(v != "" and float(v).is_integer() and "." not in v and "e" not in v.lower() for v in values):
            return _np.array([int(v) for v in values], dtype=_np.int64)
        return _np.array([float(v) if v != "" else _np.nan for v in values], dtype=_np.float64)
    except ValueError:
        return _np.array(values, dtype=str)


def _progress(progress: Progress, label: str) -> Optional[Callable[[int, int], Any]]:
    """A progress callback: the user's, a tqdm bar (``True`` with tqdm installed), or a line
    on stderr (``True`` without tqdm)."""
    if progress is None or progress is False:
        return None
    if callable(progress):
        return progress
    try:
        from tqdm.auto import tqdm
    except ImportError:
        import sys

        def line(done: int, total: int) -> None:
            sys.stderr.write(f"\r{label}: {done}/{total} trials")
            if done >= total:
                sys.stderr.write("\n")

        return line
    bar: Any = None

    def update(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, desc=label, unit="trial")
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    return update


def _check_progress(progress: Any) -> None:
    if not (progress is None or isinstance(progress, bool) or callable(progress)):
        raise InvalidTypeError(
            f"invalid parameter `progress` = {progress!r}: None, True, False or a callable progress(done, total)"
        )


def _source(experiment: Experiment) -> Tuple[str, str]:
    """(TOML text, origin) of an experiment given as a path, TOML text or a dict."""
    if isinstance(experiment, Mapping):
        try:
            text = _json.dumps(experiment, default=_isac._plain, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise InvalidParameterError(f"the experiment dict cannot be parameters: {e}") from None
        return _isac.toml_from_json(text), "the experiment dict"
    # TOML text has a key = value (or several lines); a path has neither
    if isinstance(experiment, _os.PathLike) or (
        isinstance(experiment, str) and "\n" not in experiment and "=" not in experiment
    ):
        path = _os.fspath(experiment)
        try:
            with open(path, encoding="utf-8") as f:
                return f.read(), path
        except OSError as e:
            raise InvalidParameterError(f"reading {path}: {e}") from e
    if isinstance(experiment, str):
        return experiment, "the experiment text"
    raise InvalidParameterError("experiment: give a path, TOML text or a dict")


def _warn(warnings: List[str]) -> None:
    """The run's warnings (questionable settings), as ``isac reproduce`` prints them."""
    import warnings as _warnings

    for w in warnings:
        _warnings.warn(w, stacklevel=3)


def _out(out: Optional[Union[str, "_os.PathLike[str]"]]) -> Optional[str]:
    return None if out is None else _os.fspath(out)


def run(
    experiment: Experiment,
    *,
    trials: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    shard: Optional[Tuple[int, int]] = None,
    progress: Progress = None,
    out: Optional[Union[str, "_os.PathLike[str]"]] = None,
) -> RunResult:
    """Runs an experiment: a path to an experiment file, its TOML text, or a dict with the same
    schema (``{"experiment": {"name": ...}, "scenario": {...}, "method": [...], "sweep": [...]}``).

    ``trials`` (per point) and ``seed`` default to the experiment's; ``threads`` to all cores
    (results do not depend on it); ``shard=(i, n)`` computes only shard i of n of the trials
    (:meth:`RunResult.write_part` writes it for :func:`merge`). With ``out`` (a directory) the
    outputs are written there as ``isac run --out`` writes them. The trials run without the GIL;
    Ctrl-C cancels the run (``KeyboardInterrupt``). ``progress`` is a callable
    ``progress(done, total)`` (called on this thread), or ``True`` for a tqdm bar."""
    # the counts are checked by the extension (any integral number, not a bool; errors name them)
    _check_progress(progress)
    source, origin = _source(experiment)
    cb = _progress(progress, "isac")
    runs, _report, _written, warnings = _isac.run_source(
        source, origin, trials=trials, seed=seed, threads=threads, shard=shard, progress=cb, out=_out(out)
    )
    _warn(warnings)
    return RunResult(runs[0])


class Reproduction:
    """What ``reproduce`` made: every experiment of the target (:attr:`runs`, a
    :class:`RunResult` each), ``report.md`` as text (:attr:`report`) and the files written
    (:attr:`written`, with ``out``). ``r["fig4"]`` is the run of one experiment; a target of
    one experiment also answers :class:`RunResult`'s methods itself (``r.csv("fig3")``)."""

    def __init__(self, target: str, runs: List[RunResult], report: Optional[str], written: List[str]) -> None:
        self.target = target
        self.runs = runs
        self.report = report
        self.written = written

    def __getitem__(self, name: str) -> RunResult:
        for r in self.runs:
            if r.name == name:
                return r
        raise KeyError(f"{name}: the experiments of `{self.target}` are {[r.name for r in self.runs]}")

    def __getattr__(self, attr: str) -> Any:
        runs = self.__dict__.get("runs", [])
        if len(runs) == 1 and not attr.startswith("_"):
            return getattr(runs[0], attr)
        raise AttributeError(
            f"Reproduction of `{self.__dict__.get('target')}` has no attribute `{attr}` "
            f"(its experiments: {[r.name for r in runs]}; use r[name].{attr})"
        )

    def __repr__(self) -> str:
        return f"Reproduction({self.target!r}, runs={[r.name for r in self.runs]})"


def reproduce(
    target: str,
    *,
    trials: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    shard: Optional[Tuple[int, int]] = None,
    progress: Progress = None,
    out: Optional[Union[str, "_os.PathLike[str]"]] = None,
) -> Reproduction:
    """Runs a ``reproduce`` target (:func:`targets`: ``fig3``, ``fig4a``, ``fig4b``, ``fig5a``,
    ``fig5b``, ``all``, ``beyond``) with the shipped experiment files, exactly as
    ``isac reproduce`` does: the same tables and ``report.md`` (:attr:`Reproduction.report`),
    written into ``out`` when given. ``result.csv(target)`` is then ``<target>.csv``.
    ``shard=(i, n)`` computes shard i of n of every experiment's trials (as ``isac reproduce
    --shard``): :meth:`RunResult.write_part` of each run, then :func:`merge` (or
    :mod:`isac.dask`, which does both across a cluster)."""
    _check_progress(progress)
    cb = _progress(progress, target)
    runs, report, written, warnings = _isac.reproduce(
        target, trials=trials, seed=seed, threads=threads, shard=shard, progress=cb, out=_out(out)
    )
    _warn(warnings)
    return Reproduction(target, [RunResult(r) for r in runs], report, [_os.fspath(w) for w in written])


def merge(
    paths: Sequence[Union[str, "_os.PathLike[str]"]], *, out: Optional[Union[str, "_os.PathLike[str]"]] = None
) -> List[RunResult]:
    """Verifies (format version, length, SHA-256, header against payload) and merges the part
    files of sharded runs: one result per experiment, equal to the unsharded run's (its outputs
    written into ``out`` when given, as ``isac merge`` writes them)."""
    runs, _report, _written, _warnings = _isac.merge([_os.fspath(p) for p in paths], out=_out(out))
    return [RunResult(r) for r in runs]


def config(name: str) -> str:
    """The text of a shipped experiment file (:func:`configs`)."""
    return _isac.config(name)


def configs() -> List[str]:
    """The names of the shipped experiment files (``configs/*.toml``)."""
    return list(_isac.configs())


def targets() -> List[str]:
    """The ``reproduce`` targets, the same list as ``isac reproduce --help``."""
    return [name for name, _about, _jobs in _isac.targets()]


__all__ = [
    "EdgeServer",
    "Epoch",
    "IncompatibleError",
    "InternalError",
    "InvalidParameterError",
    "InvalidReportError",
    "InvalidTypeError",
    "IsacError",
    "NumericalError",
    "Plan",
    "Report",
    "Reproduction",
    "RunResult",
    "Sensor",
    "Session",
    "Step",
    "Tracker",
    "World",
    "config",
    "configs",
    "merge",
    "reproduce",
    "run",
    "targets",
]
