"""Type stubs of the extension module `isac._isac` (the Rust side of the package)."""

from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ScenarioLike = Union[None, str, Dict[str, Any]]
ReportLike = Union["Report", Dict[str, Any]]
# a point: (x, y) in m, or any length-2 array-like of numbers (a list, a numpy array)
PointLike = Union[Tuple[float, float], Sequence[float], npt.NDArray[Any]]
# points: an (N, 2) array-like (an array of any numeric dtype, a list of pairs, a DataFrame)
PointsLike = Union[npt.ArrayLike, Sequence[PointLike]]
Count = Union[int, np.integer[Any]]
Real = Union[float, int, np.floating[Any], np.integer[Any]]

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
    shard: Optional[Tuple[int, int]] = None,
    progress: Optional[Callable[[int, int], Any]] = None,
    out: Optional[str] = None,
) -> Outcome: ...
def targets() -> List[Tuple[str, str, List[Tuple[str, Optional[str]]]]]: ...
def config(name: str) -> str: ...
def configs() -> List[str]: ...
def merge(paths: List[str], *, out: Optional[str] = None, command: Optional[str] = None) -> Outcome: ...
def check_shards(
    kind: str,
    what: str,
    origin: str,
    *,
    trials: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    shards: int,
) -> Tuple[List[str], List[str]]: ...
def toml_from_json(json: str) -> str: ...
def _plain(obj: Any) -> Any: ...
def _panic_for_tests() -> None: ...

class Report:
    """One subnetwork's measurement: the RSS range d̂ of eq. (5) (m) from `samples` = M·R_n
    samples; from ToA or hybrid ranging, the ToA range c·τ̂/2 (m) of pilots of RMS
    bandwidth `rms_bandwidth_hz`; with angles (`"rss_aoa"`, `"toa_aoa"`), the bearing (rad),
    a linear array's mirror candidate, the array's angular information G(φ̂) (rad⁻²) and
    whether the estimate lies near its endfire (the bearings turned by π are candidates too);
    `variance_m2`, the variance of the range (m²) when the reporter knows it, which then
    replaces the edge server's model of it; with `sensing.echo_features`, the echo's
    `first_path_ratio` (the first path's share of its energy, in [0, 1]) and
    `delay_spread_s` (s), given as a pair, and `multipath_variance_m2`, the variance the
    multipath near the first path adds to the range (m², what `estimator.toa_variance =
    "multipath"` adds; absent: 0); with `sensing.doppler`, the range rate
    `range_rate_mps` (m/s, positive receding) and its variance `range_rate_var_m2s2`, a pair."""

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
    first_path_ratio: Optional[float]
    delay_spread_s: Optional[float]
    multipath_variance_m2: Optional[float]
    range_rate_mps: Optional[float]
    range_rate_var_m2s2: Optional[float]
    def __init__(
        self,
        ap: Count,
        range_m: Real,
        samples: Optional[Count] = None,
        *,
        floored: bool = False,
        toa_range_m: Optional[Real] = None,
        rms_bandwidth_hz: Optional[Real] = None,
        bearing_rad: Optional[Real] = None,
        mirror_rad: Optional[Real] = None,
        angular_information: Optional[Real] = None,
        endfire_alias: bool = False,
        variance_m2: Optional[Real] = None,
        first_path_ratio: Optional[Real] = None,
        delay_spread_s: Optional[Real] = None,
        multipath_variance_m2: Optional[Real] = None,
        range_rate_mps: Optional[Real] = None,
        range_rate_var_m2s2: Optional[Real] = None,
    ) -> None: ...

class Plan:
    """Which subnetworks sense next (S^(j), ascending) with ρ/K RBs of pilots each."""

    subset: List[int]
    rbs_per_ap: int
    def __init__(self, subset: Union[Sequence[Count], npt.NDArray[np.integer[Any]]], rbs_per_ap: Count) -> None: ...

class Step:
    """One sensing occasion of a session: the subset that sensed, the WLS estimate (m), the
    method's fused estimate (m), the WLS cost, the Gauss-Newton stop reason, the iteration and
    the iteration of convergence (Algorithm 1), if any; with angles, whether the estimate is
    ambiguous (another solution fits as well and nothing resolved it); whether the estimate
    lies on the boundary of the edge server's feasible region (`EdgeServer.region`); the APs whose
    ranges the handling of blocked links (`estimator.nlos`) excluded or found beyond c."""

    subset: List[int]
    estimate: Tuple[float, float]
    fused: Tuple[float, float]
    cost: float
    stop: str
    iteration: int
    converged_at: Optional[int]
    ambiguous: bool
    on_boundary: bool
    excluded: List[int]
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
        on_boundary: bool = False,
        excluded: Optional[List[int]] = None,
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
    def steps(self) -> List[Step]: ...

class Epoch:
    """One epoch of a track: the tracker's estimate at its last occasion and what it sensed."""

    @property
    def time_s(self) -> float: ...
    @property
    def estimate(self) -> Tuple[float, float]: ...
    @property
    def covariance(self) -> Optional[List[List[float]]]: ...
    @property
    def iterations(self) -> int: ...
    @property
    def subsets(self) -> List[List[int]]: ...
    @property
    def nis(self) -> Optional[float]: ...
    @property
    def gated(self) -> int: ...
    @property
    def restarts(self) -> int: ...

