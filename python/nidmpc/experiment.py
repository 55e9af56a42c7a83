"""The experiment of the paper's Sec. V: static NID against PMPC on the ellipse, with metrics.

Three controllers start from the same pose and track ``r(t) = [a cos(omega t), b sin(omega t)]``
(paper eq. "reference": ``a = 0.4``, ``b = 0.2``, ``omega = 0.1``) in the in-process plant of
:mod:`nidmpc.sim`:

- ``static``: the NID with the one-time selection ``l* = sqrt((1-alpha)/alpha l_w v_bar / r_w)``
  (Sec. IV-C, Prop. 4), ``0.078`` m for the GRITSbot and ``alpha = 0.99``;
- ``pmpc_paper``: PMPC as the paper runs it: Alg. 1 (projected gradient descent with the fixed
  steps ``gamma1``, ``gamma2``) to termination at the start, then one step per tick;
- ``pmpc_converged``: PMPC solved to convergence every tick with the faster projected BFGS.

Every controller maps the single-integrator law ``u_si = r - x_si + rdot`` (the corrected form of
Sec. V) to ``(v, w) = R_l(theta)^-1 u_si`` with its current ``l``. The PMPC solver is nidmpc's
compiled one (``nidmpc.Solver``); it is imported lazily, so the simulator and the static controller
run without it.
"""

from __future__ import annotations

import csv
import importlib
import json
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from nidmpc.sim import DifferentialDriveSim, PlantProfile, ProfileLike, Saturation, SimSettings

FloatArray = NDArray[np.float64]
ProgressCallback = Callable[[str, int, int], None]
"""Called as ``progress(run_name, ticks_done, ticks_total)``."""

__all__ = [
    "CONTROLLERS",
    "Decision",
    "EllipseTrack",
    "ExperimentSettings",
    "PmpcController",
    "RunRecord",
    "StaticController",
    "compute_metrics",
    "format_metrics_markdown",
    "make_controller",
    "nid_control",
    "optimal_static_l",
    "profile_by_name",
    "run_controller",
    "run_experiment",
    "run_sweep",
    "save_metrics",
    "save_runs",
    "sharp_mask",
]

CONTROLLERS = ("static", "pmpc_paper", "pmpc_converged")
"""Names of the three controllers of the experiment, in the order they run."""

PROFILES: dict[str, Callable[[], PlantProfile]] = {
    "gritsbot": PlantProfile.gritsbot,
    "gritsbot_x": PlantProfile.gritsbot_x,
}


def profile_by_name(name: str) -> PlantProfile:
    """The preset robot called ``name`` (``gritsbot`` or ``gritsbot_x``)."""
    try:
        return PROFILES[name]()
    except KeyError:
        raise ValueError(f"profile = {name!r}: expected one of {sorted(PROFILES)}") from None


def _core() -> Any:
    """The compiled part of nidmpc (``nidmpc`` re-exports it), imported on first use."""
    return importlib.import_module("nidmpc")


@dataclass(frozen=True)
class EllipseTrack:
    """The reference ``r(t) = [a cos(omega t), b sin(omega t)]`` (m) of Sec. V."""

    a: float = 0.4
    b: float = 0.2
    omega: float = 0.1

    def evaluate(self, t: float) -> tuple[FloatArray, FloatArray]:
        """``(r, rdot)`` at time ``t`` (s): position (m) and velocity (m/s), each shape (2,)."""
        phase = self.omega * t
        c, s = math.cos(phase), math.sin(phase)
        r = np.array([self.a * c, self.b * s], dtype=np.float64)
        rdot = np.array([-self.a * self.omega * s, self.b * self.omega * c], dtype=np.float64)
        return r, rdot

    def lap_time(self) -> float:
        """Duration of one lap (s): ``2 pi / omega``."""
        return 2.0 * math.pi / self.omega


def sharp_mask(t: ArrayLike, track: EllipseTrack) -> NDArray[np.bool_]:
    """True where the reference is on the sharp (left and right) sides of the ellipse.

    The reference phase ``omega t`` is within 45 degrees of 0 or pi, which is where the curvature
    of the ellipse is highest (``a > b``); the rest are the flat (top and bottom) parts.
    """
    phase = track.omega * np.asarray(t, dtype=np.float64)
    return np.abs(np.cos(phase)) > math.sqrt(0.5)


