"""Collocation on a fine mesh reached in the controls' space, then certified by IPOPT on the full NLP.

A fine collocation mesh started from a coarser optimum makes IPOPT's first full-space steps throw
a feasible start far off the collocation equations (measured on the 4-segment arm:
docs/optimal_control.md, "Mesh continuation"). Here the fine mesh is reached without them:

1. **Reduced space.** For controls u, the states and pressures X(u) solve the mesh's collocation
   equations, one mesh interval after the other (Radau IIA as a time stepper:
   :meth:`~.warm_start.WarmStarting.march`, each interval's Newton started from the last X). The
   task rows g(X(u)) and their gradients dg/du = g_u + g_X dX/du, dX/du = -C_X^{-1} C_u (one sparse
   LU of the collocation Jacobian C), and the effort's, go to an SQP method in the controls alone
   (SciPy's SLSQP: some 20-40 variables, a BFGS Hessian).
2. **Certification.** The reduced optimum, with the task rows' multipliers fitted to its reduced
   gradient (non-negative least squares on the active rows) and the collocation multipliers the
   discrete adjoint (:meth:`~.warm_start.WarmStarting.adjoint_multipliers`), is a primal-dual start
   of IPOPT on the full NLP (exact Hessian, tol 1e-6, constraint violation 1e-8). Its status is
   what the result reports: the reduced solve only finds the point, IPOPT certifies it.

Same interface as :class:`~.mesh_continuation.MeshContinuation` for :func:`.free_form_task.solve_task`
(``continuation="reduced-space"``).
"""

from __future__ import annotations

import itertools
import math
import sys
import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
from threadpoolctl import threadpool_limits

from ..model.arm import ArmModel
from ..parameters import ArmParameters
from .collocation import CollocationSolution, CollocationTranscription
from .stages import objective_scale_of
from .task import ControlGrid, Objective, Task, field_effort
from .warm_start import WARM_IPOPT_OPTIONS, WarmStart

__all__ = ["ReducedSpaceCollocation"]

CERTIFY_IPOPT_OPTIONS = {
    "warm_start_bound_frac": 1e-9,
    "warm_start_slack_bound_push": 1e-9,
    "warm_start_slack_bound_frac": 1e-9,
}
"""IPOPT's warm start from the reduced optimum keeps it where it is: with IPOPT's default slack push
(measured: the active hold row's slack moved to 1e-2), the start's complementarity was 2.3e-3 and
IPOPT's first step left the point; with 1e-9 its KKT error there is the reduced solve's (8.6e-8 on
the CI problem) and IPOPT stops at iteration 0 with ``Solve_Succeeded``."""

ACTIVE_MARGIN = 1e-6
"""A task row within this (scaled) margin of its bound counts as active when its multiplier is fitted."""


class ReducedProblem:
    """The task rows and the effort of one collocation mesh as functions of the controls u alone.

    ``at(u)``: the states and pressures marched for u (started from the last ones), the task rows g
    and the margins c >= 0 (lower-bounded rows g - lb, then upper-bounded ub - g); ``derivatives``
    adds dg/du = g_u + g_X dX/du (dX/du = -C_X^{-1} C_u by one sparse LU of the collocation Jacobian),
    dc/du and the gradient of effort / e_ref.
    """

    def __init__(self, tr: CollocationTranscription, w0: np.ndarray, e_ref: float, eps: float = 0.0) -> None:
        wv, J, g, lbg, ubg, lbx, ubx, n_eq, _ = tr.build_nlp(eps)
        self.tr, self.eps, self.e_ref, self.n_eq = tr, eps, e_ref, n_eq
        self.fg = ca.Function("reduced_g", [wv], [g[n_eq:]])
        self.jac = ca.Function("reduced_jac", [wv], [ca.jacobian(g, wv)])
        self.grad = ca.Function("reduced_grad", [wv], [ca.gradient(J, wv)])
        self.lbt, self.ubt = np.asarray(lbg[n_eq:]), np.asarray(ubg[n_eq:])
        self.lower, self.upper = np.isfinite(self.lbt), np.isfinite(self.ubt)
        self.n_u = tr.n * tr.n_controls
        self.state: dict[str, Any] = {"w": np.asarray(w0, dtype=float), "evaluations": 0, "march_failures": 0}
        self._cache: dict[bytes, dict[str, Any]] = {}

    def margins(self, g: np.ndarray) -> np.ndarray:
        return np.concatenate([(g - self.lbt)[self.lower], (self.ubt - g)[self.upper]])

    def at(self, u: np.ndarray) -> dict[str, Any]:
        key = np.asarray(u, dtype=float).tobytes()
        if key in self._cache:
            return self._cache[key]
        guess = self.state["w"].copy()
        guess[: self.n_u] = np.clip(u, 0.0, 1.0)
        wk, status = self.tr.march(guess, self.eps)
        if status != "Solve_Succeeded":
            # no discrete trajectory near the last one for these controls (the march names the mesh
            # interval): a failed point, from which the SQP steps back. IPOPT on the whole square
            # system instead (``project``) took minutes per call on a loaded machine (measured)
            self.state["march_failures"] += 1
        self.state["evaluations"] += 1
        gt = np.asarray(self.fg(wk)).ravel()
        entry = {"w": wk, "g": gt, "c": self.margins(gt), "ok": status.startswith("Solve_Succeeded")}
        if entry["ok"]:
            self.state["w"] = wk
        self._cache = {key: entry}
        return entry

    def derivatives(self, entry: dict[str, Any]) -> dict[str, Any]:
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla

        if "dc" not in entry:
            n_u, n_eq = self.n_u, self.n_eq
            Jg = sp.csr_matrix(self.jac(entry["w"]).sparse())
            Jeq = Jg[:n_eq]
            dX = -spla.splu(sp.csc_matrix(Jeq[:, n_u:])).solve(Jeq[:, :n_u].toarray())
            Jt = Jg[n_eq:]
            dg = Jt[:, :n_u].toarray() + Jt[:, n_u:] @ dX
            entry["dg"] = dg
            entry["dc"] = np.vstack([dg[self.lower], -dg[self.upper]])
            entry["df"] = np.asarray(self.grad(entry["w"])).ravel()[:n_u] / self.e_ref  # the effort needs no states
        return entry


