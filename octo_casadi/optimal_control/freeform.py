"""Free-form activation: the least-effort command a_i(t) that extends the arm by T*.

Beyond the paper's postulated wave: each segment's activation is a free decision variable,
piecewise constant on K equal intervals of [0, T*], bounded to [0, 1]:

    minimise   E = sum_k dt sum_i a_ik^2      (= integral of sum_i a_i(t)^2 dt [s])
    subject to S(x(T*)) >= threshold           (straightness, as in :mod:`.amplitude`)

by direct single shooting: one integration over the K intervals per evaluation, the
gradient of S with respect to all n K controls from one adjoint (reverse) sweep of IDAS
(``quad_err_con=True``, see :mod:`.sensitivity`), whose cost does not grow with n K.
Multiple shooting would need forward sensitivities of the 8n states and n controls on every
interval, about (9n) times one simulation per interval; single shooting is the cheaper
choice here (measured cost in docs/optimal_control.md).

The start is the minimal sigmoid wave of the same reach time sampled at the interval
midpoints (:func:`wave_field`), and the answer is compared with that wave's effort and
analysed for a proximal-to-distal front (:func:`front_times`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..analysis import extension_time, straightness
from ..formulation import build_formulation
from ..integration.interrupt import interruptible
from ..model.activation import PiecewiseConstantActivation, TravellingWave
from ..model.arm import ArmModel, build_arm_model
from ..parameters import AmplitudeOptions, ArmParameters, ParameterError, SolverOptions, WaveParameters
from ..simulate import Simulator
from ..trajectory import Trajectory
from .field_shape import field_shape
from .iterates import IterateRecorder
from .measure import log_gap
from .sensitivity import reach_function
from .task import status_of

__all__ = ["FreeFormResult", "effort", "front_times", "solve_free_form", "wave_field"]


@dataclass
class FreeFormResult:
    """The least-effort activation field and how it compares with the sigmoid wave."""

    status: str
    """The rule of :func:`~octo_casadi.optimal_control.task.status_of`: 'optimal' (IPOPT
    Solve_Succeeded, plain simulation extended at T*), 'acceptable' (IPOPT stopped at its
    acceptable level, tol 1e-2 here: never optimal), 'feasible' (IPOPT did not converge, but
    the returned field is extended: an upper bound on the least effort), 'not_verified' (IPOPT
    converged, the field is not extended) or 'solver_failed' (IPOPT did not converge, no extended
    field found). This problem asks for S(T*) only (a fly-through): see
    ``straightness_after`` for what follows, and :func:`~octo_casadi.optimal_control.solve_task`
    for reach-and-hold."""
    target_time: float
    times: np.ndarray
    """Interval start times (K,) [s]."""
    activation: np.ndarray
    """a_ik, shape (K, n) [-]."""
    effort: float
    """sum_k dt sum_i a_ik^2 [s]."""
    straightness_at_target: float
    iterations: int
    ipopt_status: str
    wave_effort: float | None = None
    """Effort of the initial guess, the minimal sigmoid wave sampled on the same grid [s]."""
    front_time: np.ndarray | None = None
    """When each segment's activation first reaches half its maximum (n,) [s]."""
    front_speed: float | None = None
    """Slope of a line fitted to (front_time, segment) [segments/s] (positive: proximal to distal)."""
    front_correlation: float | None = None
    """Correlation of segment index with front time (1: a clean proximal-to-distal order)."""
    scale: float = 1.0
    """Factor applied to IPOPT's last point to make it reach the threshold (1: not needed)."""
    message: str = ""
    wall_time: float = 0.0
    trajectory: Trajectory | None = field(default=None, repr=False)
    straightness_after: dict[str, float] = field(default_factory=dict)
    """The plain simulation run on past T* (activation held at its last value) to T* + report_after:
    the smallest S on [T*, T* + report_after] (``min``), S at the end (``end``), and the end time."""

    def to_dict(self) -> dict[str, Any]:
        keys = (
            "status",
            "target_time",
            "effort",
            "straightness_at_target",
            "iterations",
            "ipopt_status",
            "wave_effort",
            "front_speed",
            "front_correlation",
            "scale",
            "message",
            "wall_time",
            "straightness_after",
        )
        data: dict[str, Any] = {k: getattr(self, k) for k in keys}
        data["times"] = self.times.tolist()
        data["activation"] = self.activation.tolist()
        data["front_time"] = None if self.front_time is None else self.front_time.tolist()
        return data


def _when(t: float | None) -> str:
    return "never" if t is None else f"{t:.3f} s"


def effort(activation: np.ndarray, dt: float) -> float:
    """sum_k dt sum_i a_ik^2 [s] of a piecewise-constant field (K, n)."""
    return float(dt * np.sum(np.asarray(activation) ** 2))