def optimal_static_l(alpha: float, profile: ProfileLike) -> float:
    """Prop. 4: ``l* = sqrt((1 - alpha)/alpha * l_w v_bar / r_w)`` (m)."""
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha = {alpha!r}: expected a value in (0, 1)")
    return math.sqrt(
        (1.0 - alpha) / alpha * profile.base_length * profile.max_speed / profile.wheel_radius
    )


def nid_control(
    pose: ArrayLike, ell: float, r: ArrayLike, rdot: ArrayLike
) -> tuple[float, float, FloatArray]:
    """Sec. V's controller: ``(v, w) = R_l(theta)^-1 (r - x_si + rdot)``.

    ``pose`` ``[x, y, theta]`` (m, m, rad), ``ell`` the NID parameter ``l`` (m), ``r`` (m) and
    ``rdot`` (m/s) shape (2,).
    Returns ``v`` (m/s), ``w`` (rad/s) and the NID point ``x_si`` (m), shape (2,).
    """
    x, y, theta = np.asarray(pose, dtype=np.float64)
    c, s = math.cos(theta), math.sin(theta)
    x_si = np.array([x + ell * c, y + ell * s], dtype=np.float64)
    u = np.asarray(r, dtype=np.float64) - x_si + np.asarray(rdot, dtype=np.float64)
    v = c * u[0] + s * u[1]
    w = (-s * u[0] + c * u[1]) / ell
    return float(v), float(w), x_si


