"""Direct collocation of the free-form problem: Radau IIA on the arm's DAE, scaled, exact Hessian.

The transcription of a :class:`~octo_casadi.optimal_control.task.Task` (what must hold), an
:class:`~octo_casadi.optimal_control.task.Objective` and a
:class:`~octo_casadi.optimal_control.task.ControlGrid` into one sparse NLP for IPOPT:

* **Mesh.** Every control interval (length dt) is cut into ``mesh`` equal mesh intervals of
  length h; on each, the state x = (q, v) and the pressures p are collocated at the ``degree``
  Radau IIA points (degree 3: order 5 for the differential states). The last Radau point is
  the interval's end, so continuity is built in: it is the next interval's start.
* **The DAE, without drift gains.** At every collocation point q' = v and
  M v' = f(q, v, a) + G(q)^T p (Y05 Eq. 1). The area constraints s(q) = s_c are imposed at
  position level at every mesh point (the last Radau point) and in their velocity form
  G(q) v = 0 at the interior points: as many equations as pressures, so the system is square,
  and no Baumgarte gain (stiff, k_p ~ 1e4-1e6 1/s^2 in the simulator) enters the NLP.
* **Scaling.** q is scaled by the arm length L, v by L/T*, p by the typical pressure of the
  start, time by T*; the dynamics residuals are those of the scaled states in scaled time, the
  constraints are relative to the target areas.
* **Kinks.** The force-velocity curve's corners are rounded by
  ``muscle.nonlinear.force_velocity_smoothing`` (a softplus of width eps in v/vmax); the solve
  is a continuation over ``smoothing`` (e.g. 0.05, 0.02, 0): each stage starts from the last
  one's primal-dual point, and the effort of each stage is reported. The drag |u| u and the
  muscles' max(., 0) are continuously differentiable already.
* **Derivatives.** One SX function per mesh interval (its residuals), evaluated for all mesh
  intervals through ``map(N, 'thread', 2)``; IPOPT gets the exact Hessian of the Lagrangian.
* **Start.** A plain simulation (IDAS) of the start field, sampled at the collocation points,
  with its consistent pressures.

The answer is checked like every other transcription's (:mod:`.task`): a plain simulation of
the field at rtol 1e-8 over the task window and beyond it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..formulation import build_dae
from ..model.activation import PiecewiseConstantActivation
from ..model.arm import ArmModel, build_arm_model
from ..parameters import ArmParameters, ParameterError
from .measure import straightness_function
from .stages import NLP, run_stages
from .task import ControlGrid, Objective, Task, field_effort

__all__ = [
    "CollocationSolution",
    "CollocationTranscription",
    "MeshContinuation",
    "WarmStart",
    "radau_matrices",
    "refinement_path",
]


def radau_matrices(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """(tau, C): Radau IIA points tau_1..tau_d on (0, 1] with tau_0 = 0 prepended, and C[r, j] =
    l_r'(tau_j), the derivative at tau_j (j = 1..d) of the Lagrange basis polynomial l_r (r = 0..d)."""
    tau = np.concatenate([[0.0], np.asarray(ca.collocation_points(degree, "radau"))])
    C = np.zeros((degree + 1, degree + 1))
    for r in range(degree + 1):
        basis = np.poly1d([1.0])
        for s in range(degree + 1):
            if s != r:
                basis *= np.poly1d([1.0, -tau[s]]) / (tau[r] - tau[s])
        C[r] = np.polyder(basis)(tau)
    return tau, C[:, 1:]


@dataclass
class CollocationSolution:
    """One collocation solve (possibly a continuation of several)."""

    ipopt_status: str
    t_grid: np.ndarray
    activation: np.ndarray
    effort: float
    iterations: int
    mesh_times: np.ndarray
    mesh_states: np.ndarray
    """x = (q, v) at the mesh points (N + 1, 8n), unscaled."""
    kkt_error: float
    constraint_violation: float
    stages: list[dict[str, Any]] = field(default_factory=list)
    wall_time: float = 0.0
    size: dict[str, int] = field(default_factory=dict)
    reduced_hessian_min_eig: float | None = None
    w: np.ndarray | None = field(default=None, repr=False)
    lam_g: np.ndarray | None = field(default=None, repr=False)
    lam_x: np.ndarray | None = field(default=None, repr=False)
    objective_scale: float = 1.0
    """IPOPT minimised effort / objective_scale; lam_g and lam_x are its multipliers."""
    pressure_scale: float = 1.0
    """The pressures in w are p / pressure_scale [Pa]."""


@dataclass
class WarmStart:
    """A primal-dual point for one mesh (:meth:`CollocationTranscription.warm_start_from`)."""

    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    objective_scale: float


