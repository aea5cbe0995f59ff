"""Single and multiple shooting of the free-form task (same Task, Objective, ControlGrid as collocation).

The plain simulator's equations (the index-1 DAE with its drift control, ``formulation.py``)
are integrated by IDAS over one mesh interval of length h at a time; the arm's dynamics do not
depend on time (no perturbation), so one integrator F(x, u) serves every interval.

* **multiple shooting**: the states at the mesh points are decision variables (scaled by L and
  L/T*), the continuity conditions F(x_k, u_k) - x_{k+1} = 0 are evaluated for all intervals at
  once through ``F.map(N, 'thread', 2)``;
* **single shooting**: the mesh states are the chained integrator calls.

Derivatives are CasADi's sensitivities of IDAS (forward for the Jacobian, adjoint with
``quad_err_con`` where it needs them), the Hessian is IPOPT's limited-memory approximation: an
exact Hessian would need second-order sensitivities of every interval. The task constraints
are the same functions of the mesh states as in collocation.
"""

from __future__ import annotations

import math
import time
from typing import Any

import casadi as ca
import numpy as np

from ..formulation import build_dae
from ..model.activation import PiecewiseConstantActivation
from ..model.arm import ArmModel
from ..parameters import ArmParameters, SolverOptions
from .collocation import CollocationSolution, CollocationTranscription
from .iterates import IterateRecorder
from .sensitivity import sensitivity_options
from .task import ControlGrid, Objective, Task, field_effort

__all__ = ["ShootingTranscription"]


