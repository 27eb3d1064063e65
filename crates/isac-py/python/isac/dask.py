"""A study across a Dask cluster, merged into the unsharded run's bytes.

One task per shard of the trials (``isac run --shard I/N``), each returning its part file;
the parts are verified and merged as ``isac merge`` merges them, so the result is what
:func:`isac.run` (or :func:`isac.reproduce`) returns for the unsharded run, bit for bit::

    from distributed import Client
    import isac.dask

    client = Client()                        # or Client(SLURMCluster(...)), Client(KubeCluster(...))
    fig4 = isac.dask.run("configs/fig4.toml", client=client, shards=32)
    print(fig4.table["error_p90_m"])

:func:`submit` returns the futures (one per shard: ``distributed.progress(job.futures)`` shows
Dask's own progress) and merges on :meth:`ShardedRun.result`. A shard lost with its worker is
recomputed by Dask (``distributed.scheduler.allowed-failures``), one whose task failed is
retried (``retries``); the recomputed shard has the same bits, since a shard's trials depend
only on the seed and their indices. Parts from another isac version or configuration (a
worker with another installation) are refused at the merge with the message ``isac merge``
gives. Needs ``distributed`` (``pip install 'isac[dask]'``); docs/cluster.md.
"""

from __future__ import annotations

import os as _os
import tempfile as _tempfile
import uuid as _uuid
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Tuple, Union

try:
    import distributed as _distributed
except ImportError as _e:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "isac.dask needs Dask's `distributed`: pip install 'isac[dask]' (or pip install distributed)"
    ) from _e

from . import (
    Experiment,
    IsacError,
    Reproduction,
    RunResult,
    _errors,
    _isac,
    _out,
    _source,
    _warn,
)

__all__ = ["Part", "ShardedRun", "reproduce", "run", "submit", "submit_reproduce"]

Path = Union[str, "_os.PathLike[str]"]
ShardProgress = Union[None, bool, Callable[[int, int], Any]]


class Part(NamedTuple):
    """One experiment's part file of one shard, as a task returns it."""

    #: The file name ``isac run --shard I/N`` gives it (``fig3.part-0-of-4``).
    file: str
    #: The part file's bytes (header, results, checksummed end marker).
    data: bytes
    #: The SHA-256 of its content, as its end marker records it (hex).
    sha256: str
    #: The isac version of the worker that computed it.
    isac: str


class _Failure(NamedTuple):
    """A shard that failed with an isac error (bad input, a numerical outcome): returned, not
    raised, so that Dask does not retry what would fail again the same way."""

    kind: str
    message: str


def _compute_shard(
    kind: str,
    what: str,
    origin: str,
    trials: Optional[int],
    seed: Optional[int],
    threads: Optional[int],
    shard: Tuple[int, int],
) -> Union[List[Part], _Failure]:
    """The task: shard ``shard`` of an experiment's text (``kind = "run"``) or of a
    ``reproduce`` target, its part files as bytes."""
    try:
        if kind == "run":
            runs, _report, _written, _warnings = _isac.run_source(
                what, origin, trials=trials, seed=seed, threads=threads, shard=shard
            )
        else:
            runs, _report, _written, _warnings = _isac.reproduce(
                what, trials=trials, seed=seed, threads=threads, shard=shard
            )
    except IsacError as e:
        return _Failure(type(e).__name__, str(e))
    parts = []
    with _tempfile.TemporaryDirectory(prefix="isac-shard-") as d:
        for r in runs:
            name = f"{r.name}.part-{shard[0]}-of-{shard[1]}"
            path = _os.path.join(d, name)
            sha256 = r.write_part(path)
            with open(path, "rb") as f:
                parts.append(Part(name, f.read(), sha256, _isac.__version__))
    return parts