class Tracker:
    """A track at the edge server fed epoch by epoch (`EdgeServer.tracker`): each epoch is a
    run of Algorithm 1 started from the tracker's prediction."""

    def begin_epoch(self, time_s: Optional[Real] = None) -> None: ...
    @property
    def plan(self) -> Optional[Plan]: ...
    @property
    def occasion_time(self) -> float: ...
    def submit(self, reports: Sequence[ReportLike], time_s: Optional[Real] = None) -> Step: ...
    def end_epoch(self) -> Epoch: ...
    @property
    def steps(self) -> List[Step]: ...
    @property
    def epochs(self) -> int: ...
    @property
    def state(self) -> Optional[Tuple[float, float, float, float]]: ...

class EdgeServer:
    """The edge server: subset selection (P1.1) and WLS fusion (P2) over the reports of APs at
    known positions `aps` ((N, 2), m), with a scenario's parameters (the paper's by default);
    with angles, `axes` are the axes ψ_n of the APs' arrays (rad; default: all along x);
    `region` = (x_min, x_max, y_min, y_max), m, the feasible region of the target (default:
    the scenario's deployment area when it sets one, else the APs' bounding box widened by its
    diagonal)."""

    def __init__(
        self,
        aps: PointsLike,
        k: Optional[Count] = None,
        *,
        scenario: ScenarioLike = None,
        axes: Optional[Union[Sequence[Real], npt.NDArray[Any]]] = None,
        region: Optional[Sequence[Real]] = None,
    ) -> None: ...
    @property
    def region(self) -> Tuple[float, float, float, float]: ...
    @property
    def region_source(self) -> str: ...
    @property
    def aps(self) -> npt.NDArray[np.float64]: ...
    @property
    def k(self) -> int: ...
    @property
    def scenario_json(self) -> str: ...
    def select(self, estimate: PointLike, rbs_per_ap: Optional[Count] = None) -> Tuple[List[int], float]: ...
    def select_batch(
        self, estimates: PointsLike, rbs_per_ap: Optional[Count] = None
    ) -> Tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]: ...
    def localize(
        self,
        reports: Sequence[ReportLike],
        previous: Optional[PointLike] = None,
        k: Optional[Count] = None,
        *,
        region: Optional[Sequence[Real]] = None,
        fit_false_alarm: Optional[Real] = None,
    ) -> Dict[str, Any]: ...
    def session(
        self,
        method: str = "proposed",
        *,
        seed: Optional[Count] = None,
        trial: Optional[Count] = None,
        stream: Optional[Count] = None,
        j_max: Optional[Count] = None,
        rbs_per_ap: Optional[Count] = None,
    ) -> Session: ...
    def tracker(
        self,
        method: str = "proposed",
        *,
        seed: Optional[Count] = None,
        trial: Optional[Count] = None,
        stream: Optional[Count] = None,
        j_max: Optional[Count] = None,
        rbs_per_ap: Optional[Count] = None,
    ) -> Tracker: ...

class World:
    """The simulated world of trial `trial` of `seed`: the deployment and the sensing of a
    scenario (the paper's by default); it knows the true target."""

    def __init__(
        self,
        scenario: ScenarioLike = None,
        *,
        seed: Optional[Count] = None,
        trial: Optional[Count] = None,
        stream: Optional[Count] = None,
    ) -> None: ...
    @property
    def aps(self) -> npt.NDArray[np.float64]: ...
    @property
    def target(self) -> Tuple[float, float]: ...
    @property
    def velocity(self) -> Tuple[float, float]: ...
    @property
    def time_s(self) -> float: ...
    def advance_to(self, time_s: Real) -> None: ...
    @property
    def axes(self) -> List[float]: ...
    def sense(self, plan: Plan) -> List[Report]: ...
    def echo(self, plan: Plan) -> Tuple[List[Report], List[npt.NDArray[np.complex128]]]:
        """`sense(plan)` with each report's echo as CSI, shape (M, n, L) (needs
        `sensing.sampler = "symbols"` or `sensing.doppler`; docs/csi.md)."""
        ...
    def edge_server(self) -> EdgeServer: ...

class Sensor:
    """The sensing receiver of every AP of a scenario (docs/csi.md): the report an AP sends
    from the CSI of its echo."""

    def __init__(self, scenario: ScenarioLike = None) -> None: ...
    def shape(self, rbs: Optional[Count] = None) -> Tuple[int, int, int]:
        """(M, n, L): antennas, pilot subcarriers and symbols of the CSI with `rbs` RBs."""
        ...
    def pilot_frequencies_hz(self, rbs: Optional[Count] = None) -> npt.NDArray[np.float64]: ...
    @property
    def noise_w(self) -> float: ...
    def report(
        self,
        csi: npt.ArrayLike,
        *,
        rbs: Optional[Count] = None,
        noise_w: Optional[Real] = None,
        ap: Optional[Count] = None,
        axis_rad: Optional[Real] = None,
    ) -> Report: ...
    def echo_from_paths(
        self,
        delay_s: npt.ArrayLike,
        gain: npt.ArrayLike,
        azimuth_rad: Optional[npt.ArrayLike] = None,
        *,
        rbs: Optional[Count] = None,
        axis_rad: Optional[Real] = None,
        doppler_hz: Optional[Real] = None,
        seed: Optional[Count] = None,
    ) -> npt.NDArray[np.complex128]: ...