@dataclass(frozen=True)
class ExperimentSettings:
    """Everything that defines a run of the experiment; defaults are the paper's Sec. V.

    Bounds: ``l`` in ``[l_lower, l_upper]`` = [0.01, 0.5] m and ``dt`` in ``[dt_lower, dt_upper]``
    = [0.05, 5] s. The paper's program only asks ``l > 0`` and ``dt >= 0``, but its fixed steps can
    leave that set, and ``w = .../l`` and ``C = 1/dt`` blow up at zero. The lower bounds are
    physical: 1 cm is a third of the GRITSbot's base and already asks ``|w_r - w_l|`` of up to
    ``l_w v_bar / (r_w l) = 60`` rad/s (Prop. 2), three times the wheel limit; 0.05 s is 1.5
    control periods, so a horizon below it cannot be acted on. The upper bounds are the arena
    scale: 0.5 m is more than the ellipse's minor semi-axis 0.2 m, a point that far ahead no longer
    says where the robot is, and 5 s is half a radian of the reference (omega = 0.1 rad/s).
    """

    profile: PlantProfile = field(default_factory=PlantProfile.gritsbot)
    track: EllipseTrack = field(default_factory=EllipseTrack)
    duration: float = 63.0
    start_pose: tuple[float, float, float] = (0.4, 0.0, math.pi / 2.0)
    alpha: float = 0.99
    beta: float = 0.01
    l_lower: float = 0.01
    l_upper: float = 0.5
    dt_lower: float = 0.05
    dt_upper: float = 5.0
    l0: float | None = None
    """First guess of ``l`` for Alg. 1 (m); ``None`` means the static ``l*``."""
    dt0: float = 1.0
    """First guess of ``dt`` for Alg. 1 (s)."""
    gamma_p: float = 0.001
    gamma_dt: float = 0.01
    tolerance: float = 1e-4
    """Alg. 1's ``epsilon`` on ``|dJ/dl| + |dJ/ddt|`` (projected on active bounds)."""
    initial_max_iterations: int = 200_000
    steps_per_tick: int = 1
    """Gradient steps per tick of ``pmpc_paper`` (the paper: one)."""
    converged_method: str = "projected_bfgs"
    converged_tolerance: float = 1e-6
    converged_max_iterations: int = 100
    backend: str = "rk4"
    rk4_steps: int = 50
    saturation: Saturation = Saturation.CLIPPED
    """Wheel saturation of the plant; the Robotarium clips each wheel, so the default does."""
    pose_noise_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    delay: float = 0.0
    seed: int = 0
    controllers: tuple[str, ...] = CONTROLLERS

    def __post_init__(self) -> None:
        if not (self.duration > 0.0 and math.isfinite(self.duration)):
            raise ValueError(f"duration = {self.duration!r}: expected a positive time (s)")
        if not 0.0 < self.l_lower < self.l_upper:
            raise ValueError(
                f"l bounds [{self.l_lower}, {self.l_upper}]: expected 0 < l_lower < l_upper (m)"
            )
        if not 0.0 < self.dt_lower < self.dt_upper:
            raise ValueError(
                f"dt bounds [{self.dt_lower}, {self.dt_upper}]: expected 0 < lower < upper (s)"
            )
        if not 0.0 < self.beta < 1.0:
            raise ValueError(f"beta = {self.beta!r}: expected a value in (0, 1)")
        for name in self.controllers:
            if name not in CONTROLLERS:
                raise ValueError(f"controller {name!r}: expected one of {list(CONTROLLERS)}")

    @property
    def ticks(self) -> int:
        """Number of control ticks: ``ceil(duration / period)``."""
        return math.ceil(self.duration / self.profile.period - 1e-9)

    @property
    def static_l(self) -> float:
        """The one-time selection ``l*`` (m) for ``alpha`` and the profile."""
        return optimal_static_l(self.alpha, self.profile)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dictionary of the settings."""
        data = asdict(self)
        data["saturation"] = self.saturation.value
        data["static_l"] = self.static_l
        data["ticks"] = self.ticks
        return data


@dataclass(frozen=True)
class Decision:
    """What a controller chose at one tick: the NID parameter ``ell`` = ``l`` (m), horizon ``dt``
    (s, NaN for static), solve wall time (s), solver iterations and sweeps, the status name."""

    ell: float
    dt: float
    solve_time: float
    iterations: int
    sweeps: int
    status: str


class Controller(Protocol):
    """Chooses ``l`` (and ``dt``) for the NID from the measured pose and the time."""

    name: str

    def decide(self, pose: FloatArray, t: float) -> Decision:
        """The decision for measured pose ``[x, y, theta]`` at time ``t`` (s)."""
        ...


class StaticController:
    """The NID with a fixed ``l`` (the one-time selection of Sec. IV-C)."""

    def __init__(self, ell: float, name: str = "static") -> None:
        if not (ell > 0.0 and math.isfinite(ell)):
            raise ValueError(f"l = {ell!r}: expected a positive length (m)")
        self.name = name
        self.ell = float(ell)

    def decide(self, pose: FloatArray, t: float) -> Decision:
        """Always ``l``; no horizon."""
        return Decision(self.ell, math.nan, 0.0, 0, 0, "static")


def _status_name(status: Any) -> str:
    text = str(status)
    return text.rsplit(".", 1)[-1]


class PmpcController:
    """PMPC through ``nidmpc.Solver``: solve to termination at the first tick, then warm-started
    online steps (``steps_per_tick`` of them) at every later tick."""

    def __init__(
        self,
        name: str,
        solver: Any,
        p0: float,
        dt0: float,
        steps_per_tick: int,
    ) -> None:
        self.name = name
        self.solver = solver
        self.p0 = float(p0)
        self.dt0 = float(dt0)
        self.steps_per_tick = int(steps_per_tick)
        self._started = False
        self.initial_result: Any = None

    def decide(self, pose: FloatArray, t: float) -> Decision:
        """Run the solver from ``pose`` at ``t`` and return its ``l`` and ``dt``."""
        start = time.perf_counter()
        if not self._started:
            result = self.solver.solve(pose, t, np.array([self.p0]), self.dt0)
            self._started = True
            self.initial_result = result
        else:
            result = self.solver.step(pose, t, max_iterations=self.steps_per_tick)
        elapsed = time.perf_counter() - start
        return Decision(
            float(np.asarray(result.p, dtype=np.float64).reshape(-1)[0]),
            float(result.dt),
            elapsed,
            int(result.iterations),
            int(result.sweeps),
            _status_name(result.status),
        )


def _solver_profile(profile: PlantProfile) -> Any:
    core = _core()
    return core.RobotProfile(
        wheel_radius=profile.wheel_radius,
        base_length=profile.base_length,
        max_speed=profile.max_speed,
        wheel_speed_limit=profile.wheel_speed_limit,
        period=profile.period,
    )


def make_solver(settings: ExperimentSettings, method: str, tolerance: float, max_iter: int) -> Any:
    """A ``nidmpc.Solver`` for the tracking problem of ``settings`` with the given method."""
    core = _core()
    track = settings.track
    problem = core.TrackingProblem(
        _solver_profile(settings.profile),
        beta=settings.beta,
        reference=core.EllipseReference(a=track.a, b=track.b, omega=track.omega),
    )
    solver_settings = core.SolverSettings(
        method=getattr(core.SolverMethod, method),
        gamma_p=settings.gamma_p,
        gamma_dt=settings.gamma_dt,
        tolerance=tolerance,
        max_iterations=max_iter,
        p_lower=[settings.l_lower],
        p_upper=[settings.l_upper],
        dt_lower=settings.dt_lower,
        dt_upper=settings.dt_upper,
    )
    return core.Solver(
        problem, solver_settings, backend=settings.backend, rk4_steps=settings.rk4_steps
    )


def make_controller(name: str, settings: ExperimentSettings) -> Controller:
    """The controller called ``name`` (one of :data:`CONTROLLERS`) configured by ``settings``."""
    l_star = settings.static_l
    if name == "static":
        return StaticController(l_star)
    p0 = l_star if settings.l0 is None else settings.l0
    p0 = min(max(p0, settings.l_lower), settings.l_upper)
    dt0 = min(max(settings.dt0, settings.dt_lower), settings.dt_upper)
    if name == "pmpc_paper":
        solver = make_solver(
            settings, "gradient_descent", settings.tolerance, settings.initial_max_iterations
        )
        return PmpcController(name, solver, p0, dt0, settings.steps_per_tick)
    if name == "pmpc_converged":
        solver = make_solver(
            settings,
            settings.converged_method,
            settings.converged_tolerance,
            settings.converged_max_iterations,
        )
        return PmpcController(name, solver, p0, dt0, settings.converged_max_iterations)
    raise ValueError(f"controller {name!r}: expected one of {list(CONTROLLERS)}")


COLUMNS = (
    "t",
    "x",
    "y",
    "theta",
    "x_meas",
    "y_meas",
    "theta_meas",
    "r_x",
    "r_y",
    "rdot_x",
    "rdot_y",
    "l",
    "dt",
    "xsi_x",
    "xsi_y",
    "v",
    "w",
    "wheel_left_cmd",
    "wheel_right_cmd",
    "wheel_left",
    "wheel_right",
    "saturated",
    "body_error",
    "nid_error",
    "solve_time",
    "iterations",
    "sweeps",
)
"""Per-tick columns of a run, in file order. ``x, y, theta`` is the true pose at the tick,
``*_meas`` what the controller saw; ``v, w`` and ``wheel_*_cmd`` are commanded (before
saturation), ``wheel_left, wheel_right`` applied by the plant; ``xsi`` is the NID point of the true
pose with that tick's ``l``; ``body_error = ||xbar - r||``, ``nid_error = ||x_si - r||`` (m);
``solve_time`` (s)."""


@dataclass
class RunRecord:
    """Every tick of one run: ``columns[name]`` is an array of length ``ticks`` for each name in
    :data:`COLUMNS`; ``status`` holds the solver status per tick."""

    name: str
    columns: dict[str, FloatArray]
    status: list[str]
    wheel_speed_limit: float
    static_l: float
    info: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> FloatArray:
        return self.columns[key]

    def __len__(self) -> int:
        return len(self.columns["t"])


def run_controller(
    controller: Controller,
    settings: ExperimentSettings,
    progress: ProgressCallback | None = None,
) -> RunRecord:
    """Run one controller in the plant for ``settings.ticks`` ticks and record every tick."""
    profile = settings.profile
    sim = DifferentialDriveSim(
        profile,
        settings.start_pose,
        SimSettings(
            saturation=settings.saturation,
            pose_noise_std=settings.pose_noise_std,
            delay=settings.delay,
            seed=settings.seed,
        ),
    )
    n = settings.ticks
    data = {name: np.full(n, np.nan) for name in COLUMNS}
    status: list[str] = []
    half_base = 0.5 * profile.base_length
    every = max(1, n // 100)
    for k in range(n):
        t = k * profile.period
        true_pose = sim.pose
        measured = sim.measure()
        r, rdot = settings.track.evaluate(t)
        decision = controller.decide(measured, t)
        v, w, _ = nid_control(measured, decision.ell, r, rdot)
        wheels = np.array(
            [(v - half_base * w) / profile.wheel_radius, (v + half_base * w) / profile.wheel_radius]
        )
        sample = sim.step(wheels)
        _, _, x_si = nid_control(true_pose, decision.ell, r, rdot)
        row = (
            t,
            *true_pose,
            *measured,
            *r,
            *rdot,
            decision.ell,
            decision.dt,
            *x_si,
            v,
            w,
            *sample.commanded,
            *sample.applied,
            float(sample.saturated),
            float(np.hypot(*(true_pose[:2] - r))),
            float(np.hypot(*(x_si - r))),
            decision.solve_time,
            float(decision.iterations),
            float(decision.sweeps),
        )
        for name, value in zip(COLUMNS, row):
            data[name][k] = value
        status.append(decision.status)
        if progress is not None and (k % every == 0 or k == n - 1):
            progress(controller.name, k + 1, n)
    record = RunRecord(controller.name, data, status, profile.wheel_speed_limit, settings.static_l)
    initial = getattr(controller, "initial_result", None)
    if initial is not None:
        record.info["initial_iterations"] = int(initial.iterations)
        record.info["initial_status"] = _status_name(initial.status)
        record.info["initial_l"] = float(np.asarray(initial.p).reshape(-1)[0])
        record.info["initial_dt"] = float(initial.dt)
    return record


def run_experiment(
    settings: ExperimentSettings, progress: ProgressCallback | None = None
) -> dict[str, RunRecord]:
    """Run every controller of ``settings.controllers`` from the same start; records by name."""
    return {
        name: run_controller(make_controller(name, settings), settings, progress)
        for name in settings.controllers
    }


METRICS: tuple[tuple[str, str], ...] = (
    ("body_error_mean", "mean ||xbar - r|| (m)"),
    ("body_error_max", "max ||xbar - r|| (m)"),
    ("body_error_mean_after_10s", "mean ||xbar - r|| after 10 s (m)"),
    ("nid_error_mean", "mean ||x_si - r|| (m)"),
    ("nid_error_max", "max ||x_si - r|| (m)"),
    ("w_rms", "RMS w (rad/s)"),
    ("w_peak", "peak |w| (rad/s)"),
    ("wheel_diff_peak", "peak |w_r - w_l| (rad/s)"),
    ("ticks_over_limit", "ticks over wheel limit"),
    ("l_mean", "mean l (m)"),
    ("l_flat_mean", "mean l, flat parts (m)"),
    ("l_sharp_mean", "mean l, sharp sides (m)"),
    ("l_at_upper_fraction", "ticks with l at upper bound"),
    ("dt_mean", "mean dt (s)"),
    ("dt_flat_mean", "mean dt, flat parts (s)"),
    ("dt_sharp_mean", "mean dt, sharp sides (s)"),
    ("solve_time_median_ms", "median solve time (ms)"),
    ("solve_time_max_ms", "max solve time (ms)"),
)
"""Metric keys and their labels, in table order. Commanded ``w`` and wheel speeds are used (what
the controller asks for); flat and sharp parts are split by :func:`sharp_mask`; the max solve
time includes the first tick's solve to termination."""


