"""The experiment of the paper's Sec. V: static NID against PMPC on the ellipse, with metrics.

Three robots start from the same pose on one simulated plant (:class:`nidmpc.plant.sim.SimPlant`)
and track ``r(t) = [a cos(omega t), b sin(omega t)]`` (paper eq. "reference": ``a = 0.4``,
``b = 0.2``, ``omega = 0.1``) through the loop (:func:`nidmpc.loop.run_simulated`), each with its
own :class:`nidmpc.control.tracking.ReferenceTracker`:

- ``static``: the NID with the one-time selection ``l* = sqrt((1-alpha)/alpha l_w v_bar / r_w)``
  (Sec. IV-C, Prop. 4), ``0.078`` m for the GRITSbot and ``alpha = 0.99``;
- ``pmpc_paper``: PMPC as the paper runs it: converged at the first tick (projected BFGS, then
  Alg. 1 to its termination from there: Alg. 1's optimum in far fewer sweeps), then one step of
  Alg. 1 (projected gradient descent with the fixed steps ``gamma1``, ``gamma2``) per tick;
- ``pmpc_converged``: PMPC solved to convergence every tick with projected BFGS.

Every controller maps the single-integrator law ``u_si = r - x_si + rdot`` (the corrected form of
Sec. V) to ``(v, w) = R_l(theta)^-1 u_si`` with its current ``l``. The run writes the loop's files
(``run.json``, ``ticks.csv``, ``summary.json``) and the metrics table ``metrics.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import Executor, Future
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np

import nidmpc
from nidmpc.analysis.metrics import MetricsAccumulator, paper_metrics_log, sweep_row
from nidmpc.control.base import Controller, ControllerGroups
from nidmpc.control.tracking import TRACKER_MODES, ReferenceTracker
from nidmpc.experiments.executor import SequentialExecutor
from nidmpc.loop.log import LogChunks
from nidmpc.loop.runner import run_simulated
from nidmpc.loop.settings import LoopResult, LoopSettings, Saturation
from nidmpc.plant.sim import PlantProfile, SimPlant, SimSettings
from nidmpc.profiles import Preset, preset

__all__ = [
    "CONTROLLERS",
    "ExperimentSettings",
    "build_controller",
    "run_experiment",
    "run_sweep",
    "sweep_run",
]

CONTROLLERS = TRACKER_MODES
"""Names of the three controllers of the experiment, robots 0, 1, 2 in this order."""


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

    profile: Preset = field(default_factory=lambda: preset("gritsbot"))
    """The robot (:data:`nidmpc.profiles.PRESETS` holds the presets)."""
    ellipse: tuple[float, float, float] = (0.4, 0.2, 0.1)
    """The reference's ``a`` (m), ``b`` (m) and ``omega`` (rad/s)."""
    duration: float = 63.0
    start_pose: tuple[float, float, float] = (0.4, 0.0, math.pi / 2.0)
    alpha: float = 0.99
    beta: float = 0.01
    l_lower: float = 0.01
    l_upper: float = 0.5
    dt_lower: float = 0.05
    dt_upper: float = 5.0
    l0: float | None = None
    """First guess of ``l`` (m); ``None`` means the static ``l*``."""
    dt0: float = 1.0
    """First guess of ``dt`` (s)."""
    gamma_p: float = 0.001
    gamma_dt: float = 0.01
    tolerance: float = 1e-4
    """Alg. 1's ``epsilon`` on ``|dJ/dl| + |dJ/ddt|`` (projected on active bounds)."""
    initial_max_iterations: int = 200_000
    """Alg. 1's iteration limit at the first tick."""
    steps_per_tick: int = 1
    """Gradient steps per tick of ``pmpc_paper`` (the paper: one)."""
    converged_tolerance: float = 1e-6
    converged_max_iterations: int = 100
    backend: str = "rk4"
    rk4_steps: int = 50
    saturation: Saturation = Saturation.CLIPPED
    """Wheel saturation of the plant; the Robotarium clips each wheel, so the default does. The
    loop itself sends the commanded speeds unchanged."""
    pose_noise_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    delay: float = 0.0
    seed: int = 0
    """Seed of each robot's noise generator (every robot gets the same seed)."""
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
        if not self.controllers:
            raise ValueError("controllers is empty: expected some of " + ",".join(CONTROLLERS))
        for name in self.controllers:
            if name not in CONTROLLERS:
                raise ValueError(f"controller {name!r}: expected one of {list(CONTROLLERS)}")
        PlantProfile.of(self.profile)

    @property
    def robot(self) -> nidmpc.RobotProfile:
        """The solver's profile of the robot."""
        return self.profile.robot()

    @property
    def loop(self) -> LoopSettings:
        """The loop's settings: the robot's period, no saturation by the loop."""
        return LoopSettings(
            period=self.robot.period, duration=self.duration, saturation=Saturation.NONE
        )

    @property
    def ticks(self) -> int:
        """Number of control ticks: ``ceil(duration / period)``."""
        return self.loop.ticks

    @property
    def static_l(self) -> float:
        """The one-time selection ``l*`` (m) for ``alpha`` and the profile."""
        return float(nidmpc.optimal_static_l(self.alpha, self.robot))

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dictionary of the settings."""
        data = asdict(self)
        data["saturation"] = self.saturation.value
        data["static_l"] = self.static_l
        data["ticks"] = self.ticks
        return data


def build_controller(settings: ExperimentSettings) -> Controller:
    """One :class:`ReferenceTracker` per name of ``settings.controllers``, robot ``i`` running
    the ``i``-th (a :class:`ControllerGroups` when there are several)."""
    a, b, omega = settings.ellipse
    parts: list[tuple[Controller, list[int]]] = []
    for index, name in enumerate(settings.controllers):
        tracker = ReferenceTracker(
            settings.robot,
            [nidmpc.EllipseReference(a=a, b=b, omega=omega)],
            mode=name,
            beta=settings.beta,
            alpha=settings.alpha,
            l_bounds=(settings.l_lower, settings.l_upper),
            dt_bounds=(settings.dt_lower, settings.dt_upper),
            gamma=(settings.gamma_p, settings.gamma_dt),
            tolerance=settings.tolerance,
            steps_per_tick=settings.steps_per_tick,
            initial_iterations=settings.initial_max_iterations,
            converged_iterations=settings.converged_max_iterations,
            converged_tolerance=settings.converged_tolerance,
            l0=settings.l0,
            dt0=settings.dt0,
            backend=settings.backend,
            rk4_steps=settings.rk4_steps,
        )
        parts.append((tracker, [index]))
    return parts[0][0] if len(parts) == 1 else ControllerGroups(parts)


def make_plant(settings: ExperimentSettings, count: int) -> SimPlant:
    """``count`` robots at ``settings.start_pose``, each with its own noise generator."""
    plant = SimSettings(
        saturation=settings.saturation,
        pose_noise_std=settings.pose_noise_std,
        delay=settings.delay,
        seed=settings.seed,
    )
    starts = np.tile(np.asarray(settings.start_pose, dtype=np.float64), (count, 1))
    return SimPlant(PlantProfile.of(settings.profile), starts, plant)


def run_experiment(
    settings: ExperimentSettings,
    folder: Path | str,
    progress: TextIO | None = None,
    *,
    controller: Controller | None = None,
) -> LoopResult:
    """Run the experiment through :func:`nidmpc.loop.run_simulated` into ``folder``; the log's
    ``run.json`` holds the settings under ``experiment``."""
    chosen = controller if controller is not None else build_controller(settings)
    loop = replace(settings.loop, progress=progress)
    return run_simulated(
        chosen,
        settings.robot,
        make_plant(settings, chosen.count),
        loop,
        folder,
        meta={"source": "paper", "experiment": settings.to_json()},
    )


def experiment_metrics(folder: Path | str) -> dict[str, dict[str, float]]:
    """The metrics of every robot of an experiment's log, by controller name."""
    return paper_metrics_log(folder)