def wave_field(wave: WaveParameters, times: np.ndarray, dt: float, n_segments: int) -> np.ndarray:
    """The travelling wave sampled at the interval midpoints, shape (K, n)."""
    cmd = TravellingWave(wave)
    t = ca.SX.sym("t")
    fn = ca.Function("wave", [t], [cmd.expression(t, ca.DM(cmd.parameter_values()), ca.DM(0, 1), n_segments)])
    return np.array([np.asarray(fn(tk + 0.5 * dt)).ravel() for tk in times])


def front_times(activation: np.ndarray, times: np.ndarray, dt: float) -> np.ndarray:
    """When each segment's activation first reaches half its own maximum (n,) [s] (NaN if never active):
    the midpoint of that interval (:func:`~.field_shape.field_shape`'s ``onset``)."""
    t_grid = np.append(np.asarray(times, dtype=float), float(times[-1]) + dt)
    return np.asarray(field_shape(t_grid, activation)["onset"])


@interruptible
def solve_free_form(
    target_time: float,
    params: ArmParameters | None = None,
    *,
    intervals: int = 8,
    initial: np.ndarray | None = None,
    wave: WaveParameters | None = None,
    solver_options: SolverOptions | None = None,
    options: AmplitudeOptions | None = None,
    model: ArmModel | None = None,
    ipopt_options: dict[str, Any] | None = None,
    report_after: float = 0.3,
) -> FreeFormResult:
    """Least-effort piecewise-constant activation field that extends the arm by ``target_time``.

    Parameters
    ----------
    intervals : K, the number of equal time intervals on [0, T*] (>= 1).
    initial : start field (K, n); default: ``wave`` sampled at the interval midpoints.
    wave : the sigmoid wave used as the start and the comparison (give the minimal one of
        this T*, e.g. from :func:`~octo_casadi.optimal_control.minimal_amplitude`);
        default: ac_a 0.5, ac_t = T*.
    options : threshold, constraint margin, IPOPT tolerance and iteration limit.
    ipopt_options : further IPOPT options (without the 'ipopt.' prefix), e.g. {'print_level': 5}.
    report_after : the verification simulation runs on to T* + this [s] (the field's last value
        held), so that the result says whether the arm stays extended after T*.
    """
    start = time.perf_counter()
    if isinstance(intervals, bool) or not isinstance(intervals, int) or intervals < 1:
        raise ParameterError(f"intervals = {intervals!r} is out of range: use an integer >= 1")
    if not (isinstance(target_time, (int, float)) and 0 < target_time <= 60):
        raise ParameterError(f"target_time = {target_time!r} is out of range: use a number in (0, 60] s")
    options = options or AmplitudeOptions()
    solver_options = (solver_options or SolverOptions()).replace(duration=float(target_time))
    model = model or build_arm_model(params)
    n, K = model.n_segments, intervals
    dt = target_time / K
    times = np.arange(K) * dt
    wave = wave or WaveParameters(ac_a=0.5, ac_t=float(target_time))
    guess = wave_field(wave, times, dt, n) if initial is None else np.asarray(initial, dtype=float)
    if guess.shape != (K, n):
        raise ParameterError(f"initial has shape {guess.shape}: use (intervals, n_segments) = ({K}, {n})")
    command = PiecewiseConstantActivation(times, np.clip(guess, 0.0, 1.0))
    formulation = build_formulation(model, command, solver_options.solver)
    x0 = np.concatenate([model.q0, np.zeros(model.n_q)])
    grid = np.append(times, target_time)
    reach = reach_function(formulation, x0, grid, solver_options, "reverse")

    U = ca.MX.sym("U", n, K)
    S = reach(ca.DM(0, 1), U)[0]
    nlp = {"x": ca.vec(U), "f": dt * ca.sumsqr(U), "g": log_gap(S)}
    recorder = IterateRecorder(n * K, 1)
    solver = ca.nlpsol(
        "free_form",
        "ipopt",
        nlp,
        {
            "ipopt.hessian_approximation": "limited-memory",
            "ipopt.tol": options.tol,
            # the effort is ~1e-3 s; scaled to ~1 so that tol means the same as for the amplitude problem
            "ipopt.obj_scaling_factor": 1.0 / max(effort(guess, dt), 1e-9),
            # the gradient comes from an integrator at finite tolerance: accept a point that stalls at that noise
            "ipopt.acceptable_tol": 1e-2,
            "ipopt.acceptable_iter": 10,
            "ipopt.max_iter": options.max_iter,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "iteration_callback": recorder,
            **{f"ipopt.{k}": v for k, v in (ipopt_options or {}).items()},
        },
    )
    lbg = log_gap(options.threshold + options.constraint_margin)
    sol = solver(
        x0=np.clip(guess, 0.0, 1.0).ravel(),  # vec(U) stacks U's columns, i.e. the rows of the (K, n) field
        lbx=0.0,
        ubx=1.0,
        lbg=lbg,
        ubg=ca.inf,
    )
    stats = solver.stats()
    # stats['success'] is also true at IPOPT's acceptable level: only Solve_Succeeded converged
    converged = stats.get("return_status") == "Solve_Succeeded"
    field_ = np.clip(np.asarray(sol["x"]).reshape(K, n), 0.0, 1.0)
    picked = ""
    if not converged:
        # IPOPT's iterates wander on this problem (one very nonlinear constraint, L-BFGS): when it
        # does not converge, its best feasible iterate beats its last one
        feasible = [(f, x) for f, x, g in recorder.iterates if g[0] >= lbg]
        if feasible:
            best = min(range(len(feasible)), key=lambda k: feasible[k][0])
            field_ = np.clip(feasible[best][1].reshape(K, n), 0.0, 1.0)
            picked = f"; IPOPT's best feasible iterate ({len(feasible)} of {len(recorder.iterates)} were feasible)"
    sim = Simulator(
        model.params, PiecewiseConstantActivation(times, field_), solver_options.replace(backend="vm"), model=model
    )

    def final_straightness(values: np.ndarray) -> tuple[float, Trajectory]:
        run = sim.run(PiecewiseConstantActivation(times, values))
        return (float(straightness(run)[-1]) if run.status == "success" else float("nan")), run

    s_final, traj = final_straightness(field_)
    scale = 1.0
    if not s_final >= options.threshold and field_.max() > 0:
        # IPOPT's last point misses the reach: scale the whole field up until a plain simulation is
        # extended (bisection on the factor), so that what is returned is always a verified
        # feasible command, with an effort that bounds the optimum from above.
        lo, hi = 1.0, 1.0 / field_.max()
        if final_straightness(field_ * hi)[0] >= options.threshold:
            while hi / lo > 1.0 + 1e-3:
                mid = np.sqrt(lo * hi)
                lo, hi = (lo, mid) if final_straightness(field_ * mid)[0] >= options.threshold else (mid, hi)
            scale = hi
            field_ = field_ * scale
            s_final, traj = final_straightness(field_)
    feasible = s_final >= options.threshold
    status = status_of(str(stats.get("return_status", "unknown")), feasible)
    after: dict[str, float] = {}
    if report_after > 0 and traj.status == "success":
        longer = Simulator(
            model.params,
            PiecewiseConstantActivation(times, field_),
            solver_options.replace(backend="vm", duration=float(target_time) + report_after),
            model=model,
        ).run()
        if longer.status == "success":
            S_long = straightness(longer)
            window = longer.t >= target_time - 1e-9
            after = {"min": float(S_long[window].min()), "end": float(S_long[-1]), "end_time": float(longer.t[-1])}
    shape = field_shape(np.append(times, times[-1] + dt), field_)
    ft, speed, corr = np.asarray(shape["onset"]), shape["front_speed"], shape["front_correlation"]
    message = (
        f"IPOPT {stats.get('return_status')} after {stats.get('iter_count')} iterations: effort "
        f"{effort(field_, dt):.4g} s against {effort(guess, dt):.4g} s of the start wave; plain simulation "
        f"straightness at T* {s_final:.4f} (extended at {_when(extension_time(traj, options.threshold))})"
    )
    message += picked
    if scale != 1.0:
        message += f"; IPOPT's last point scaled by {scale:.4f} to reach the threshold"
    if after:
        message += (
            f"; after T* (activation held): S falls to {after['min']:.4f} by {after['end_time']:.3f} s"
            if after["min"] < options.threshold
            else f"; S stays >= {options.threshold:g} to {after['end_time']:.3f} s"
        )
    if status == "acceptable":
        message += ". IPOPT stopped at its acceptable level: not certified optimal"
    if status == "feasible":
        message += ". Not certified optimal: a verified feasible command whose effort bounds the optimum from above"
    elif status in ("solver_failed", "not_verified"):
        message += ". Not an optimum and not extended: the best point found is returned"
    return FreeFormResult(
        status=status,
        target_time=float(target_time),
        times=times,
        activation=field_,
        effort=effort(field_, dt),
        straightness_at_target=s_final,
        iterations=int(stats.get("iter_count", 0)),
        ipopt_status=str(stats.get("return_status", "unknown")),
        wave_effort=effort(guess, dt),
        front_time=ft,
        front_speed=speed,
        front_correlation=corr,
        scale=scale,
        message=message,
        wall_time=time.perf_counter() - start,
        trajectory=traj,
        straightness_after=after,
    )
