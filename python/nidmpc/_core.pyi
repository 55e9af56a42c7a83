"""
nidmpc._core: compiled core of nidmpc (PMPC for the near-identity diffeomorphism)
"""
from __future__ import annotations
import numpy
import numpy.typing
import typing
__all__: list[str] = ['CompiledProblem', 'CvodesMethod', 'EllipseReference', 'FLOOR_LANES_EXACT', 'FleetResult', 'FleetSolver', 'IntegrationError', 'Problem', 'RobotProfile', 'SolveResult', 'Solver', 'SolverMethod', 'SolverSettings', 'SolverStatus', 'SweepResult', 'TrackingProblem', 'abstraction_cost', 'float_rows_text', 'maneuverability_cost', 'nid_point', 'optimal_static_l', 'precision_cost', 'rotation_l', 'rotation_l_inverse', 'saturate_clipped', 'saturate_scaled', 'si_to_unicycle', 'unicycle_to_si', 'unicycle_to_wheels', 'wheels_to_unicycle']
class IntegrationError(RuntimeError):
    """
    An integration failed: CVODES returned an error flag (named in the message), or a sweep produced a non-finite value.
    """
class RobotProfile:
    """
    Physical profile of a differential-drive robot (SI units); read-only, validated when made.
    """
    @staticmethod
    def gritsbot() -> RobotProfile:
        """
        The paper's GRITSbot: r_w 0.005 m, l_w 0.03 m, v̄ 0.1 m/s, 20 rad/s.
        """
    @staticmethod
    def gritsbot_x() -> RobotProfile:
        """
        The GRITSbot X: r_w 0.016 m, l_w 0.105 m, 0.2 m/s, 12.5 rad/s.
        """
    @staticmethod
    def gternal() -> RobotProfile:
        """
        The GTernal: r_w 0.016 m, l_w 0.11 m, 0.2 m/s, 12.5 rad/s.
        """
    def __init__(self, *, wheel_radius: typing.SupportsFloat | typing.SupportsIndex, base_length: typing.SupportsFloat | typing.SupportsIndex, max_speed: typing.SupportsFloat | typing.SupportsIndex, wheel_speed_limit: typing.SupportsFloat | typing.SupportsIndex, period: typing.SupportsFloat | typing.SupportsIndex = 0.033) -> None:
        """
        Profile from r_w (m), l_w (m), v̄ (m/s), wheel limit (rad/s) and control period (s); every value must be finite and > 0.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming a non-positive field.
        """
    @property
    def base_length(self) -> float:
        """
        l_w (m)
        """
    @property
    def max_speed(self) -> float:
        """
        v̄ (m/s)
        """
    @property
    def period(self) -> float:
        """
        control period (s)
        """
    @property
    def wheel_radius(self) -> float:
        """
        r_w (m)
        """
    @property
    def wheel_speed_limit(self) -> float:
        """
        per-wheel speed limit (rad/s)
        """