def compute_metrics(
    record: RunRecord,
    track: EllipseTrack | None = None,
    l_upper: float | None = None,
) -> dict[str, float]:
    """The metrics of :data:`METRICS` for one run (NaN where a metric does not apply)."""
    track = track if track is not None else EllipseTrack()
    t = record["t"]
    body = record["body_error"]
    nid = record["nid_error"]
    w = record["w"]
    wheels = np.stack([record["wheel_left_cmd"], record["wheel_right_cmd"]], axis=1)
    ell = record["l"]
    dt = record["dt"]
    sharp = sharp_mask(t, track)
    flat = ~sharp
    late = t >= 10.0

    def mean_where(values: FloatArray, mask: NDArray[np.bool_]) -> float:
        chosen = values[mask & np.isfinite(values)]
        return float(np.mean(chosen)) if chosen.size else math.nan

    solve_ms = record["solve_time"] * 1e3
    is_pmpc = bool(np.any(np.isfinite(dt)))
    upper = l_upper if l_upper is not None else float(np.nanmax(ell))
    return {
        "body_error_mean": float(np.mean(body)),
        "body_error_max": float(np.max(body)),
        "body_error_mean_after_10s": mean_where(body, late),
        "nid_error_mean": float(np.mean(nid)),
        "nid_error_max": float(np.max(nid)),
        "w_rms": float(np.sqrt(np.mean(w * w))),
        "w_peak": float(np.max(np.abs(w))),
        "wheel_diff_peak": float(np.max(np.abs(wheels[:, 1] - wheels[:, 0]))),
        "ticks_over_limit": float(
            np.count_nonzero(np.max(np.abs(wheels), axis=1) > record.wheel_speed_limit * (1 + 1e-9))
        ),
        "l_mean": float(np.mean(ell)),
        "l_flat_mean": mean_where(ell, flat),
        "l_sharp_mean": mean_where(ell, sharp),
        "l_at_upper_fraction": float(np.mean(ell >= upper * (1 - 1e-6))) if is_pmpc else math.nan,
        "dt_mean": mean_where(dt, np.ones_like(sharp)),
        "dt_flat_mean": mean_where(dt, flat),
        "dt_sharp_mean": mean_where(dt, sharp),
        "solve_time_median_ms": float(np.median(solve_ms)) if is_pmpc else math.nan,
        "solve_time_max_ms": float(np.max(solve_ms)) if is_pmpc else math.nan,
    }