class ShardedRun:
    """A study submitted to a Dask cluster: :attr:`futures` (one per shard, in shard order),
    merged by :meth:`result`."""

    def __init__(self, kind: str, name: str, futures: List[Any], shards: int, call: str) -> None:
        #: the call report.md and the sidecars name
        self.call = call
        self.kind = kind
        self.name = name
        self.futures = futures
        self.shards = shards

    def __repr__(self) -> str:
        done = sum(f.done() for f in self.futures)
        return f"ShardedRun({self.name!r}, shards={self.shards}, done={done})"

    def parts(self, *, progress: ShardProgress = None, timeout: Optional[float] = None) -> List[Part]:
        """Waits for every shard and returns their part files (shard by shard, in shard
        order); an isac error of a shard is raised here, as :func:`isac.run` raises it."""
        cb = _shard_progress(progress, self.name)
        results: Dict[int, Union[List[Part], _Failure]] = {}
        index = {f.key: i for i, f in enumerate(self.futures)}
        done = 0
        as_completed: Any = _distributed.as_completed  # untyped in distributed
        for fut in as_completed(self.futures, timeout=timeout):
            results[index[fut.key]] = fut.result()
            done += 1
            if cb is not None:
                cb(done, self.shards)
        out: List[Part] = []
        for i in range(self.shards):
            r = results[i]
            if isinstance(r, _Failure):
                cls = getattr(_errors, r.kind, IsacError)
                raise cls(f"shard {i} of {self.shards}: {r.message}")
            out.extend(r)
        return out

    def result(
        self,
        *,
        out: Optional[Path] = None,
        parts_dir: Optional[Path] = None,
        progress: ShardProgress = None,
        timeout: Optional[float] = None,
    ) -> Any:
        """Waits for every shard, verifies and merges the parts (as :func:`isac.merge`): a
        :class:`~isac.RunResult` for :func:`submit`, a :class:`~isac.Reproduction` (with
        ``report.md``) for :func:`submit_reproduce`. With ``parts_dir`` the part files are kept
        there under the names ``isac run --shard`` gives them (else in a temporary directory,
        removed after the merge); with ``out`` the merged outputs are written there as
        ``isac merge --out`` writes them."""
        parts = self.parts(progress=progress, timeout=timeout)
        if parts_dir is not None:
            d = _os.fspath(parts_dir)
            _os.makedirs(d, exist_ok=True)
            return self._merge(parts, d, out)
        with _tempfile.TemporaryDirectory(prefix="isac-parts-") as d:
            return self._merge(parts, d, out)

    def _merge(self, parts: List[Part], directory: str, out: Optional[Path]) -> Any:
        paths = []
        for p in parts:
            path = _os.path.join(directory, p.file)
            tmp = f"{path}.tmp{_os.getpid()}"
            with open(tmp, "wb") as f:
                f.write(p.data)
            _os.replace(tmp, path)
            paths.append(path)
        runs, report, written, _warnings = _isac.merge(paths, out=_out(out), command=self.call)
        results = [RunResult(r) for r in runs]
        if self.kind == "run":
            return results[0]
        return Reproduction(self.name, results, report, [_os.fspath(w) for w in written])


def _shard_progress(progress: ShardProgress, label: str) -> Optional[Callable[[int, int], Any]]:
    if progress is None or progress is False:
        return None
    if callable(progress):
        return progress
    if progress is not True:
        raise _errors.InvalidTypeError(
            f"invalid parameter `progress` = {progress!r}: None, True, False or a callable progress(done, total)"
        )
    import sys

    def line(done: int, total: int) -> None:
        sys.stderr.write(f"\r{label}: {done}/{total} shards")
        if done >= total:
            sys.stderr.write("\n")

    return line


def _client(client: Any) -> Any:
    if client is None:
        try:
            return _distributed.get_client()
        except ValueError:
            raise _errors.InvalidParameterError(
                "invalid parameter `client`: no Dask client given and none running "
                "(distributed.Client(...) first, or pass client=...)"
            ) from None
    if not isinstance(client, _distributed.Client):
        raise _errors.InvalidTypeError(f"invalid parameter `client` = {client!r}: a distributed.Client")
    return client


def _shards(client: Any, shards: Optional[int]) -> int:
    if shards is None:
        # one shard per worker thread, as Dask would run them at once
        n = sum(w.get("nthreads", 1) for w in client.scheduler_info().get("workers", {}).values())
        return max(int(n), 1)
    if isinstance(shards, bool) or not isinstance(shards, int):
        raise _errors.InvalidTypeError(f"invalid parameter `shards` = {shards!r}: a positive integer")
    if shards < 1:
        raise _errors.InvalidParameterError(f"invalid parameter `shards` = {shards}: at least one shard is needed")
    return shards