class EllipseReference:
    """
    r(t) = c + [a cos(ω t + φ), b sin(ω t + φ)] (m); the defaults are the paper's ellipse [0.4 cos(t/10), 0.2 sin(t/10)].
    """
    def __call__(self, t: typing.SupportsFloat | typing.SupportsIndex) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]]:
        """
        (r(t), ṙ(t)), each shape (2,).
        """
    def __init__(self, *, a: typing.SupportsFloat | typing.SupportsIndex = 0.4, b: typing.SupportsFloat | typing.SupportsIndex = 0.2, omega: typing.SupportsFloat | typing.SupportsIndex = 0.1, phase: typing.SupportsFloat | typing.SupportsIndex = 0.0, center_x: typing.SupportsFloat | typing.SupportsIndex = 0.0, center_y: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        """
        Ellipse with semi-axes a, b (m), rate omega (rad/s), phase (rad) and centre (m).
        """
    def __repr__(self) -> str:
        ...
    @property
    def a(self) -> float:
        ...
    @property
    def b(self) -> float:
        ...
    @property
    def center_x(self) -> float:
        ...
    @property
    def center_y(self) -> float:
        ...
    @property
    def omega(self) -> float:
        ...
    @property
    def phase(self) -> float:
        ...
class TrackingProblem:
    """
    The paper's PMPC problem (Sec. V): the NID point tracks r(t) with u_si = k (r - x_si) + ṙ; p = [l]; L = (1 - β) ((l_w/r_w) w)² + β l²; C(Δt) = c / Δt. State [x, y, θ].
    """
    def __init__(self, robot: RobotProfile = ..., *, beta: typing.SupportsFloat | typing.SupportsIndex = 0.01, horizon_weight: typing.SupportsFloat | typing.SupportsIndex = 1.0, gain: typing.SupportsFloat | typing.SupportsIndex = 1.0, reference: typing.Any = None) -> None:
        """
        reference: None for the paper's ellipse, an EllipseReference, or a Python callable t -> (r, rdot) or (r, rdot, rddot) with arrays of shape (2,) (slower: it takes the GIL at every evaluation).
        """
    def __repr__(self) -> str:
        ...
    def control(self, poses: typing.Any, l: typing.SupportsFloat | typing.SupportsIndex, t: typing.SupportsFloat | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
        """
        Unicycle inputs [v, w] = R_l(θ)^{-1} (k (r(t) - x_si) + ṙ(t)) for poses (N, 3) or (3,); returns (N, 2) or (2,).
        """
    def dynamics(self, x: typing.Any, l: typing.SupportsFloat | typing.SupportsIndex, t: typing.SupportsFloat | typing.SupportsIndex) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"], float]:
        """
        (f(x, l, t) shape (3,), L(x, l, t)) of the closed loop.
        """
    def reference_at(self, t: typing.SupportsFloat | typing.SupportsIndex) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]]:
        """
        (r(t), ṙ(t)) of the reference, each shape (2,).
        """
    @property
    def beta(self) -> float:
        ...
    @property
    def gain(self) -> float:
        ...
    @property
    def horizon_weight(self) -> float:
        ...
    @property
    def reference(self) -> typing.Any:
        """
        The EllipseReference or the callable.
        """
    @property
    def robot(self) -> RobotProfile:
        ...
class Problem:
    """
    A PMPC problem defined by Python callables (any state_dim n and param_dim m). Each callable takes (x (n,), p (m,), t) and returns: dynamics (n,), running_cost float, df_dx (n, n), df_dp (n, m), dcost_dx (n,), dcost_dp (m,); horizon_cost(dt) and horizon_cost_derivative(dt) return floats. df_dt and dcost_dt (used only by the exact RK4 adjoint) default to central differences in t.
    """
    def __init__(self, state_dim: typing.SupportsInt | typing.SupportsIndex, param_dim: typing.SupportsInt | typing.SupportsIndex, *, dynamics: typing.Any, running_cost: typing.Any, horizon_cost: typing.Any, df_dx: typing.Any, df_dp: typing.Any, dcost_dx: typing.Any, dcost_dp: typing.Any, horizon_cost_derivative: typing.Any, df_dt: typing.Any = None, dcost_dt: typing.Any = None, check_parameters: typing.Any = None) -> None:
        """
        Problem from callables; check_parameters(p) may raise ValueError for invalid p.
        """
    def __repr__(self) -> str:
        ...
    @property
    def param_dim(self) -> int:
        ...
    @property
    def state_dim(self) -> int:
        ...