class ShootingTranscription(CollocationTranscription):
    """Shooting on the mesh of :class:`CollocationTranscription` (whose grid, scaling and task
    constraints it reuses); ``multiple`` chooses multiple (True) or single (False) shooting."""

    def __init__(
        self,
        task: Task,
        params: ArmParameters,
        *,
        objective: Objective | None = None,
        grid: ControlGrid | None = None,
        mesh: int = 4,
        multiple: bool = True,
        rtol: float = 1e-8,
    ) -> None:
        super().__init__(task, params, objective=objective, grid=grid, mesh=mesh)
        self.multiple = bool(multiple)
        self.method = "multiple-shooting" if multiple else "single-shooting"
        self.rtol = rtol

    def _step(self, model: ArmModel) -> ca.Function:
        """(xs, u) -> xs after one mesh interval h, scaled states, IDAS with consistent start pressures."""
        command = PiecewiseConstantActivation(np.zeros(1), np.zeros((1, self.n)))
        form = build_dae(model, command)
        opts = sensitivity_options(SolverOptions(rtol=self.rtol, atol=1e-10), form, "reverse")
        opts.pop("ad_weight", None)
        integ = ca.integrator("mesh_step", "idas", form.dae, 0.0, [self.h], opts)
        xs = ca.MX.sym("xs", self.nx)
        u = ca.MX.sym("u", self.n)
        sc = ca.DM(self.xscale)
        x = xs * sc
        z0 = form.pressure(0.0, x, ca.DM(0, 1), u)
        xf = integ(x0=x, z0=z0, p=ca.DM(0, 1), u=u)["xf"]
        return ca.Function("step", [xs, u], [xf / sc])

    def _build_shooting(self, smoothing: float):
        model = self.model(smoothing)
        nx, n, N, K = self.nx, self.n, self.N, self.n_controls
        F = self._step(model)
        U = ca.MX.sym("U", n, K)
        U_mesh = U[:, np.repeat(np.arange(K), self.mesh).tolist()]
        x0s = ca.DM(self._x0() / self.xscale)
        if self.multiple:
            X = ca.MX.sym("X", nx, N)
            X_start = ca.horzcat(x0s, X[:, : N - 1])
            cont = F.map(N, "thread", 2)(X_start, U_mesh) - X
            w = ca.vertcat(ca.vec(U), ca.vec(X))
            g_eq = ca.vec(cont)
            X_end = X
        else:
            xs = x0s
            cols = []
            for k in range(N):
                xs = F(xs, U_mesh[:, k])
                cols.append(xs)
            X_end = ca.horzcat(*cols)
            w = ca.vec(U)
            g_eq = ca.MX(0, 1)
        g_task, lbt, ubt = self._task_constraints(model, X_end)
        W = ca.DM(self.weights)
        J = self.dt * ca.sum2(ca.mtimes(W.T, U**2 if self.objective.kind == "squared" else U))
        n_eq = g_eq.numel()
        g = ca.vertcat(g_eq, g_task)
        lbg = np.concatenate([np.zeros(n_eq), lbt])
        ubg = np.concatenate([np.zeros(n_eq), ubt])
        n_u = n * K
        lbx = np.concatenate([np.zeros(n_u), np.full(w.numel() - n_u, -np.inf)])
        ubx = np.concatenate([np.ones(n_u), np.full(w.numel() - n_u, np.inf)])
        mesh_fn = ca.Function("mesh", [w], [X_end])
        return w, J, g, lbg, ubg, lbx, ubx, n_eq, mesh_fn

    def initial_guess_shooting(self, a: np.ndarray, smoothing: float) -> np.ndarray:
        a = np.asarray(a, dtype=float)
        if not self.multiple:
            return a.ravel()
        F = self._step(self.model(smoothing))
        xs = self._x0() / self.xscale
        cols = []
        for k in range(self.N):
            xs = np.asarray(F(xs, a[k // self.mesh])).ravel()
            cols.append(xs)
        return np.concatenate([a.ravel(), np.concatenate(cols)])

    def solve(
        self,
        start_field: np.ndarray,
        *,
        smoothing: tuple[float, ...] = (0.0,),
        tol: float = 1e-6,
        constr_viol_tol: float = 1e-8,
        max_iter: int = 300,
        print_level: int = 0,
        reduced_hessian: bool = False,
        progress=None,
        **_: Any,
    ) -> CollocationSolution:
        """IPOPT (limited-memory Hessian) on the shooting NLP, one stage per smoothing value."""
        start = time.perf_counter()
        w0 = self.initial_guess_shooting(start_field, smoothing[0])
        stages: list[dict[str, Any]] = []
        total = 0
        for k, eps in enumerate(smoothing):
            w, J, g, lbg, ubg, lbx, ubx, n_eq, mesh_fn = self._build_shooting(eps)
            e_ref = max(field_effort(self.t_grid, self.field_of(w0), self.objective), 1e-6)
            recorder = IterateRecorder(w.numel(), g.numel(), progress=progress)
            opts = {
                "ipopt.hessian_approximation": "limited-memory",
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
            }
            solver = ca.nlpsol(f"shooting_{k}", "ipopt", {"x": w, "f": J / e_ref, "g": g}, opts)
            t_stage = time.perf_counter()
            sol = solver(x0=w0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            stats = solver.stats()
            w0 = np.asarray(sol["x"]).ravel()
            it = int(stats.get("iter_count", 0))
            total += it
            stages.append(
                {
                    "smoothing": eps,
                    "ipopt_status": str(stats.get("return_status")),
                    "iterations": it,
                    "effort": field_effort(self.t_grid, self.field_of(w0), self.objective),
                    "wall_time": time.perf_counter() - t_stage,
                }
            )
        it_stats = stats.get("iterations", {})
        inf_pr = float(it_stats["inf_pr"][-1]) if it_stats.get("inf_pr") else math.nan
        inf_du = float(it_stats["inf_du"][-1]) if it_stats.get("inf_du") else math.nan
        g_val = np.asarray(sol["g"]).ravel()
        viol = float(max(np.max(np.maximum(lbg - g_val, 0.0), initial=0.0), np.max(np.maximum(g_val - ubg, 0.0))))
        X_end = np.asarray(mesh_fn(w0)) * self.xscale[:, None]
        states = np.vstack([self._x0()[None, :], X_end.T])
        return CollocationSolution(
            ipopt_status=str(stats.get("return_status")),
            t_grid=self.t_grid,
            activation=self.field_of(w0),
            effort=field_effort(self.t_grid, self.field_of(w0), self.objective),
            iterations=total,
            mesh_times=self.mesh_times,
            mesh_states=states,
            kkt_error=max(inf_pr, inf_du),
            constraint_violation=viol,
            stages=stages,
            wall_time=time.perf_counter() - start,
            size={"variables": int(w.numel()), "constraints": int(g.numel())},
            w=w0,
        )