class CollocationTranscription:
    """The NLP of a task on a mesh; :meth:`solve` runs IPOPT (with continuation over the smoothing).

    Parameters
    ----------
    task, objective, grid : the problem (``octo_casadi.optimal_control.task``).
    params : the arm; its force-velocity smoothing is overridden stage by stage.
    mesh : mesh intervals per control interval (>= 1).
    degree : Radau IIA points per mesh interval (3 or more).
    """

    method = "collocation"

    def __init__(
        self,
        task: Task,
        params: ArmParameters,
        *,
        objective: Objective | None = None,
        grid: ControlGrid | None = None,
        mesh: int = 4,
        degree: int = 3,
        models: dict[float, ArmModel] | None = None,
    ) -> None:
        if isinstance(mesh, bool) or not isinstance(mesh, int) or not 1 <= mesh <= 200:
            raise ParameterError(f"mesh = {mesh!r} is out of range: use an integer in [1, 200] (per control interval)")
        if isinstance(degree, bool) or not isinstance(degree, int) or not 3 <= degree <= 9:
            raise ParameterError(f"degree = {degree!r} is out of range: use an integer in [3, 9]")
        if params.perturbation.kind != "none":
            raise ParameterError("free-form collocation: an external perturbation is not supported (perturbation.kind)")
        self.task, self.params = task, params
        self.objective = objective or Objective()
        self.grid = grid or ControlGrid()
        self.mesh, self.degree = mesh, degree
        self.t_grid = self.grid.times(task)
        self.n_controls = len(self.t_grid) - 1
        self.N = self.n_controls * mesh
        self.dt = float(self.t_grid[1] - self.t_grid[0])
        self.h = self.dt / mesh
        self.mesh_times = self.h * np.arange(self.N + 1)
        self.tau, self.C = radau_matrices(degree)
        self.built_models: dict[float, ArmModel] = {} if models is None else models  # shared by a mesh continuation
        self._nlp_cache: dict[float, tuple] = {}
        self.projection_status = ""
        """IPOPT status of the last warm start's projection (:meth:`warm_start_from`)."""
        base = self.model(0.0)
        self.n = base.n_segments
        self.nx = 2 * base.n_q
        self.L = float(params.geometry.length)
        T = task.target_time
        self.xscale = np.concatenate([np.full(base.n_q, self.L), np.full(base.n_q, self.L / T)])
        self.area_scale = float(np.mean(base.target_area))
        self.pscale = 1.0  # set from the start's pressures in initial_guess
        self.weights = self.objective.weight_vector(self.n)

    # ------------------------------------------------------------------ model and equations
    def model(self, smoothing: float) -> ArmModel:
        """The arm with the force-velocity smoothing eps [vmax] (built once per eps)."""
        key = float(smoothing)
        if key not in self.built_models:
            m = self.params.muscle
            params = self.params.replace(muscle=m.replace(nonlinear=m.nonlinear.replace(force_velocity_smoothing=key)))
            self.built_models[key] = build_arm_model(params)
        return self.built_models[key]

    def _interval_function(self, model: ArmModel) -> ca.Function:
        """Scaled residuals of one mesh interval: (xs0, Xs, Zs, u) -> (dynamics, constraints)."""
        d, nx, n, nq = self.degree, self.nx, self.n, model.n_q
        T = self.task.target_time
        xs0 = ca.SX.sym("xs0", nx)
        Xs = ca.SX.sym("Xs", nx, d)
        Zs = ca.SX.sym("Zs", n, d)
        u = ca.SX.sym("u", n)
        xsc = ca.DM(self.xscale)
        inv_m = ca.DM(1.0 / model.mass)
        p = ca.SX.sym("p", n)
        acc = inv_m * (model.force + ca.mtimes(model.jacobian.T, p))
        f = ca.Function("f", [model.q, model.v, model.a, p], [ca.vertcat(model.v, acc)])
        vel = ca.Function("vel", [model.q, model.v], [ca.mtimes(model.jacobian, model.v)])
        pos = ca.Function("pos", [model.q], [model.areas - ca.DM(model.target_area)])
        h_scaled = self.h / T
        pts = [xs0] + [Xs[:, j] for j in range(d)]
        dyn, alg = [], []
        for j in range(d):
            xp = sum(float(self.C[r, j]) * pts[r] for r in range(d + 1)) / h_scaled
            xj = Xs[:, j] * xsc
            q, v = xj[:nq], xj[nq:]
            dyn.append(xp - f(q, v, u, Zs[:, j] * self.pscale) * T / xsc)
            if j < d - 1:
                alg.append(vel(q, v) * (T / self.area_scale))
            else:
                alg.append(pos(q) / self.area_scale)
        return ca.Function(
            "interval", [xs0, Xs, Zs, u], [ca.vertcat(*dyn), ca.vertcat(*alg)], ["xs0", "Xs", "Zs", "u"], ["dyn", "alg"]
        )

    def _task_constraints(self, model: ArmModel, X_end: ca.MX) -> tuple[ca.MX, np.ndarray, np.ndarray]:
        """Task constraints on the (scaled) mesh-point states X_end (nx, N): g, lbg, ubg."""
        task = self.task
        t0, t1 = task.window
        idx = [k for k in range(1, self.N + 1) if t0 - 1e-9 <= self.mesh_times[k] <= t1 + 1e-9]
        k_T = int(round(t0 / self.h))
        xsc = ca.DM(self.xscale)
        S_fn = straightness_function(model)
        x = ca.SX.sym("x", self.nx)
        if task.kind in ("hold", "rest"):
            g_S = ca.Function("gS", [x], [(S_fn(x * xsc) - task.threshold) / (1.0 - task.threshold)])
            picks = idx if task.kind == "hold" else [k_T]
            g = [g_S.map(len(picks))(X_end[:, [k - 1 for k in picks]]).T]
            lb, ub = [np.zeros(len(picks))], [np.full(len(picks), np.inf)]
            if task.kind == "rest":
                xr = x * xsc
                ke = 0.5 * ca.sum1(ca.DM(model.mass) * xr[model.n_q :] ** 2)
                g.append(ca.Function("ke", [x], [ke / task.kinetic_bound])(X_end[:, k_T - 1]))
                lb.append([-np.inf])
                ub.append([1.0])
            return ca.vertcat(*g), np.concatenate(lb), np.concatenate(ub)
        px, py = model.points((x * xsc)[: model.n_q])
        tip = ca.vertcat(0.5 * (px[-2] + px[-1]), 0.5 * (py[-2] + py[-1]))
        dist2 = ca.sumsqr(tip - ca.DM(list(task.target))) / task.tolerance**2
        gp = ca.Function("gp", [x], [dist2])
        g = gp.map(len(idx))(X_end[:, [k - 1 for k in idx]]).T
        return g, np.full(len(idx), -np.inf), np.ones(len(idx))

    def _build(self, smoothing: float):
        if smoothing in self._nlp_cache:
            return self._nlp_cache[smoothing]
        model = self.model(smoothing)
        d, nx, n, N, K = self.degree, self.nx, self.n, self.N, self.n_controls
        F = self._interval_function(model).map(N, "thread", 2)
        U = ca.MX.sym("U", n, K)
        X = ca.MX.sym("X", nx, d * N)
        Z = ca.MX.sym("Z", n, d * N)
        x0s = ca.DM(self._x0() / self.xscale)
        X_end = X[:, d - 1 :: d]  # (nx, N): the state at each mesh point 1..N
        X_start = ca.horzcat(x0s, X_end[:, : N - 1])
        U_mesh = U[:, np.repeat(np.arange(K), self.mesh).tolist()]
        dyn, alg = F(X_start, X, Z, U_mesh)
        g_task, lbt, ubt = self._task_constraints(model, X_end)
        w = ca.vertcat(ca.vec(U), ca.vec(X), ca.vec(Z))
        W = ca.DM(self.weights)
        if self.objective.kind == "squared":
            J = self.dt * ca.sum2(ca.mtimes(W.T, U**2))
        else:
            J = self.dt * ca.sum2(ca.mtimes(W.T, U))
        g = ca.vertcat(ca.vec(dyn), ca.vec(alg), g_task)
        n_eq = dyn.numel() + alg.numel()
        lbg = np.concatenate([np.zeros(n_eq), lbt])
        ubg = np.concatenate([np.zeros(n_eq), ubt])
        n_u = n * K
        lbx = np.concatenate([np.zeros(n_u), np.full(w.numel() - n_u, -np.inf)])
        ubx = np.concatenate([np.ones(n_u), np.full(w.numel() - n_u, np.inf)])
        built = (w, J, g, lbg, ubg, lbx, ubx, n_eq, (U, X, Z))
        self._nlp_cache[smoothing] = built
        return built

    def _x0(self) -> np.ndarray:
        m = self.model(0.0)
        return np.concatenate([m.q0, np.zeros(m.n_q)])

    # ------------------------------------------------------------------ start
    def collocation_times(self) -> np.ndarray:
        """Times of the collocation points, mesh interval by mesh interval (N d,) [s]."""
        return (self.mesh_times[:-1, None] + self.h * self.tau[None, 1:]).ravel()

    def initial_guess(self, a: np.ndarray, smoothing: float = 0.0, rtol: float = 1e-8) -> np.ndarray:
        """w from a plain IDAS simulation of field a (K x n), sampled at the collocation points,
        with its consistent pressures; sets the pressure scale from them."""
        model = self.model(smoothing)
        a = np.asarray(a, dtype=float)
        form = build_dae(model, PiecewiseConstantActivation(self.t_grid[:-1], a))
        d, N = self.degree, self.N
        times = self.collocation_times().reshape(N, d)
        x = self._x0()
        Xs, Zs = [], []
        # max_num_steps: IDAS's default (500 steps per output time) ended the M = 12 start of the
        # 4-segment optimum with IDA_TOO_MUCH_WORK (measured)
        opts = {"reltol": rtol, "abstol": 1e-10, "calc_ic": True, "max_num_steps": 100000}
        for k in range(self.n_controls):
            rows = times[k * self.mesh : (k + 1) * self.mesh].ravel()
            integ = ca.integrator(f"start_{k}", "idas", form.dae, float(self.t_grid[k]), rows.tolist(), opts)
            z0 = np.asarray(form.pressure(self.t_grid[k], x, ca.DM(0, 1), a[k])).ravel()
            out = integ(x0=x, z0=z0, p=ca.DM(0, 1), u=a[k])
            xf, zf = np.asarray(out["xf"]), np.asarray(out["zf"])
            Xs.append(xf)
            Zs.append(zf)
            x = xf[:, -1]
        X = np.hstack(Xs)
        Z = np.hstack(Zs)
        self.pscale = float(max(np.sqrt(np.mean(Z**2)), 1e-6))
        self._nlp_cache.clear()  # the scaled pressures changed
        return np.concatenate(
            [a.T.ravel(order="F"), (X / self.xscale[:, None]).ravel(order="F"), (Z / self.pscale).ravel(order="F")]
        )

    def field_of(self, w: np.ndarray) -> np.ndarray:
        n_u = self.n * self.n_controls
        return np.clip(np.asarray(w[:n_u]).reshape(self.n_controls, self.n), 0.0, 1.0)

    def mesh_states(self, w: np.ndarray) -> np.ndarray:
        n_u = self.n * self.n_controls
        X = np.asarray(w[n_u : n_u + self.nx * self.degree * self.N]).reshape(self.degree * self.N, self.nx).T
        ends = X[:, self.degree - 1 :: self.degree] * self.xscale[:, None]
        return np.vstack([self._x0()[None, :], ends.T])

    # ------------------------------------------------------------------ mesh refinement
    def task_row_times(self) -> np.ndarray:
        """The time [s] of each task constraint row (the mesh point it is imposed at)."""
        t0, t1 = self.task.window
        idx = [k for k in range(1, self.N + 1) if t0 - 1e-9 <= self.mesh_times[k] <= t1 + 1e-9]
        if self.task.kind == "rest":
            return np.array([t0, t0])
        return self.mesh_times[idx]

    def project(self, w: np.ndarray, smoothing: float = 0.0, tol: float = 1e-8) -> tuple[np.ndarray, str]:
        """w with its controls kept and its states and pressures solving this mesh's collocation
        equations (Newton by IPOPT on the square system, objective 0); returns (w, IPOPT status)."""
        wv, J, g, lbg, ubg, lbx, ubx, n_eq, _ = self._build(smoothing)
        n_u = self.n * self.n_controls
        lo, hi = lbx.copy(), ubx.copy()
        lo[:n_u] = hi[:n_u] = np.clip(w[:n_u], 0.0, 1.0)
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": tol}
        opts["ipopt.constr_viol_tol"] = tol  # a square system stops at this violation (default 1e-4)
        solver = ca.nlpsol("collocation_projection", "ipopt", {"x": wv, "f": 0, "g": g[:n_eq]}, opts)
        out = solver(x0=w, lbx=lo, ubx=hi, lbg=0, ubg=0)
        return np.asarray(out["x"]).ravel(), str(solver.stats().get("return_status"))

    def march(self, w: np.ndarray, smoothing: float = 0.0, tol: float = 1e-10) -> tuple[np.ndarray, str]:
        """w with its controls kept and its states and pressures solving this mesh's collocation
        equations, one mesh interval after the other (Radau IIA as a time stepper: Newton on each
        interval's 9n d equations, started from w's own values there); returns (w, status).

        The whole square system at once (:meth:`project`) can fail where this does not: measured on
        the 4-segment arm, IPOPT on the 6,480 equations of M = 12, started from a plain simulation of
        the M = 6 optimum's field, ended in ``Infeasible_Problem_Detected``."""
        model = self.model(smoothing)
        d, nx, n, N = self.degree, self.nx, self.n, self.N
        F = self._interval_function(model)
        xs0, u = ca.SX.sym("xs0", nx), ca.SX.sym("u", n)
        V = ca.SX.sym("V", nx * d + n * d)
        Xs, Zs = ca.reshape(V[: nx * d], nx, d), ca.reshape(V[nx * d :], n, d)
        dyn, alg = F(xs0, Xs, Zs, u)
        res = ca.Function("interval_residual", [V, ca.vertcat(xs0, u)], [ca.vertcat(ca.vec(dyn), ca.vec(alg))])
        newton = ca.rootfinder(
            "collocation_march", "newton", res, {"abstol": tol, "max_iter": 50, "error_on_fail": False}
        )
        searched = ca.rootfinder(
            "collocation_march_ls", "kinsol", res, {"abstol": tol, "strategy": "linesearch", "error_on_fail": False}
        )
        n_u = n * self.n_controls
        U = np.asarray(w[:n_u]).reshape(self.n_controls, n)
        X = np.asarray(w[n_u : n_u + nx * d * N]).reshape(d * N, nx).T.copy()
        Z = np.asarray(w[n_u + nx * d * N :]).reshape(d * N, n).T.copy()
        x = self._x0() / self.xscale
        for k in range(N):
            cols = slice(k * d, (k + 1) * d)
            guess = np.concatenate([X[:, cols].ravel(order="F"), Z[:, cols].ravel(order="F")])
            par = np.concatenate([x, U[k // self.mesh]])
            v = np.asarray(newton(guess, par)).ravel()
            if not newton.stats().get("success", False):  # a line search, from the last interval's end
                prev = k * d - 1
                guess = np.concatenate([np.tile(x, d), np.tile(Z[:, prev] if prev >= 0 else Z[:, 0], d)])
                v = np.asarray(searched(guess, par)).ravel()
                r = float(np.max(np.abs(np.asarray(res(v, par)))))
                if not searched.stats().get("success", False) and r > 1e3 * tol:
                    return w, f"Newton failed on mesh interval {k} (t = {self.mesh_times[k]:.4g} s, residual {r:.2g})"
            X[:, cols] = v[: nx * d].reshape(d, nx).T
            Z[:, cols] = v[nx * d :].reshape(d, n).T
            x = X[:, (k + 1) * d - 1]
        return np.concatenate([np.asarray(w[:n_u]), X.ravel(order="F"), Z.ravel(order="F")]), "Solve_Succeeded"

    def adjoint_multipliers(self, w: np.ndarray, lam_task: np.ndarray, objective_scale: float) -> np.ndarray:
        """The collocation equations' multipliers that make the Lagrangian stationary in the states
        and pressures at w, given the task constraints' multipliers: one sparse LU of the
        collocation Jacobian's transpose (the discrete adjoint). For f = effort / objective_scale."""
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla

        wv, J, g, lbg, ubg, lbx, ubx, n_eq, _ = self._build(0.0)
        n_u = self.n * self.n_controls
        fn = ca.Function("adjoint_parts", [wv], [ca.gradient(J / objective_scale, wv), ca.jacobian(g, wv)])
        grad, jac = fn(w)
        Jg = sp.csc_matrix(jac.sparse())
        rhs = np.asarray(grad).ravel()[n_u:] + Jg[n_eq:, n_u:].T @ lam_task
        return spla.splu(sp.csc_matrix(Jg[:n_eq, n_u:].T)).solve(-rhs)

    def warm_start_from(
        self, coarse: CollocationTranscription, sol: CollocationSolution, *, project: bool = True
    ) -> WarmStart:
        """The coarse solve's primal-dual point carried onto this (finer) mesh, for :meth:`solve`.

        The states are the coarse collocation polynomials evaluated at this mesh's collocation
        points (exact: they are the coarse solution's own continuous states), the pressures the
        polynomials through the coarse pressures; the controls are kept (same control grid).
        The multipliers of the collocation equations approximate the adjoint times the mesh
        step, so each new one is the multiplier of the coarse point it falls on (same Radau
        index) times h_fine / h_coarse; a task constraint keeps its multiplier where its mesh
        point is a coarse one and starts at 0 where it is new. Sets this mesh's pressure scale
        to the coarse one's, so the scaled pressures carry over.

        With ``project`` (the default) the primal point is instead made to satisfy this mesh's
        collocation equations exactly for the coarse controls (:meth:`march`, else :meth:`project`,
        started from a plain simulation of the coarse field sampled on this mesh; ``projection_status``
        says which succeeded, or where the march failed). Measured on the 4-segment
        arm (3 -> 6 mesh intervals per control interval): the interpolated polynomials violate
        the fine equations by 1.5e3 (scaled; the stiff constraint forces and fast modes), and
        IPOPT from there made steps of 1e-4 of its direction and stopped at its iteration limit.
        After a successful projection, the collocation multipliers are the discrete adjoint of
        the fine mesh (:meth:`adjoint_multipliers`, given the carried task multipliers), so that
        the Lagrangian is stationary in the states and pressures; interpolated, they left a dual
        infeasibility of 5.5 there (measured, the same transfer).
        """
        if sol.w is None or sol.lam_g is None or sol.lam_x is None:
            raise ValueError("warm_start_from: the coarse solution keeps no primal-dual point")
        if not np.allclose(coarse.t_grid, self.t_grid) or coarse.task != self.task:
            raise ParameterError("warm_start_from: the coarse mesh is for another task or control grid")
        self.pscale = float(sol.pressure_scale)
        self._nlp_cache.clear()
        dc, Nc, nx, n = coarse.degree, coarse.N, coarse.nx, coarse.n
        n_u = n * coarse.n_controls
        Xc = np.asarray(sol.w[n_u : n_u + nx * dc * Nc]).reshape(dc * Nc, nx).T
        Zc = np.asarray(sol.w[n_u + nx * dc * Nc :]).reshape(dc * Nc, n).T
        x0s = self._x0() / self.xscale
        starts = np.hstack([x0s[:, None], Xc[:, dc - 1 :: dc][:, : Nc - 1]])
        t_new = self.collocation_times()
        k_old = np.clip(((t_new - 1e-12) // coarse.h).astype(int), 0, Nc - 1)
        s_loc = (t_new - coarse.mesh_times[k_old]) / coarse.h

        def basis(nodes: np.ndarray, s: np.ndarray) -> np.ndarray:
            out = np.ones((len(s), len(nodes)))
            for r in range(len(nodes)):
                for q in range(len(nodes)):
                    if q != r:
                        out[:, r] *= (s - nodes[q]) / (nodes[r] - nodes[q])
            return out

        Bx = basis(coarse.tau, s_loc)  # (points, d + 1)
        Bz = basis(coarse.tau[1:], s_loc)
        X = np.empty((nx, len(t_new)))
        Z = np.empty((n, len(t_new)))
        for i, k in enumerate(k_old):
            nodes_x = np.hstack([starts[:, [k]], Xc[:, k * dc : (k + 1) * dc]])
            X[:, i] = nodes_x @ Bx[i]
            Z[:, i] = Zc[:, k * dc : (k + 1) * dc] @ Bz[i]
        w = np.concatenate([np.asarray(sol.w[:n_u]), X.ravel(order="F"), Z.ravel(order="F")])
        # multipliers: the coarse point of the same Radau index in the coarse interval that holds
        # the fine one (nearest index when the degrees differ), scaled by the step ratio
        d = self.degree
        j_new = np.tile(np.arange(d), self.N)
        j_old = np.rint(j_new * (dc - 1) / max(d - 1, 1)).astype(int) if dc != d else j_new
        k_fine = np.clip(((self.mesh_times[:-1] + 0.5 * self.h) // coarse.h).astype(int), 0, Nc - 1)
        k_pt = np.repeat(k_fine, d)
        ratio = self.h / coarse.h
        n_dyn_c, n_alg_c = nx * dc * Nc, n * dc * Nc
        lam_dyn_c = np.asarray(sol.lam_g[:n_dyn_c]).reshape(Nc, dc, nx)
        lam_alg_c = np.asarray(sol.lam_g[n_dyn_c : n_dyn_c + n_alg_c]).reshape(Nc, dc, n)
        lam_task_c = np.asarray(sol.lam_g[n_dyn_c + n_alg_c :])
        # velocity-form rows stay velocity-form rows, position rows position rows
        j_alg = np.where(j_new == d - 1, dc - 1, np.minimum(j_old, dc - 2) if dc > 1 else 0)
        lam_dyn = ratio * lam_dyn_c[k_pt, j_old]
        lam_alg = ratio * lam_alg_c[k_pt, j_alg]
        t_task_c, t_task = coarse.task_row_times(), self.task_row_times()
        lam_task = np.zeros(len(t_task))
        for i, t in enumerate(t_task):
            hit = np.flatnonzero(np.abs(t_task_c - t) < 1e-9 * max(1.0, t))
            if hit.size:
                lam_task[i] = lam_task_c[hit[0] if self.task.kind != "rest" else i]
        lam_g = np.concatenate([lam_dyn.ravel(), lam_alg.ravel(), lam_task])
        lam_x = np.concatenate([np.asarray(sol.lam_x[:n_u]), np.zeros(len(w) - n_u)])
        if project:
            try:
                w_sim = self.initial_guess(self.field_of(w))  # sets this mesh's pressure scale
            except RuntimeError as exc:  # the plain simulation failed: keep the interpolated point
                self.projection_status = f"simulation failed: {str(exc).splitlines()[-1][:120]}"
                return WarmStart(w, lam_g, lam_x, float(sol.objective_scale))
            w, self.projection_status = self.march(w_sim)
            if self.projection_status != "Solve_Succeeded":  # the whole system at once, as a last resort
                march_status = self.projection_status
                w, self.projection_status = self.project(w_sim)
                self.projection_status += f" (after the march: {march_status})"
            if not self.projection_status.startswith(("Solve_Succeeded", "Feasible_Point_Found")):
                w = w_sim  # IPOPT's last iterate of a failed projection is no better a start
            else:
                lam_g[: len(lam_dyn.ravel()) + len(lam_alg.ravel())] = self.adjoint_multipliers(
                    w, lam_task, float(sol.objective_scale)
                )
        return WarmStart(w, lam_g, lam_x, float(sol.objective_scale))

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        start_field: np.ndarray,
        *,
        smoothing: tuple[float, ...] = (0.05, 0.0),
        tol: float = 1e-6,
        constr_viol_tol: float = 1e-8,
        max_iter: int = 300,
        print_level: int = 0,
        reduced_hessian: bool = True,
        progress=None,
        expand: bool = True,
        mu_strategy: str = "adaptive",
        nlp_scaling: str = "gradient-based",
        warm: WarmStart | None = None,
        warm_mu_init: float = 1e-6,
        ipopt_options: dict[str, Any] | None = None,
    ) -> CollocationSolution:
        """IPOPT with exact Hessian, one stage per smoothing value, each warm-started from the last.

        ``warm``: a primal-dual point on this mesh (:meth:`warm_start_from`, a coarser solve
        interpolated); then ``start_field`` is not simulated and the first stage is warm-started too,
        with barrier parameter ``warm_mu_init``. ``ipopt_options``: more IPOPT options (without the
        ``ipopt.`` prefix), e.g. for a trial.
        """
        start = time.perf_counter()
        if warm is None:
            w0 = self.initial_guess(start_field, smoothing[0])
            lam_g0 = lam_x0 = None
            e_ref = max(field_effort(self.t_grid, self.field_of(w0), self.objective), 1e-6)
        else:
            w0, lam_g0, lam_x0, e_ref = warm.w, warm.lam_g, warm.lam_x, warm.objective_scale

        def build(eps: float) -> NLP:
            w, J, g, lbg, ubg, lbx, ubx, _, _ = self._build(eps)
            return NLP(w, J, g, lbg, ubg, lbx, ubx)

        run = run_stages(
            build,
            w0,
            smoothing,
            effort_of=lambda x: field_effort(self.t_grid, self.field_of(x), self.objective),
            name="collocation",
            tol=tol,
            constr_viol_tol=constr_viol_tol,
            max_iter=max_iter,
            print_level=print_level,
            progress=progress,
            ipopt_options={"mu_strategy": mu_strategy, "nlp_scaling_method": nlp_scaling, **(ipopt_options or {})},
            solver_options={"expand": expand},
            lam_g0=lam_g0,
            lam_x0=lam_x0,
            objective_scale=e_ref,
            warm_mu_init=warm_mu_init,
            primal_warm=warm is not None,
        )
        w0, lam_g, lam_x, stages = run.w, run.lam_g, run.lam_x, run.stages
        w, J, g, lbg, ubg, lbx, ubx, n_eq, _ = self._build(smoothing[-1])
        jac_nnz = ca.Function("jg", [w], [ca.jacobian(g, w)]).sparsity_out(0).nnz()
        result = CollocationSolution(
            ipopt_status=run.ipopt_status,
            t_grid=self.t_grid,
            activation=self.field_of(w0),
            effort=field_effort(self.t_grid, self.field_of(w0), self.objective),
            iterations=run.iterations,
            mesh_times=self.mesh_times,
            mesh_states=self.mesh_states(w0),
            kkt_error=run.kkt_error,
            constraint_violation=run.constraint_violation,
            stages=stages,
            size={"variables": int(w.numel()), "constraints": int(g.numel()), "jacobian_nonzeros": int(jac_nnz)},
            w=w0,
            lam_g=lam_g,
            lam_x=lam_x,
            objective_scale=e_ref,
            pressure_scale=self.pscale,
        )
        if reduced_hessian:
            result.reduced_hessian_min_eig = self.reduced_hessian_min_eig(smoothing[-1], w0, lam_g, lam_x, e_ref)
        result.wall_time = time.perf_counter() - start
        return result

    def reduced_hessian_min_eig(
        self, smoothing: float, w0: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray, e_ref: float | None = None
    ) -> float:
        """Smallest eigenvalue of the Lagrangian's Hessian on the null space of the active constraints.

        The equality constraints (collocation) determine the states from the controls, so the
        null space is spanned by the free controls' directions with the states following
        (dX/du = -J_X^{-1} J_u, one sparse LU); active task constraints are projected out
        of that space. Controls at a bound (|lam_x| > 0) are fixed.
        """
        import scipy.linalg as sla
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla

        w, J, g, lbg, ubg, lbx, ubx, n_eq, _ = self._build(smoothing)
        lam = ca.MX.sym("lam", g.numel())
        Lag = J + ca.dot(lam, g)  # the objective scale does not change the sign of eigenvalues; f unscaled here
        Hf = ca.Function("H", [w, lam], [ca.hessian(Lag, w)[0], ca.jacobian(g, w)])
        if e_ref is None:
            e_ref = max(field_effort(self.t_grid, self.field_of(w0), self.objective), 1e-6)
        Hd, Jd = Hf(w0, lam_g * e_ref)  # IPOPT's multipliers are for f / e_ref
        H = sp.csc_matrix(Hd.sparse()) if hasattr(Hd, "sparse") else sp.csc_matrix(np.asarray(Hd))
        Jg = sp.csr_matrix(Jd.sparse()) if hasattr(Jd, "sparse") else sp.csr_matrix(np.asarray(Jd))
        n_u = self.n * self.n_controls
        Jeq = Jg[:n_eq]
        Ju, Jx = Jeq[:, :n_u].toarray(), sp.csc_matrix(Jeq[:, n_u:])
        free = np.flatnonzero(np.abs(lam_x[:n_u]) < 1e-6 * max(1.0, np.abs(lam_x).max()))
        if free.size == 0:
            return math.nan
        dX = -spla.splu(Jx).solve(Ju[:, free])
        Zm = np.zeros((w.numel(), free.size))
        Zm[free, np.arange(free.size)] = 1.0
        Zm[n_u:, :] = dX
        active = np.flatnonzero(np.abs(lam_g[n_eq:]) > 1e-8 * max(1.0, np.abs(lam_g[n_eq:]).max()))
        if active.size:
            A = Jg[n_eq:][active] @ Zm
            ns = sla.null_space(np.atleast_2d(A))
            Zm = Zm @ ns
        if Zm.shape[1] == 0:
            return math.nan
        R = Zm.T @ (H @ Zm)
        return float(np.linalg.eigvalsh(0.5 * (R + R.T)).min())


WARM_IPOPT_OPTIONS = {"mumps_pivtol": 1e-4, "mumps_pivtolmax": 0.1}
"""IPOPT options of a warm-started finer mesh. Measured (4-segment arm, M = 3 -> 6): with MUMPS's
default pivot tolerance (1e-6) IPOPT's inertia test asked for a Hessian regularisation of 1e3-1e11
although the reduced Hessian was positive (+0.19), and it crawled (stopped after 40-180 iterations
at a dual infeasibility of 3.7e-3); with 1e-4 it needed no regularisation and converged in 52."""


def refinement_path(mesh: int, coarsest: int = 3) -> tuple[int, ...]:
    """The meshes of a continuation ending at ``mesh``: halved while even and not below ``coarsest``
    (12 -> (3, 6, 12), 8 -> (4, 8), 3 -> (3,))."""
    path = [mesh]
    while path[-1] % 2 == 0 and path[-1] // 2 >= coarsest:
        path.append(path[-1] // 2)
    return tuple(reversed(path))


class MeshContinuation:
    """Collocation on a fine mesh reached by continuation over meshes (:func:`refinement_path`).

    The coarsest mesh is solved from a simulated start field with the smoothing continuation;
    each finer mesh starts from the previous optimum's primal-dual point interpolated onto it
    (:meth:`CollocationTranscription.warm_start_from`) and is solved with the exact model only.
    A fine mesh is never started cold: measured on the 4-segment arm, a cold start at 8 mesh
    intervals per control interval ends in IPOPT's restoration (docs/optimal_control.md).
    Same interface as :class:`CollocationTranscription` for :func:`.free_form_task.solve_task`.
    """

    method = "collocation"

    def __init__(
        self,
        task: Task,
        params: ArmParameters,
        *,
        objective: Objective | None = None,
        grid: ControlGrid | None = None,
        mesh: int = 12,
        degree: int = 3,
        coarsest: int = 3,
    ) -> None:
        self.task, self.params, self.objective, self.grid, self.degree = task, params, objective, grid, degree
        self.meshes = refinement_path(mesh, coarsest)
        first = CollocationTranscription(
            task, params, objective=objective, grid=grid, mesh=self.meshes[0], degree=degree
        )
        self.levels = [first] + [
            CollocationTranscription(
                task, params, objective=objective, grid=grid, mesh=m, degree=degree, models=first.built_models
            )
            for m in self.meshes[1:]
        ]
        self.final = self.levels[-1]
        self.mesh, self.t_grid, self.h = self.final.mesh, self.final.t_grid, self.final.h

    def model(self, smoothing: float) -> ArmModel:
        return self.final.model(smoothing)

    def solve(
        self, start_field: np.ndarray, *, smoothing: tuple[float, ...] = (0.05, 0.0), reduced_hessian: bool = True, **kw
    ) -> CollocationSolution:
        """The continuation; the result is the finest mesh's, with every level's stages (key ``mesh``)."""
        start = time.perf_counter()
        stages: list[dict[str, Any]] = []
        iterations = 0
        sol: CollocationSolution | None = None
        prev: CollocationTranscription | None = None
        for level in self.levels:
            last = level is self.final
            if sol is None:
                sol = level.solve(start_field, smoothing=smoothing, reduced_hessian=reduced_hessian and last, **kw)
            else:
                assert prev is not None
                warm = level.warm_start_from(prev, sol)
                sol = level.solve(
                    None,
                    smoothing=(smoothing[-1],),
                    warm=warm,
                    reduced_hessian=reduced_hessian and last,
                    ipopt_options=WARM_IPOPT_OPTIONS,
                    **kw,
                )
            stages += [{**st, "mesh": level.mesh} for st in sol.stages]
            iterations += sol.iterations
            prev = level
        assert sol is not None
        sol.stages, sol.iterations, sol.wall_time = stages, iterations, time.perf_counter() - start
        return sol

    def doubled(self, sol: CollocationSolution, **kw) -> CollocationSolution:
        """The same problem on twice the final mesh, warm-started from ``sol`` (the mesh check)."""
        finer = CollocationTranscription(
            self.task,
            self.params,
            objective=self.objective,
            grid=self.grid,
            mesh=2 * self.mesh,
            degree=self.degree,
            models=self.final.built_models,
        )
        warm = finer.warm_start_from(self.final, sol)
        kw.setdefault("smoothing", (0.0,))
        return finer.solve(None, warm=warm, reduced_hessian=False, ipopt_options=WARM_IPOPT_OPTIONS, **kw)