def sweep_run(
    settings: ExperimentSettings, folder: Path | str, progress: TextIO | None = None
) -> dict[str, float]:
    """One run of a sweep: ``settings`` (one controller) into ``folder``, and its row of the sweep
    table, computed from the log it wrote. A top-level function of plain arguments, so a process
    pool or a Dask worker can run it."""
    run_experiment(settings, folder, progress)
    metrics = MetricsAccumulator(
        settings.ellipse[2], settings.robot.wheel_speed_limit, settings.l_upper
    )
    for chunk in LogChunks(folder):
        metrics.add(chunk.robot(0))
    return sweep_row(metrics.metrics(), settings.beta, settings.l_upper, settings.static_l)


def run_sweep(
    base: ExperimentSettings,
    betas: Sequence[float],
    l_uppers: Sequence[float],
    folder: Path | str,
    controller: str = "pmpc_converged",
    progress: TextIO | None = None,
    *,
    executor: Executor | None = None,
) -> list[dict[str, float]]:
    """Run ``controller`` for every ``(beta, l_upper)`` pair, each into its own subfolder of
    ``folder`` (``beta=<beta>_l_upper=<l_upper>``); one row of the sweep table per run, in the
    order of the pairs (``l_upper`` outer, ``beta`` inner).

    Each run is one task of :func:`sweep_run` submitted to ``executor``
    (:func:`nidmpc.experiments.executor.make_executor`; ``None`` runs them here, one after the
    other). The rows are gathered in submission order, so they equal the sequential run's bit for
    bit. ``progress`` gets each run's progress display when the runs are in this process, and
    otherwise one line per run as its row comes back, in order. The first run that fails raises
    its error here, after the runs not yet started are cancelled."""
    runs = [
        (
            replace(base, beta=beta, l_upper=l_upper, controllers=(controller,)),
            Path(folder) / f"beta={beta:g}_l_upper={l_upper:g}",
        )
        for l_upper in l_uppers
        for beta in betas
    ]
    chosen = executor if executor is not None else SequentialExecutor()
    here = isinstance(chosen, SequentialExecutor)
    futures: list[Future[dict[str, float]]] = []
    try:
        for settings, run in runs:
            futures.append(chosen.submit(sweep_run, settings, run, progress if here else None))
            if futures[-1].done() and futures[-1].exception() is not None:
                break
        rows: list[dict[str, float]] = []
        for index, future in enumerate(futures):
            rows.append(future.result())
            if progress is not None and not here:
                print(
                    f"sweep: run {index + 1}/{len(runs)} done ({runs[index][1].name})",
                    file=progress,
                    flush=True,
                )
        return rows
    finally:
        for future in futures:
            future.cancel()
        if executor is None:
            chosen.shutdown()
