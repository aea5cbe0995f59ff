"""IPOPT run in continuation stages, shared by every free-form transcription.

A transcription (collocation, multiple or single shooting) states its NLP once per value of the
force-velocity smoothing eps; :func:`run_stages` solves the stages in order (e.g. eps = 0.05,
then 0: the exact model), each started from the last one's point (and, with ``warm_start``,
its multipliers), records every iterate (:class:`~.iterates.IterateRecorder`, which also stops
IPOPT on Ctrl-C) and returns what the result needs: the last point and multipliers, IPOPT's
status, the iterations and wall time of each stage, the KKT error and the constraint violation.

The objective is divided by one scale, the effort of the first stage's start (``effort_of``) unless
``objective_scale`` is given, so that IPOPT's ``tol`` means the same for an effort of 1e-4 s and of
1e-1 s; it is the same for every stage so that the multipliers carried from one stage to the next
(and from a coarser mesh, ``lam_g0``/``lam_x0``) are for the same objective.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..parameters import ParameterError
from .iterates import IterateRecorder

__all__ = [
    "NLP",
    "StageRun",
    "constraint_violation",
    "check_ipopt_options",
    "free_variables",
    "ipopt_log",
    "objective_scale_of",
    "projected_min_eig",
    "run_stages",
]

MIN_OBJECTIVE_SCALE = 1e-6
"""The smallest effort [s] an objective is divided by: our choice, far below any effort that does a
task (the CI task's least wave is 0.11 s, the documented problem's 0.0044 s)."""


def objective_scale_of(start_effort: float, objective_scale: float | None = None) -> float:
    """The scale [s] IPOPT's objective is divided by: ``objective_scale`` if given, else the
    start's own effort, at least :data:`MIN_OBJECTIVE_SCALE`.

    A start of no activation has effort 0, so its own scale would be the floor and the scaled
    objective 1e4-1e5 times steeper than a wave's against the same constraints: ``solve_task``
    therefore gives every start the least wave's effort."""
    if objective_scale is not None:
        if not (math.isfinite(objective_scale) and objective_scale > 0):
            raise ValueError(f"objective_scale = {objective_scale!r} is not allowed: use a finite effort > 0 [s]")
        return float(objective_scale)
    return max(float(start_effort), MIN_OBJECTIVE_SCALE)


@dataclass
class NLP:
    """One stage's NLP: decision vector w, objective J, constraints lbg <= g <= ubg, bounds on w."""

    w: ca.MX
    J: ca.MX
    g: ca.MX
    lbg: np.ndarray
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray


@dataclass
class StageRun:
    """The outcome of :func:`run_stages`."""

    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    g: np.ndarray
    ipopt_status: str
    iterations: int
    objective_scale: float
    """e_ref of the last stage: IPOPT minimised J / e_ref, and its multipliers (lam_g, lam_x) are for that."""
    kkt_error: float
    constraint_violation: float
    stages: list[dict[str, Any]] = field(default_factory=list)
    iterates: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list, repr=False)
    """The last stage's iterates (f scaled, w, g), as IPOPT visited them."""
    wall_time: float = 0.0


IPOPT_LOG_KEYS = {
    "obj": "objective",
    "inf_pr": "inf_pr",
    "inf_du": "inf_du",
    "mu": "mu",
    "alpha_pr": "alpha_pr",
    "regularization_size": "regularization",
    "ls_trials": "line_search_trials",
}
"""The columns of IPOPT's iteration table kept per stage (CasADi's stats name -> ours)."""


def check_ipopt_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """IPOPT options (without the 'ipopt.' prefix) as given, each tried on a one-variable NLP first,
    so that a misspelt name, a setting IPOPT does not know or a value of the wrong type is refused
    at once (a ParameterError naming it), not by every start of a long solve."""
    import contextlib
    import io

    out = dict(options or {})
    x = ca.MX.sym("x")
    for key, value in out.items():
        try:  # IPOPT prints an option's documentation when it refuses a setting: not shown
            with contextlib.redirect_stdout(io.StringIO()):
                ca.nlpsol("check", "ipopt", {"x": x, "f": x**2}, {f"ipopt.{key}": value, "ipopt.print_level": 0})
        except RuntimeError as exc:
            lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
            why = lines[-1].split(": ", 1)[-1] if lines else "refused"
            raise ParameterError(f"IPOPT option {key} = {value!r} is refused by IPOPT ({why})") from None
    return out


def ipopt_log(stats: dict[str, Any]) -> dict[str, list[float]]:
    """IPOPT's iteration table of one run (iteration 0 first), to 4 significant digits: what a
    long solve spent its iterations on (the barrier parameter, the step lengths, the Hessian's
    regularisation), kept in each start's record."""
    its = stats.get("iterations") or {}
    return {ours: [float(f"{float(v):.4g}") for v in its[key]] for key, ours in IPOPT_LOG_KEYS.items() if key in its}