def _submit(
    kind: str,
    what: str,
    origin: str,
    *,
    client: Any,
    shards: Optional[int],
    trials: Optional[int],
    seed: Optional[int],
    threads: Optional[int],
    retries: int,
    resources: Optional[Dict[str, float]],
) -> ShardedRun:
    c = _client(client)
    n = _shards(c, shards)
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise _errors.InvalidParameterError(f"invalid parameter `retries` = {retries!r}: a count >= 0")
    # bad input fails here, before anything reaches the cluster, with the message of isac.run
    names, warnings = _isac.check_shards(kind, what, origin, trials=trials, seed=seed, threads=threads, shards=n)
    _warn(warnings)
    name = names[0] if kind == "run" else what
    # a key of its own per submission (a dashboard shows the experiment and the shard): a
    # resubmission computes again rather than reuse what an earlier worker returned
    token = _uuid.uuid4().hex[:12]
    futures = [
        c.submit(
            _compute_shard,
            kind,
            what,
            origin,
            trials,
            seed,
            threads,
            (i, n),
            key=f"isac-{name}-shard-{i}-of-{n}-{token}",
            retries=retries,
            resources=resources,
        )
        for i in range(n)
    ]
    call = f'isac.dask.{kind}("{name}", shards={n})'
    return ShardedRun(kind, name, futures, n, call)


def submit(
    experiment: Experiment,
    *,
    client: Any = None,
    shards: Optional[int] = None,
    trials: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = 1,
    retries: int = 2,
    resources: Optional[Dict[str, float]] = None,
) -> ShardedRun:
    """Submits an experiment (a path, its TOML text or a dict, as :func:`isac.run` takes it)
    to a Dask cluster as ``shards`` tasks (default: one per worker thread), each computing one
    slice of every point's trials with ``threads`` threads (default 1: Dask gives each task
    one of a worker's threads; results do not depend on it). The experiment's text travels
    with the tasks, so workers need isac, not the file. ``retries`` is Dask's, for a task that
    fails (a worker lost with its task is recomputed anyway); ``resources`` are Dask's worker
    resources each task needs (e.g. ``{"cpus": 8}`` with ``threads=8`` on workers started with
    ``--resources cpus=8``, so that a worker runs one such task at a time)."""
    source, origin = _source(experiment)
    return _submit(
        "run", source, origin, client=client, shards=shards, trials=trials, seed=seed, threads=threads, retries=retries,
        resources=resources,
    )


def submit_reproduce(
    target: str,
    *,
    client: Any = None,
    shards: Optional[int] = None,
    trials: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = 1,
    retries: int = 2,
    resources: Optional[Dict[str, float]] = None,
) -> ShardedRun:
    """:func:`submit` for a ``reproduce`` target (:func:`isac.targets`): each task computes
    its shard of every experiment of the target; the merge gives ``report.md``."""
    return _submit(
        "reproduce", target, target, client=client, shards=shards, trials=trials, seed=seed, threads=threads,
        retries=retries, resources=resources,
    )


def run(
    experiment: Experiment,
    *,
    client: Any = None,
    shards: Optional[int] = None,
    trials: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = 1,
    retries: int = 2,
    resources: Optional[Dict[str, float]] = None,
    progress: ShardProgress = None,
    out: Optional[Path] = None,
    parts_dir: Optional[Path] = None,
) -> RunResult:
    """:func:`isac.run` across a Dask cluster: :func:`submit`, then
    :meth:`ShardedRun.result`. Returns what ``isac.run(experiment, trials=..., seed=...)``
    returns, bit for bit (its tables; the provenance lists the merged parts)."""
    job = submit(
        experiment, client=client, shards=shards, trials=trials, seed=seed, threads=threads, retries=retries,
        resources=resources,
    )
    result: RunResult = job.result(out=out, parts_dir=parts_dir, progress=progress)
    return result


def reproduce(
    target: str,
    *,
    client: Any = None,
    shards: Optional[int] = None,
    trials: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = 1,
    retries: int = 2,
    resources: Optional[Dict[str, float]] = None,
    progress: ShardProgress = None,
    out: Optional[Path] = None,
    parts_dir: Optional[Path] = None,
) -> Reproduction:
    """:func:`isac.reproduce` across a Dask cluster: the target's tables and ``report.md``
    (:attr:`~isac.Reproduction.report`, written into ``out`` when given)."""
    job = submit_reproduce(
        target, client=client, shards=shards, trials=trials, seed=seed, threads=threads, retries=retries,
        resources=resources,
    )
    result: Reproduction = job.result(out=out, parts_dir=parts_dir, progress=progress)
    return result