class CompiledProblem:
    """
    A PMPC problem loaded from a shared object that exports the C ABI of nidmpc/c_problem.h (nidmpc.symbolic.compile_problem builds one from CasADi expressions). Its sweeps never enter Python.
    """
    def __init__(self, path: str) -> None:
        """
        Loads the shared object at path (raises RuntimeError when it cannot be loaded or has no entry point, ValueError when its table is invalid).
        """
    def __repr__(self) -> str:
        ...
    def adjoint(self, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], p: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], t: typing.SupportsFloat | typing.SupportsIndex, bar_f: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], bar_cost: typing.SupportsFloat | typing.SupportsIndex) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], float]:
        """
        The vector-Jacobian product (bar_x (n,), bar_p (m,), bar_t) of (f, L) at (x, p, t) with weights bar_f (n,) and bar_cost, as the RK4 adjoint uses it.
        """
    def derivatives(self, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], p: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], t: typing.SupportsFloat | typing.SupportsIndex) -> dict:
        """
        Values and first derivatives at (x, p, t): a dict with dynamics (n,), running_cost, df_dx (n, n), df_dp (n, m), df_dt (n,), dcost_dx (n,), dcost_dp (m,), dcost_dt.
        """
    def dynamics(self, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], p: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], t: typing.SupportsFloat | typing.SupportsIndex) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], float]:
        """
        (f(x, p, t) shape (n,), L(x, p, t)).
        """
    def horizon_cost(self, dt: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        C(dt).
        """
    def horizon_cost_derivative(self, dt: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        C'(dt).
        """
    def tangent(self, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], p: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], t: typing.SupportsFloat | typing.SupportsIndex, dx: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], dtime: typing.SupportsFloat | typing.SupportsIndex) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], float, typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]]:
        """
        (f, L, df (n, m + 1), dcost (m + 1,)): f and L with their products along z = [p; dt] from the state tangents dx (n, m + 1), as the RK4 forward mode uses them (column j < m: ∂x f dx_j + ∂p f e_j; column m: ∂x f dx_m + ∂t f dtime).
        """
    @property
    def name(self) -> str:
        ...
    @property
    def param_dim(self) -> int:
        ...
    @property
    def parameter_lower_bound(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Lower bounds on p, shape (m,) (-inf where none).
        """
    @property
    def state_dim(self) -> int:
        ...
class SolverMethod:
    """
    How the solver moves (p, Δt).
    
    Members:
    
      gradient_descent : the paper's Alg. 1: fixed steps gamma_p, gamma_dt, projected onto the bounds
    
      projected_bfgs : projected quasi-Newton with Armijo backtracking on the same gradients
    """
    __members__: typing.ClassVar[dict[str, SolverMethod]]
    gradient_descent: typing.ClassVar[SolverMethod]
    projected_bfgs: typing.ClassVar[SolverMethod]
    @typing.overload
    def __eq__(self, other: SolverMethod) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: SolverMethod) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class SolverStatus:
    """
    Why the solver stopped.
    
    Members:
    
      converged
    
      max_iterations
    
      line_search_failed
    
      sweep_limit
    
      no_solution : FleetSolver only (Solver raises RuntimeError): step() of a robot without a solution, its last solve() having failed
    
      invalid_input : FleetSolver only (Solver raises ValueError): the robot's pose or start was invalid (not finite, l0 or dt0 not positive)
    
      integration_failed : FleetSolver only (Solver raises nidmpc.IntegrationError): the sweep at the start failed (a CVODES flag, a non-finite J), or the problem's code raised
    """
    __members__: typing.ClassVar[dict[str, SolverStatus]]
    converged: typing.ClassVar[SolverStatus]
    integration_failed: typing.ClassVar[SolverStatus]
    invalid_input: typing.ClassVar[SolverStatus]
    line_search_failed: typing.ClassVar[SolverStatus]
    max_iterations: typing.ClassVar[SolverStatus]
    no_solution: typing.ClassVar[SolverStatus]
    sweep_limit: typing.ClassVar[SolverStatus]
    @typing.overload
    def __eq__(self, other: SolverStatus) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: SolverStatus) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class CvodesMethod:
    """
    CVODES linear multistep family.
    
    Members:
    
      adams
    
      bdf
    """
    __members__: typing.ClassVar[dict[str, CvodesMethod]]
    adams: typing.ClassVar[CvodesMethod]
    bdf: typing.ClassVar[CvodesMethod]
    @typing.overload
    def __eq__(self, other: CvodesMethod) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: CvodesMethod) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class SolverSettings:
    """
    Settings of the PMPC solver.
    """
    def __init__(self, *, method: SolverMethod = SolverMethod.projected_bfgs, gamma_p: typing.SupportsFloat | typing.SupportsIndex = 0.001, gamma_dt: typing.SupportsFloat | typing.SupportsIndex = 0.01, tolerance: typing.SupportsFloat | typing.SupportsIndex = 1e-06, max_iterations: typing.SupportsInt | typing.SupportsIndex = 500, p_lower: typing.Any = None, p_upper: typing.Any = None, dt_lower: typing.SupportsFloat | typing.SupportsIndex = 0.001, dt_upper: typing.SupportsFloat | typing.SupportsIndex = ..., max_sweeps: typing.SupportsInt | typing.SupportsIndex = 0, extrapolate_warm_start: bool = False, armijo: typing.SupportsFloat | typing.SupportsIndex = 0.0001, backtrack: typing.SupportsFloat | typing.SupportsIndex = 0.5, max_backtracks: typing.SupportsInt | typing.SupportsIndex = 20, max_expansions: typing.SupportsInt | typing.SupportsIndex = 8) -> None:
        """
        gamma_p, gamma_dt: Alg. 1's γ1, γ2; tolerance: ε on ||∂pJ|| + |∂ΔtJ|; bounds on p (None: unbounded; a TrackingProblem keeps l >= 1 mm in any case) and Δt (s); max_sweeps bounds the sweeps of one solve() or step() (0: no bound beyond max_iterations); extrapolate_warm_start: step() starts from the extrapolation in time of the last converged solutions (quadratic through three, linear through two) instead of the last solution. The BFGS line search: armijo in (0, 1), the sufficient-decrease constant; backtrack in (0, 1), the step's shrink factor; max_backtracks >= 1 trials per iteration; max_expansions >= 0 step doublings where J is not convex along the step.
        """
    def __repr__(self) -> str:
        ...
    @property
    def armijo(self) -> float:
        ...
    @property
    def backtrack(self) -> float:
        ...
    @property
    def dt_lower(self) -> float:
        ...
    @property
    def dt_upper(self) -> float:
        ...
    @property
    def extrapolate_warm_start(self) -> bool:
        ...
    @property
    def gamma_dt(self) -> float:
        ...
    @property
    def gamma_p(self) -> float:
        ...
    @property
    def max_backtracks(self) -> int:
        ...
    @property
    def max_expansions(self) -> int:
        ...
    @property
    def max_iterations(self) -> int:
        ...
    @property
    def max_sweeps(self) -> int:
        ...
    @property
    def method(self) -> SolverMethod:
        ...
    @property
    def p_lower(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def p_upper(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def tolerance(self) -> float:
        ...
class SweepResult:
    """
    J and its gradient from one forward/backward sweep.
    """
    def __repr__(self) -> str:
        ...
    @property
    def cost(self) -> float:
        """
        J
        """
    @property
    def grad_dt(self) -> float:
        """
        ∂J/∂Δt
        """
    @property
    def grad_p(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        ∂J/∂p, shape (m,)
        """
class SolveResult:
    """
    Result of solve() or step(); cost and gradients are at the last evaluated point ((p, dt) itself when converged).
    """
    def __repr__(self) -> str:
        ...
    @property
    def active(self) -> typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 1]"]:
        """
        per [p..., dt]: -1 at the lower bound, +1 at the upper, 0 free
        """
    @property
    def converged(self) -> bool:
        ...
    @property
    def cost(self) -> float:
        ...
    @property
    def dt(self) -> float:
        """
        horizon Δt (s)
        """
    @property
    def grad_dt(self) -> float:
        ...
    @property
    def grad_p(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def gradient_norm(self) -> float:
        """
        projected ||∂pJ|| + |∂ΔtJ| at the last evaluated point
        """
    @property
    def iterations(self) -> int:
        ...
    @property
    def p(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        parameters, shape (m,)
        """
    @property
    def status(self) -> SolverStatus:
        ...
    @property
    def sweeps(self) -> int:
        ...
class Solver:
    """
    PMPC solver: one problem, one sweep backend.
    """
    def __init__(self, problem: typing.Any, settings: SolverSettings = ..., *, backend: str = 'rk4', rk4_steps: typing.SupportsInt | typing.SupportsIndex = 50, rtol: typing.SupportsFloat | typing.SupportsIndex = 1e-06, atol: typing.SupportsFloat | typing.SupportsIndex = 1e-09, cvodes_method: CvodesMethod = CvodesMethod.adams, max_steps: typing.SupportsInt | typing.SupportsIndex = 20000) -> None:
        """
        backend 'rk4' (the default: rk4_steps fixed steps, the exact gradient of the discrete cost, so any solver tolerance can be met; allocation-free) or 'cvodes' (adaptive, tolerances rtol/atol; its gradient is accurate to about 1e-5 at rtol = 1e-6, so a solver tolerance below that needs a tighter rtol) or 'floor' (only for a TrackingProblem with the built-in ellipse or an EllipseReference: the sweep built on that problem's closed form, rk4_steps RK4 steps on the heading alone, the exact gradient of its discrete cost; a value and gradient take about 0.8 of 'rk4''s on one robot, and a FleetSolver evaluates four robots' sweeps at once in SIMD lanes, about a quarter of that per robot).
        """
    def __repr__(self) -> str:
        ...
    def evaluate(self, x0: typing.Any, t0: typing.SupportsFloat | typing.SupportsIndex, p: typing.Any, dt: typing.SupportsFloat | typing.SupportsIndex) -> SweepResult:
        """
        J, ∂J/∂p, ∂J/∂Δt (paper Prop. 1) at state x0 (n,), time t0 (s), parameters p, horizon dt (s).
        """
    def evaluate_cost(self, x0: typing.Any, t0: typing.SupportsFloat | typing.SupportsIndex, p: typing.Any, dt: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        J only (forward sweep).
        """
    def reset(self) -> None:
        """
        Forget the warm start.
        """
    def solve(self, x0: typing.Any, t0: typing.SupportsFloat | typing.SupportsIndex, p0: typing.Any, dt0: typing.SupportsFloat | typing.SupportsIndex) -> SolveResult:
        """
        Solve from the initial guess (p0, dt0), at most settings.max_iterations steps.
        """
    def solve_from(self, coarse: Solver, x0: typing.Any, t0: typing.SupportsFloat | typing.SupportsIndex) -> SolveResult:
        """
        Second level of a two-level cold solve: start from the solution and curvature estimate of `coarse`, a Solver of the same problem that has just solved for the same x0 and t0 on a cheaper sweep (rk4 with few steps, or cvodes at loose tolerances), and converge on this solver's sweep to its tolerance (raises RuntimeError when coarse has no solution, ValueError when it is for another kind of problem).
        """
    def step(self, x0: typing.Any, t0: typing.SupportsFloat | typing.SupportsIndex, max_iterations: typing.SupportsInt | typing.SupportsIndex = 1) -> SolveResult:
        """
        Online mode: at most max_iterations steps warm-started from the previous solution for the new state and time (raises RuntimeError before any solve()).
        """
    @property
    def backend(self) -> str:
        ...
    @property
    def has_solution(self) -> bool:
        ...
    @property
    def problem(self) -> typing.Any:
        ...
    @property
    def settings(self) -> SolverSettings:
        ...
class FleetResult:
    """
    Per-robot arrays of one fleet call: shape (N,), p and grad_p (N, m).
    """
    def __repr__(self) -> str:
        ...
    @property
    def cost(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def dt(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        horizon Δt (s)
        """
    @property
    def failures(self) -> dict[int, str]:
        """
        {robot index: why} for every robot this call advanced whose status is no_solution, invalid_input or integration_failed (empty when none)
        """
    @property
    def grad_dt(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def grad_l(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        grad_p[:, 0]
        """
    @property
    def grad_p(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        ∂J/∂p, shape (N, m)
        """
    @property
    def iterations(self) -> numpy.typing.NDArray[numpy.int32]:
        ...
    @property
    def l(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        p[:, 0]: for a TrackingProblem the NID distance l (m)
        """
    @property
    def p(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        parameters p, shape (N, m)
        """
    @property
    def status(self) -> numpy.typing.NDArray[numpy.int32]:
        """
        SolverStatus values as int
        """
    @property
    def sweeps(self) -> numpy.typing.NDArray[numpy.int32]:
        ...
    @property
    def updated(self) -> numpy.typing.NDArray[numpy.bool]:
        """
        False where the robot was skipped
        """
    @property
    def v(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        linear velocity of the tracking controller (m/s); NaN for a CompiledProblem, which has no tracking controller
        """
    @property
    def w(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        angular velocity of the tracking controller (rad/s); NaN for a CompiledProblem
        """
class FleetSolver:
    """
    Online PMPC of N robots (TrackingProblems, or CompiledProblems of any n states and m parameters, the same for every robot) advanced in one call, on a fixed pool of threads.
    """
    def __init__(self, problems: typing.Any, settings: SolverSettings = ..., *, count: typing.Any = None, threads: typing.SupportsInt | typing.SupportsIndex = 1, backend: str = 'rk4', rk4_steps: typing.SupportsInt | typing.SupportsIndex = 50, rtol: typing.SupportsFloat | typing.SupportsIndex = 1e-06, atol: typing.SupportsFloat | typing.SupportsIndex = 1e-09, cvodes_method: CvodesMethod = CvodesMethod.adams, max_steps: typing.SupportsInt | typing.SupportsIndex = 20000) -> None:
        """
        problems: one TrackingProblem or CompiledProblem (with count) or a list, one per robot; all of them have the same n states and m parameters (a TrackingProblem: 3 and 1; a CompiledProblem: any; a CompiledProblem's (v, w) are NaN, as it has no tracking controller). threads: the robots are split across this many threads (0: one per core; never more than N), created once here and reused by every call, with the GIL released; the results are the same for any thread count, and robot by robot those of a Solver of its own. The default 1 runs them on the calling thread: waking a pool costs tens of microseconds, more than small fleets take, and a shared machine may have no core to spare. The backend options are Solver's.
        """
    def __len__(self) -> int:
        ...
    def __repr__(self) -> str:
        ...
    def problem(self, index: typing.SupportsInt | typing.SupportsIndex) -> typing.Any:
        """
        The problem of robot index.
        """
    def set_line_references(self, anchors: typing.Any, velocities: typing.Any, omega: typing.SupportsFloat | typing.SupportsIndex = 1e-06, *, robots: typing.Any = None) -> None:
        """
        Give each robot (or each of `robots`, distinct indices as in solve()) the built-in reference that stands in for a straight line: the circle of radius |velocity| / omega run at omega (rad/s) through anchors[i] (m) at t = 0 with velocity exactly velocities[i] (m/s), as EllipseReference fields computed in C++ (the same values as nidmpc.robotarium.transformations.line_reference). anchors, velocities: (N, 2), finite; every robot given must have a TrackingProblem with an EllipseReference. Checked before any reference changes; the next solve()/step() follows them, and problem(i) returns the problem with its new reference. No allocation per robot.
        """
    @typing.overload
    def solve(self, poses: typing.Any, t0: typing.SupportsFloat | typing.SupportsIndex, l0: typing.Any = None, dt0: typing.Any = 1.0, *, p0: typing.Any = None, robots: typing.Any = None) -> FleetResult:
        """
        Solve every robot from its start (p0, dt0) at its state and time t0. poses: the states, (N, n) (for TrackingProblems the poses (x, y, θ), (N, 3)); or give them as states=. The start: dt0 a scalar or (N,); p0 (N, m), or (m,) for every robot; l0 is p0 when m = 1 (a scalar or (N,); None: 0.078 m), as for TrackingProblems. A robot whose state is not finite, or whose solve fails, reports it in its status and in `failures`, with (v, w) = 0 and its previous p and dt; the others are not affected. robots: None (all) or distinct robot indices (a 1-D integer array, e.g. np.flatnonzero(mask)): only those are solved (the others keep their solution), and the result has one row per index, in their order, each that robot's solve of its own; `failures` keys robot indices.
        """
    @typing.overload
    def solve(self, *, states: typing.Any, t0: typing.SupportsFloat | typing.SupportsIndex, p0: typing.Any = None, dt0: typing.Any = 1.0, robots: typing.Any = None) -> FleetResult:
        """
        solve() with the states (N, n) given by keyword.
        """
    @typing.overload
    def step(self, poses: typing.Any, t0: typing.SupportsFloat | typing.SupportsIndex, max_iterations: typing.SupportsInt | typing.SupportsIndex = 1, active: typing.Any = None) -> FleetResult:
        """
        Online tick for every robot whose `active` entry is True (default all), at its state (poses (N, n), or states=): at most max_iterations warm-started steps; skipped robots keep their last values. Failures are per robot, as in solve(); raises RuntimeError before any solve().
        """
    @typing.overload
    def step(self, *, states: typing.Any, t0: typing.SupportsFloat | typing.SupportsIndex, max_iterations: typing.SupportsInt | typing.SupportsIndex = 1, active: typing.Any = None) -> FleetResult:
        """
        step() with the states (N, n) given by keyword.
        """
    @property
    def param_dim(self) -> int:
        """
        m, the number of parameters of every robot's problem.
        """
    @property
    def state_dim(self) -> int:
        """
        n, the number of states of every robot's problem.
        """
    @property
    def threads(self) -> int:
        """
        The number of threads the robots are split across.
        """
def abstraction_cost(l: typing.SupportsFloat | typing.SupportsIndex, alpha: typing.SupportsFloat | typing.SupportsIndex, robot: RobotProfile) -> float:
    """
    D(l) = α D1(l) + (1 - α) D2(l) (paper Eq. (28)).
    """
def float_rows_text(values: typing.Any) -> list:
    """
    Each row of the 2-D array `values` as text: its numbers as Python's repr writes them, joined by commas (the loop's log line without a Python call per number).
    """
def maneuverability_cost(l: typing.SupportsFloat | typing.SupportsIndex, robot: RobotProfile) -> float:
    """
    D2(l) = l_w v̄ / (r_w l) (paper Eq. (27)).
    """
def nid_point(poses: typing.Any, l: typing.Any) -> numpy.typing.NDArray[numpy.float64]:
    """
    NID points x_si = x̄ + l R(θ) e1 (paper Eq. (4)) of poses (N, 3) or (3,), with l a scalar or one per pose (N,); returns (N, 2).
    """
def optimal_static_l(alpha: typing.SupportsFloat | typing.SupportsIndex, robot: RobotProfile) -> float:
    """
    l* = sqrt((1 - α)/α · l_w v̄ / r_w) (paper Prop. 4); 0.0778 m for the GRITSbot at α = 0.99.
    """
def precision_cost(l: typing.SupportsFloat | typing.SupportsIndex) -> float:
    """
    D1(l) = l (paper Eq. (20)).
    """
def rotation_l(theta: typing.SupportsFloat | typing.SupportsIndex, l: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 2]"]:
    """
    R_l(θ) = [[cos θ, -l sin θ], [sin θ, l cos θ]] (paper Eq. (6)), shape (2, 2); θ finite, l finite and > 0 (R_l is singular at l = 0).
    """
def rotation_l_inverse(theta: typing.SupportsFloat | typing.SupportsIndex, l: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 2]"]:
    """
    R_l(θ)^{-1}, shape (2, 2); θ finite, l finite and > 0.
    """
def saturate_clipped(wheels: typing.Any, limit: typing.SupportsFloat | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
    """
    Per-wheel clipping to [-limit, limit], as the Robotarium simulator does.
    """
def saturate_scaled(wheels: typing.Any, limit: typing.SupportsFloat | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
    """
    Direction-preserving saturation: scales each row's wheels by one factor so that max |ω| <= limit (keeps the curvature).
    """
def si_to_unicycle(poses: typing.Any, u_si: typing.Any, l: typing.Any) -> numpy.typing.NDArray[numpy.float64]:
    """
    Unicycle inputs [v, w] = R_l(θ)^{-1} u_si (paper Eq. (9)) for poses (N, 3), single-integrator velocities (N, 2) and l a scalar or one per pose (N,); returns (N, 2) (m/s, rad/s).
    """
def unicycle_to_si(poses: typing.Any, u_x: typing.Any, l: typing.Any) -> numpy.typing.NDArray[numpy.float64]:
    """
    NID-point velocities u_si = R_l(θ) [v, w] for poses (N, 3), inputs (N, 2) and l a scalar or one per pose (N,).
    """
def unicycle_to_wheels(u_x: typing.Any, robot: RobotProfile) -> numpy.typing.NDArray[numpy.float64]:
    """
    Wheel speeds [left, right] (rad/s) from [v, w] (N, 2) for a robot profile.
    """
def wheels_to_unicycle(wheels: typing.Any, robot: RobotProfile) -> numpy.typing.NDArray[numpy.float64]:
    """
    [v, w] (m/s, rad/s) from wheel speeds [left, right] (N, 2) (paper Eq. (10)).
    """
FLOOR_LANES_EXACT: bool = True
__version__: str = '0.1.0'