def free_variables(
    lam_x: np.ndarray,
    n: int | None = None,
    x: np.ndarray | None = None,
    lbx: np.ndarray | None = None,
    ubx: np.ndarray | None = None,
) -> np.ndarray:
    """Indices among the first ``n`` variables (all by default) off their bounds: |lam_x| below
    1e-6 of the largest bound multiplier (at least 1e-6), or, given the point ``x`` and its bounds,
    below the variable's distance to its nearer bound.

    The second test is strict complementarity read off IPOPT's barrier point: there lam_x times the
    distance is about the final barrier parameter mu, so a free variable has lam_x ~ mu / distance
    below its distance once that exceeds sqrt(mu), and a bound-active one a multiplier above sqrt(mu)
    at a distance below it. The first test alone counts every variable as bound-active when IPOPT
    stops at a barrier parameter of 1e-7 (measured: the 8-segment rest task, whose controls of 0.03
    carry lam_x of 3e-6).
    """
    lam = np.abs(np.asarray(lam_x, dtype=float).ravel()[:n])
    scale = max(1.0, np.abs(np.asarray(lam_x, dtype=float)).max(initial=0.0))
    free = lam < 1e-6 * scale
    if x is not None and lbx is not None and ubx is not None:
        m = lam.size
        xs = np.asarray(x, dtype=float).ravel()[:m]
        dist = np.minimum(xs - np.asarray(lbx, dtype=float).ravel()[:m], np.asarray(ubx, dtype=float).ravel()[:m] - xs)
        free |= lam < dist
    return np.flatnonzero(free)


def projected_min_eig(H, Z: np.ndarray, J_task, lam_task: np.ndarray) -> float:
    """Smallest eigenvalue of the reduced Hessian Z^T H Z, on the null space of the active task rows.

    ``Z``: a basis of the directions the equality constraints and bounds leave free (columns);
    ``J_task``, ``lam_task``: the task rows' Jacobian and IPOPT's multipliers, a row active when
    |lam| exceeds 1e-8 of the largest (at least 1e-8). H and J_task may be sparse. NaN if no
    direction is left.
    """
    import scipy.linalg as sla

    lam_task = np.asarray(lam_task, dtype=float).ravel()
    active = np.flatnonzero(np.abs(lam_task) > 1e-8 * max(1.0, np.abs(lam_task).max(initial=0.0)))
    if active.size and Z.shape[1]:
        Z = Z @ sla.null_space(np.atleast_2d(np.asarray(J_task[active] @ Z)))
    if Z.shape[1] == 0:
        return math.nan
    R = Z.T @ (H @ Z)
    return float(np.linalg.eigvalsh(0.5 * (R + R.T)).min())


