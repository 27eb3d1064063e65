"""Type stubs of the extension module `isac._isac` (the Rust side of the package)."""

from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ScenarioLike = Union[None, str, Dict[str, Any]]
ReportLike = Union["Report", Dict[str, Any]]
PointLike = Tuple[float, float]

class Run:
    """The per-trial results of one experiment and how they were computed."""

    @property
    def name(self) -> str: ...
    @property
    def trials(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def shard(self) -> Optional[Tuple[int, int]]: ...
    @property
    def elapsed_s(self) -> float: ...
    @property
    def plot_names(self) -> List[str]: ...
    @property
    def selected_plots(self) -> Optional[List[str]]: ...
    @property
    def source(self) -> str: ...
    def csv(self, plot: Optional[str] = None) -> str: ...
    def sidecar(self, plot: Optional[str] = None) -> str: ...
    def write_part(self, path: str) -> str: ...

Outcome = Tuple[List[Run], Optional[str], List[str], List[str]]

def run_source(
    source: str,
    origin: str,
    *,
    trials: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    shard: Optional[Tuple[int, int]] = None,
    progress: Optional[Callable[[int, int], Any]] = None,
    out: Optional[str] = None,
) -> Outcome: ...
def reproduce(
    target: str,
    *,
    trials: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    progress: Optional[Callable[[int, int], Any]] = None,
    out: Optional[str] = None,
) -> Outcome: ...
def targets() -> List[Tuple[str, str, List[Tuple[str, Optional[str]]]]]: ...
def config(name: str) -> str: ...
def configs() -> List[str]: ...
def merge(paths: List[str], *, out: Optional[str] = None) -> Outcome: ...
def toml_from_json(json: str) -> str: ...
def _panic_for_tests() -> None: ...

class Report:
    """One subnetwork's measurement: the RSS range d̂ of eq. (5) (m) from `samples` = M·R_n
    samples; from ToA or hybrid ranging, the ToA range c·τ̂/2 (m) of pilots of RMS
    bandwidth `rms_bandwidth_hz`; with angles (`"rss_aoa"`, `"toa_aoa"`), the bearing (rad),
    a linear array's mirror candidate, the array's angular information G(φ̂) (rad⁻²) and
    whether the estimate lies near its endfire (the bearings turned by π are candidates too);
    `variance_m2`, the variance of the range (m²) when the reporter knows it, which then
    replaces the edge server's model of it."""

    ap: int
    range_m: float
    samples: int
    floored: bool
    toa_range_m: Optional[float]
    rms_bandwidth_hz: Optional[float]
    bearing_rad: Optional[float]
    mirror_rad: Optional[float]
    angular_information: Optional[float]
    endfire_alias: bool
    variance_m2: Optional[float]
    def __init__(
        self,
        ap: int,
        range_m: float,
        samples: int = 168,
        *,
        floored: bool = False,
        toa_range_m: Optional[float] = None,
        rms_bandwidth_hz: Optional[float] = None,
        bearing_rad: Optional[float] = None,
        mirror_rad: Optional[float] = None,
        angular_information: Optional[float] = None,
        endfire_alias: bool = False,
        variance_m2: Optional[float] = None,
    ) -> None: ...

class Plan:
    """Which subnetworks sense next (S^(j), ascending) with ρ/K RBs of pilots each."""

    subset: List[int]
    rbs_per_ap: int
    def __init__(self, subset: List[int], rbs_per_ap: int) -> None: ...

class Step:
    """One sensing occasion of a session: the subset that sensed, the WLS estimate (m), the
    method's fused estimate (m), the WLS cost, the Gauss-Newton stop reason, the iteration and
    the iteration of convergence (Algorithm 1), if any; with angles, whether the estimate is
    ambiguous (another solution fits as well and nothing resolved it)."""

    subset: List[int]
    estimate: Tuple[float, float]
    fused: Tuple[float, float]
    cost: float
    stop: str
    iteration: int
    converged_at: Optional[int]
    ambiguous: bool
    def __init__(
        self,
        subset: List[int],
        estimate: Tuple[float, float],
        fused: Tuple[float, float],
        cost: float,
        stop: str,
        iteration: int,
        converged_at: Optional[int] = None,
        ambiguous: bool = False,
    ) -> None: ...

class Session:
    """A run of Algorithm 1 (or a benchmark) driven one sensing occasion at a time."""

    @property
    def plan(self) -> Optional[Plan]: ...
    @property
    def done(self) -> bool: ...
    def submit(self, reports: Sequence[ReportLike]) -> Step: ...
    @property
    def estimate(self) -> Optional[Tuple[float, float]]: ...
    @property
    def iterations(self) -> int: ...
    @property
    def converged_at(self) -> Optional[int]: ...
    @property
    def steps(self) -> List[Tuple[List[int], Tuple[float, float], Tuple[float, float]]]: ...

class EdgeServer:
    """The edge server: subset selection (P1.1) and WLS fusion (P2) over the reports of APs at
    known positions `aps` ((N, 2), m), with a scenario's parameters (the paper's by default);
    with angles, `axes` are the axes ψ_n of the APs' arrays (rad; default: all along x)."""

    def __init__(
        self,
        aps: Union[npt.ArrayLike, Sequence[PointLike]],
        k: Optional[int] = None,
        *,
        scenario: ScenarioLike = None,
        axes: Optional[Sequence[float]] = None,
    ) -> None: ...
    @property
    def aps(self) -> npt.NDArray[np.float64]: ...
    @property
    def k(self) -> int: ...
    @property
    def scenario_json(self) -> str: ...
    def select(self, estimate: PointLike, rbs_per_ap: int = 1) -> Tuple[List[int], float]: ...
    def select_batch(
        self, estimates: npt.NDArray[np.float64], rbs_per_ap: int = 1
    ) -> Tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]: ...
    def localize(
        self,
        reports: Sequence[ReportLike],
        previous: Optional[PointLike] = None,
        k: Optional[int] = None,
        *,
        region: Optional[Tuple[float, float, float, float]] = None,
        fit_false_alarm: Optional[float] = None,
    ) -> Dict[str, Any]: ...
    def session(
        self,
        method: str = "proposed",
        *,
        seed: int = 1,
        trial: int = 0,
        stream: int = 0,
        j_max: Optional[int] = None,
        rbs_per_ap: int = 1,
    ) -> Session: ...

class World:
    """The simulated world of trial `trial` of `seed`: the deployment and the sensing of a
    scenario (the paper's by default); it knows the true target."""

    def __init__(self, scenario: ScenarioLike = None, *, seed: int = 1, trial: int = 0, stream: int = 0) -> None: ...
    @property
    def aps(self) -> npt.NDArray[np.float64]: ...
    @property
    def target(self) -> Tuple[float, float]: ...
    @property
    def axes(self) -> List[float]: ...
    def sense(self, plan: Plan) -> List[Report]: ...
    def edge_server(self) -> EdgeServer: ...