class ReducedSpaceCollocation:
    """Collocation on one mesh, found in the controls' space and certified on the full NLP.

    Parameters as :class:`~.collocation.CollocationTranscription`; ``sqp_iterations``: SLSQP's limit.
    """

    method = "collocation"

    def __init__(
        self,
        task: Task,
        params: ArmParameters,
        *,
        objective: Objective | None = None,
        grid: ControlGrid | None = None,
        mesh: int = 24,
        degree: int = 3,
        sqp_iterations: int = 100,
        models: dict[float, ArmModel] | None = None,
    ) -> None:
        self.task, self.params, self.objective, self.grid, self.degree = task, params, objective, grid, degree
        self.sqp_iterations = sqp_iterations
        self.final = CollocationTranscription(
            task, params, objective=objective, grid=grid, mesh=mesh, degree=degree, models=models
        )
        self.mesh, self.t_grid, self.h = self.final.mesh, self.final.t_grid, self.final.h
        self.reduced: dict[str, Any] = {}
        """The last reduced-space solve: SLSQP's status, iterations, evaluations, effort, time."""

    def model(self, smoothing: float) -> ArmModel:
        return self.final.model(smoothing)

    # ------------------------------------------------------------------ the reduced problem
    def reduced_solve(
        self,
        tr: CollocationTranscription,
        start_field: np.ndarray,
        eps: float = 0.0,
        objective_scale: float | None = None,
        progress: Callable[[int, float], None] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, dict[str, Any]]:
        """SLSQP in the controls: (w, lam_task, lam_x, e_ref, info), the multipliers in IPOPT's sign
        convention for the objective effort / e_ref. ``progress(k, f)``: after each SLSQP iteration
        (k from 1, f the scaled effort), as IPOPT's iterations are reported (one SLSQP iteration of
        the 8-segment arm on M = 24 marches for seconds)."""
        from scipy.optimize import minimize, nnls

        t0 = time.perf_counter()
        w = tr.initial_guess(start_field, eps)  # a plain simulation sampled on the mesh; sets the pressure scale
        e_ref = objective_scale_of(field_effort(tr.t_grid, tr.field_of(w), tr.objective), objective_scale)
        problem = ReducedProblem(tr, w, e_ref, eps)
        n_u, lower, upper, lbt, ubt = problem.n_u, problem.lower, problem.upper, problem.lbt, problem.ubt
        at, derivatives, state = problem.at, problem.derivatives, problem.state

        def effort(u: np.ndarray) -> float:
            return field_effort(tr.t_grid, np.clip(u, 0, 1).reshape(tr.n_controls, tr.n), tr.objective) / e_ref

        def effort_grad(u: np.ndarray) -> np.ndarray:
            return derivatives(at(u))["df"]

        def cons(u: np.ndarray) -> np.ndarray:
            entry = at(u)
            return entry["c"] if entry["ok"] else np.full(entry["c"].shape, -1.0)

        def cons_jac(u: np.ndarray) -> np.ndarray:
            return derivatives(at(u))["dc"]

        u0 = np.asarray(w[:n_u], dtype=float)
        count = itertools.count(1)

        def iterated(u: np.ndarray) -> None:
            progress(next(count), effort(u))

        res = minimize(
            effort,
            u0,
            jac=effort_grad,
            method="SLSQP",
            bounds=[(0.0, 1.0)] * n_u,
            constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
            options={"maxiter": self.sqp_iterations, "ftol": 1e-12},
            callback=None if progress is None else iterated,
        )
        u = np.clip(res.x, 0.0, 1.0)
        entry = derivatives(at(u))
        # the march meets each interval's equations to 1e-10; IPOPT's constraint violation test is
        # 1e-8 on its unscaled rows, so the whole system is polished once more (controls fixed)
        polished, polish_status = tr.project(entry["w"], eps, tol=1e-12)
        if polish_status == "Solve_Succeeded":
            entry = derivatives({"w": polished, "g": np.asarray(problem.fg(polished)).ravel(), "ok": True})
            entry["c"] = np.concatenate([(entry["g"] - lbt)[lower], (ubt - entry["g"])[upper]])
        # the task rows' multipliers from the reduced gradient, on the free controls and active rows
        free = (u > 1e-7) & (u < 1 - 1e-7)
        act = np.flatnonzero(entry["c"] < ACTIVE_MARGIN)
        n_low = int(lower.sum())
        rows = np.concatenate([np.flatnonzero(lower), np.flatnonzero(upper)])[act]
        sign = np.where(act < n_low, -1.0, 1.0)  # IPOPT: lam <= 0 on an active lower bound, >= 0 on an upper one
        lam_task = np.zeros(len(lbt))
        if act.size and free.any():
            A = (sign[:, None] * entry["dg"][rows])[:, free].T
            mu, _ = nnls(A, -entry["df"][free])
            np.add.at(lam_task, rows, sign * mu)
        lam_xu = -(entry["df"] + entry["dg"].T @ lam_task)
        lam_xu[free] = 0.0
        lam_x = np.concatenate([lam_xu, np.zeros(len(entry["w"]) - n_u)])
        info = {
            "sqp_status": str(res.message),
            "sqp_success": bool(res.success),
            "sqp_iterations": int(res.nit),
            "evaluations": state["evaluations"],
            "march_failures": state["march_failures"],
            "effort": field_effort(tr.t_grid, tr.field_of(entry["w"]), tr.objective),
            "smallest_task_margin": float(entry["c"].min()) if entry["c"].size else math.nan,
            "polish": polish_status,
            "reduced_gradient": float(np.max(np.abs((entry["df"] + entry["dg"].T @ lam_task)[free]), initial=0.0)),
            "wall_time": time.perf_counter() - t0,
        }
        return entry["w"], lam_task, lam_x, e_ref, info

    def _certified_solve(
        self, tr: CollocationTranscription, start_field: np.ndarray, *, reduced_hessian: bool, **kw
    ) -> CollocationSolution:
        eps = 0.0
        with threadpool_limits(1, user_api="blas"):  # small dense solves: OpenBLAS's threads only contend (march)
            w, lam_task, lam_x, e_ref, info = self.reduced_solve(
                tr, start_field, eps, kw.pop("objective_scale", None), progress=kw.get("progress")
            )
        self.reduced = info
        if not info["sqp_success"] and kw.get("progress") is not None:
            from tqdm import tqdm

            tqdm.write(
                f"reduced-space SQP: {info['sqp_status']} after {info['sqp_iterations']} iterations, smallest task "
                f"margin {info['smallest_task_margin']:.3g} (< 0: the task is not met there); IPOPT on the full NLP "
                "starts from that point, not from an SQP optimum (to try: another start, or more SQP iterations, "
                f"ReducedSpaceCollocation(sqp_iterations=...), now {self.sqp_iterations})",
                file=sys.stderr,
            )
        lam_g = np.concatenate([tr.adjoint_multipliers(w, lam_task, e_ref), lam_task])
        kw.pop("smoothing", None)
        sol = tr.solve(
            None,
            smoothing=(eps,),
            warm=WarmStart(w, lam_g, lam_x, e_ref),
            reduced_hessian=reduced_hessian,
            ipopt_options={**WARM_IPOPT_OPTIONS, **CERTIFY_IPOPT_OPTIONS},
            warm_mu_init=1e-9,
            **kw,
        )
        sol.stages = [{"reduced_space": info, "mesh": tr.mesh}, *({**st, "mesh": tr.mesh} for st in sol.stages)]
        return sol

    def solve(
        self,
        start_field: np.ndarray,
        *,
        smoothing: tuple[float, ...] = (0.0,),
        reduced_hessian: bool = True,
        **kw,
    ) -> CollocationSolution:
        """The reduced-space SQP from ``start_field``, then IPOPT on the full NLP from its point.

        The exact model only (``smoothing`` is ignored but for its last value, which must be 0: the
        march needs no smoothing, and a smoothed answer would be another model's)."""
        if smoothing and smoothing[-1] != 0.0:
            raise ValueError("ReducedSpaceCollocation solves the exact model: end the smoothing at 0")
        return self._certified_solve(self.final, start_field, reduced_hessian=reduced_hessian, **kw)

    def doubled(self, sol: CollocationSolution, **kw) -> CollocationSolution:
        """The same problem on twice the mesh, from ``sol``'s field (the mesh check)."""
        finer = CollocationTranscription(
            self.task,
            self.params,
            objective=self.objective,
            grid=self.grid,
            mesh=2 * self.mesh,
            degree=self.degree,
            models=self.final.built_models,
        )
        return self._certified_solve(finer, sol.activation, reduced_hessian=False, **kw)