def constraint_violation(g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> float:
    """Largest violation of lbg <= g <= ubg (0 if none)."""
    g = np.asarray(g, dtype=float).ravel()
    low = np.max(np.maximum(np.asarray(lbg) - g, 0.0), initial=0.0)
    high = np.max(np.maximum(g - np.asarray(ubg), 0.0), initial=0.0)
    return float(max(low, high))


def run_stages(
    build: Callable[[float], NLP],
    w0: np.ndarray,
    smoothing: Sequence[float],
    *,
    effort_of: Callable[[np.ndarray], float],
    name: str,
    tol: float = 1e-6,
    constr_viol_tol: float = 1e-8,
    max_iter: int = 300,
    print_level: int = 0,
    progress: Callable[[int, float], None] | None = None,
    warm_start: bool = True,
    ipopt_options: dict[str, Any] | None = None,
    solver_options: dict[str, Any] | None = None,
    lam_g0: np.ndarray | None = None,
    lam_x0: np.ndarray | None = None,
    objective_scale: float | None = None,
    warm_mu_init: float = 1e-6,
    primal_warm: bool = False,
    on_iterate: Callable[..., None] | None = None,
) -> StageRun:
    """IPOPT on ``build(eps)`` for each eps of ``smoothing``, each stage from the last one's point.

    ``effort_of(w)``: the effort [s] of a point (the objective's scale for its stage).
    ``ipopt_options``: further IPOPT options (without the 'ipopt.' prefix), e.g. the Hessian
    approximation; ``solver_options``: further nlpsol options (e.g. ``expand``). The acceptable
    level (tol 1e-4, constraint violation 1e-6, 15 iterations) is IPOPT's; a stop there is
    reported as such (``Solved_To_Acceptable_Level``), never as converged.

    A warm start of the first stage: ``lam_g0``, ``lam_x0`` (multipliers for the scaled objective,
    e.g. a coarser mesh's, interpolated) and ``objective_scale`` (the scale they were computed for);
    ``primal_warm``: ``w0`` is close to the answer but has no multipliers (IPOPT estimates them, with
    the bounds pushed by only 1e-9). Every warm start begins at the barrier parameter ``warm_mu_init``.
    ``on_iterate(w, lam_g, lam_x, stage)``: called with every iterate, its multipliers (for the scaled
    objective) and its stage's index in ``smoothing`` (e.g. a checkpoint's writer).
    """
    if not smoothing:
        raise ValueError("smoothing is empty: give at least one stage (e.g. (0.0,))")
    start = time.perf_counter()
    w = np.asarray(w0, dtype=float).ravel()
    lam_g = None if lam_g0 is None else np.asarray(lam_g0, dtype=float).ravel()
    lam_x = None if lam_x0 is None else np.asarray(lam_x0, dtype=float).ravel()
    e_ref = objective_scale_of(effort_of(w), objective_scale)
    stages: list[dict[str, Any]] = []
    total = 0
    sol = stats = nlp = recorder = None
    for k, eps in enumerate(smoothing):
        nlp = build(eps)
        hook = None if on_iterate is None else functools.partial(on_iterate, stage=k)
        recorder = IterateRecorder(nlp.w.numel(), nlp.g.numel(), progress=progress, on_iterate=hook)
        opts: dict[str, Any] = {
            "ipopt.tol": tol,
            "ipopt.constr_viol_tol": constr_viol_tol,
            "ipopt.acceptable_tol": 1e-4,
            "ipopt.acceptable_constr_viol_tol": 1e-6,
            "ipopt.acceptable_iter": 15,
            "ipopt.max_iter": max_iter,
            "ipopt.print_level": print_level,
            "ipopt.sb": "yes",
            "print_time": False,
            "iteration_callback": recorder,
            **{f"ipopt.{key}": value for key, value in (ipopt_options or {}).items()},
            **(solver_options or {}),
        }
        warm = lam_g is not None and (warm_start or k == 0)
        if warm:
            opts.update(
                {
                    "ipopt.warm_start_init_point": "yes",
                    "ipopt.mu_init": warm_mu_init,
                    "ipopt.warm_start_bound_push": 1e-9,
                    "ipopt.warm_start_mult_bound_push": 1e-9,
                }
            )
        elif primal_warm and k == 0:
            opts.update({"ipopt.mu_init": warm_mu_init, "ipopt.bound_push": 1e-9, "ipopt.bound_frac": 1e-9})
        solver = ca.nlpsol(f"{name}_{k}", "ipopt", {"x": nlp.w, "f": nlp.J / e_ref, "g": nlp.g}, opts)
        args: dict[str, Any] = {"x0": w, "lbx": nlp.lbx, "ubx": nlp.ubx, "lbg": nlp.lbg, "ubg": nlp.ubg}
        if warm:
            args.update({"lam_g0": lam_g, "lam_x0": lam_x})
        t_stage = time.perf_counter()
        sol = solver(**args)
        stats = solver.stats()
        w = np.asarray(sol["x"]).ravel()
        lam_g, lam_x = np.asarray(sol["lam_g"]).ravel(), np.asarray(sol["lam_x"]).ravel()
        it = int(stats.get("iter_count", 0))
        total += it
        stages.append(
            {
                "smoothing": eps,
                "ipopt_status": str(stats.get("return_status")),
                "iterations": it,
                "effort": effort_of(w),
                "wall_time": time.perf_counter() - t_stage,
                "time_per_iteration": (time.perf_counter() - t_stage) / max(it, 1),
                "log": ipopt_log(stats),
            }
        )
    assert sol is not None and stats is not None and nlp is not None and recorder is not None
    it_stats = stats.get("iterations", {})
    inf_pr = float(it_stats["inf_pr"][-1]) if it_stats.get("inf_pr") else math.nan
    inf_du = float(it_stats["inf_du"][-1]) if it_stats.get("inf_du") else math.nan
    g_val = np.asarray(sol["g"]).ravel()
    return StageRun(
        w=w,
        lam_g=np.asarray(lam_g),
        lam_x=np.asarray(lam_x),
        g=g_val,
        ipopt_status=str(stats.get("return_status")),
        iterations=total,
        objective_scale=e_ref,
        kkt_error=max(inf_pr, inf_du),
        constraint_violation=constraint_violation(g_val, nlp.lbg, nlp.ubg),
        stages=stages,
        iterates=recorder.iterates,
        wall_time=time.perf_counter() - start,
    )