def _format_value(key: str, value: float) -> str:
    if math.isnan(value):
        return "n/a"
    if key == "ticks_over_limit":
        return f"{int(value)}"
    if key == "l_at_upper_fraction":
        return f"{100 * value:.1f} %"
    if abs(value) >= 100:
        return f"{value:.1f}"
    return f"{value:.4g}"


def format_metrics_markdown(metrics: Mapping[str, Mapping[str, float]]) -> str:
    """A Markdown table: one row per metric, one column per run."""
    names = list(metrics)
    lines = [
        "| metric | " + " | ".join(names) + " |",
        "| --- | " + " | ".join("---:" for _ in names) + " |",
    ]
    for key, label in METRICS:
        cells = [_format_value(key, metrics[name][key]) for name in names]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def save_metrics(metrics: Mapping[str, Mapping[str, float]], folder: Path) -> tuple[Path, Path]:
    """Write ``metrics.md`` (table) and ``metrics.csv`` (one row per run) into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    markdown = folder / "metrics.md"
    markdown.write_text(format_metrics_markdown(metrics), encoding="utf-8")
    table = folder / "metrics.csv"
    with table.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["controller", *(key for key, _ in METRICS)])
        for name, values in metrics.items():
            writer.writerow([name, *(repr(values[key]) for key, _ in METRICS)])
    return markdown, table


def save_runs(records: Mapping[str, RunRecord], folder: Path) -> list[Path]:
    """Write every tick: ``ticks_<run>.csv`` per run and all runs in ``runs.npz``
    (arrays ``<run>/<column>``)."""
    folder.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    arrays: dict[str, NDArray[Any]] = {}
    for name, record in records.items():
        path = folder / f"ticks_{name}.csv"
        with path.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow([*COLUMNS, "status"])
            for k in range(len(record)):
                writer.writerow(
                    [repr(float(record.columns[c][k])) for c in COLUMNS] + [record.status[k]]
                )
        written.append(path)
        for column in COLUMNS:
            arrays[f"{name}/{column}"] = record.columns[column]
        arrays[f"{name}/status"] = np.array(record.status)
    npz = folder / "runs.npz"
    np.savez_compressed(npz, **arrays)  # type: ignore[arg-type]
    written.append(npz)
    return written


SWEEP_COLUMNS = (
    "beta",
    "l_upper",
    "l_mean",
    "l_flat_mean",
    "l_sharp_mean",
    "l_at_upper_fraction",
    "dt_flat_mean",
    "dt_sharp_mean",
    "body_error_mean_after_10s",
    "w_rms",
    "tradeoff",
)
"""Columns of the sweep table. ``tradeoff`` is 1 when the run shows the trade-off the paper
describes: ``l`` inside its bounds most of the time (at the upper bound on < 10 % of ticks),
at least 5 % larger on the sharp sides than on the flat parts, smaller than the static ``l*`` on
the flat parts, and ``dt`` at least 5 % shorter on the sharp sides (the margins keep a difference
of rounding, e.g. both horizons pinned at their upper bound, from counting)."""

TRADEOFF_MARGIN = 0.05
"""Relative difference the sweep asks of ``l`` and ``dt`` between sharp sides and flat parts."""


def _tradeoff(row: Mapping[str, float], static_l: float) -> bool:
    return bool(
        row["l_at_upper_fraction"] < 0.10
        and row["l_sharp_mean"] >= (1.0 + TRADEOFF_MARGIN) * row["l_flat_mean"]
        and row["l_flat_mean"] < static_l
        and row["dt_sharp_mean"] <= (1.0 - TRADEOFF_MARGIN) * row["dt_flat_mean"]
    )


def run_sweep(
    base: ExperimentSettings,
    betas: Sequence[float],
    l_uppers: Sequence[float],
    controller: str = "pmpc_converged",
    progress: ProgressCallback | None = None,
) -> list[dict[str, float]]:
    """Run ``controller`` for every ``(beta, l_upper)`` pair; one row of
    :data:`SWEEP_COLUMNS` per run."""
    rows: list[dict[str, float]] = []
    for l_upper in l_uppers:
        for beta in betas:
            settings = replace(base, beta=beta, l_upper=l_upper, controllers=(controller,))
            ctrl = make_controller(controller, settings)
            ctrl.name = f"beta={beta:g} l_upper={l_upper:g}"
            record = run_controller(ctrl, settings, progress)
            metrics = compute_metrics(record, settings.track, settings.l_upper)
            row = {key: metrics[key] for key in SWEEP_COLUMNS if key in metrics}
            row["beta"] = float(beta)
            row["l_upper"] = float(l_upper)
            row["tradeoff"] = float(_tradeoff(row, settings.static_l))
            rows.append(row)
    return rows


def format_sweep_markdown(rows: Iterable[Mapping[str, float]]) -> str:
    """The sweep as a Markdown table."""
    lines = [
        "| " + " | ".join(SWEEP_COLUMNS) + " |",
        "| " + " | ".join("---:" for _ in SWEEP_COLUMNS) + " |",
    ]
    for row in rows:
        cells = []
        for key in SWEEP_COLUMNS:
            value = row[key]
            if key == "tradeoff":
                cells.append("yes" if value else "no")
            else:
                cells.append(_format_value(key, value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def save_sweep(rows: Sequence[Mapping[str, float]], folder: Path) -> tuple[Path, Path]:
    """Write ``sweep.md`` and ``sweep.csv`` into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    markdown = folder / "sweep.md"
    markdown.write_text(format_sweep_markdown(rows), encoding="utf-8")
    table = folder / "sweep.csv"
    with table.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(SWEEP_COLUMNS)
        for row in rows:
            writer.writerow([repr(row[key]) for key in SWEEP_COLUMNS])
    return markdown, table


def save_settings(settings: ExperimentSettings, folder: Path) -> Path:
    """Write the settings of a run as ``settings.json``."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "settings.json"
    path.write_text(json.dumps(settings.to_json(), indent=2) + "\n", encoding="utf-8")
    return path
