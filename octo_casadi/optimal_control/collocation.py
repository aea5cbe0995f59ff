"""Direct collocation of the free-form problem: Radau IIA on the arm's DAE, scaled, exact Hessian.

The transcription of a :class:`~octo_casadi.optimal_control.task.Task` (what must hold), an
:class:`~octo_casadi.optimal_control.task.Objective` and a
:class:`~octo_casadi.optimal_control.task.ControlGrid` into one sparse NLP for IPOPT:

* **Mesh.** Every control interval (length dt) is cut into ``mesh`` equal mesh intervals of
  length h (or the mesh is given, ``mesh_times``, e.g. :func:`graded_mesh_times`); on each, the
  state x = (q, v) and the pressures p are collocated at the ``degree`` Radau IIA points
  (degree 3: order 5 for the differential states). The last Radau point is the interval's end,
  so continuity is built in: it is the next interval's start.
* **The DAE, without drift gains.** At every collocation point q' = v and
  M v' = f(q, v, a) + G(q)^T p (Y05 Eq. 1). The area constraints s(q) = s_c are imposed at
  position level at every mesh point (the last Radau point) and in their velocity form
  G(q) v = 0 at the interior points: as many equations as pressures, so the system is square,
  and no Baumgarte gain (stiff, k_p ~ 1e4-1e6 1/s^2 in the simulator) enters the NLP. That is
  the default form; :data:`CONSTRAINT_FORMS` lists the others (measured alike on the 4-segment
  arm, docs/optimal_control.md).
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
the field at rtol 1e-8 over the task window and beyond it. Warm starts from a coarser mesh are in
:mod:`.warm_start`, the continuation over meshes in :mod:`.mesh_continuation`.

Why one module of about 530 lines (the package keeps modules under about 400): the NLP's
statement (mesh, scaling, residuals, task rows) and its solve and reduced Hessian share every
index of the decision vector, and read together.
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
from .stages import NLP, free_variables, objective_scale_of, projected_min_eig, run_stages
from .task import ControlGrid, Objective, Task, field_effort
from .warm_start import WARM_IPOPT_OPTIONS, WarmStart, WarmStarting

__all__ = [
    "CONSTRAINT_FORMS",
    "WARM_IPOPT_OPTIONS",
    "CollocationSolution",
    "CollocationTranscription",
    "WarmStart",
    "graded_mesh_times",
    "radau_matrices",
]

CONSTRAINT_FORMS = ("mixed", "index3", "ggl")
"""How the area constraints s(q) = s_c enter the Radau equations (``CollocationTranscription(constraints=...)``):

* ``mixed``: s(q) = s_c at each mesh point (the last Radau point), G(q) v = 0 at the interior points;
* ``index3``: s(q) = s_c at every collocation point, the pressures its multipliers (Radau IIA on the
  index-3 DAE, Hairer & Wanner, Solving ODEs II, ch. VII.4);
* ``ggl``: q' = v + G(q)^T mu with both s(q) = s_c and G(q) v = 0 at every collocation point, mu an
  extra algebraic variable (the stabilised index-2 form of Gear, Gupta & Leimkuhler 1985).
"""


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


def graded_mesh_times(
    t_grid: np.ndarray, mesh: int, fine: int, layer: int, fine_after: float | None = None
) -> np.ndarray:
    """Mesh times [s] of a graded mesh: each control interval of ``t_grid`` cut into ``mesh`` equal
    steps, of which the first ``layer`` after every switch (the boundary layer where the arm's
    fast modes ring) and every step from ``fine_after`` [s] on (e.g. the hold window) are cut
    again into ``fine`` equal steps. Every mesh time is a multiple of dt / (mesh fine)."""
    for name, value, low in (("mesh", mesh, 1), ("fine", fine, 1), ("layer", layer, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= 200:
            raise ParameterError(f"{name} = {value!r} is out of range: use an integer in [{low}, 200]")
    t_grid = np.asarray(t_grid, dtype=float)
    times = [float(t_grid[0])]
    for t0, t1 in zip(t_grid[:-1], t_grid[1:], strict=True):
        h = (t1 - t0) / mesh
        for i in range(mesh):
            a = t0 + i * h
            cut = fine if i < layer or (fine_after is not None and a >= fine_after - 1e-12) else 1
            times += [a + (j + 1) * h / cut for j in range(cut)]
    return np.array(times)


def _checked_mesh_times(mesh_times: np.ndarray, t_grid: np.ndarray) -> np.ndarray:
    times = np.asarray(mesh_times, dtype=float).ravel()
    ok = times.size >= 2 and np.all(np.diff(times) > 0) and abs(times[0] - t_grid[0]) < 1e-12
    ok = ok and abs(times[-1] - t_grid[-1]) < 1e-9 and all(np.min(np.abs(times - t)) < 1e-9 for t in t_grid)
    if not ok:
        raise ParameterError(
            "mesh_times: use increasing times from 0 to the end of the task window that include every control switch"
        )
    return times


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


class CollocationTranscription(WarmStarting):
    """The NLP of a task on a mesh; :meth:`solve` runs IPOPT (with continuation over the smoothing).

    Parameters
    ----------
    task, objective, grid : the problem (``octo_casadi.optimal_control.task``).
    params : the arm; its force-velocity smoothing is overridden stage by stage.
    mesh : mesh intervals per control interval (>= 1).
    degree : Radau IIA points per mesh interval (3 or more).
    constraints : how the area constraints are imposed, one of :data:`CONSTRAINT_FORMS`.
    mesh_times : a mesh of its own [s] (e.g. :func:`graded_mesh_times`) instead of ``mesh`` equal
        steps per control interval: increasing, from 0 to the window's end, through every control
        switch, every time a multiple of the shortest step.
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
        constraints: str = "mixed",
        mesh_times: np.ndarray | None = None,
    ) -> None:
        if isinstance(mesh, bool) or not isinstance(mesh, int) or not 1 <= mesh <= 200:
            raise ParameterError(f"mesh = {mesh!r} is out of range: use an integer in [1, 200] (per control interval)")
        if isinstance(degree, bool) or not isinstance(degree, int) or not 3 <= degree <= 9:
            raise ParameterError(f"degree = {degree!r} is out of range: use an integer in [3, 9]")
        if constraints not in CONSTRAINT_FORMS:
            raise ParameterError(
                f"constraints = {constraints!r} is not allowed: use one of {', '.join(CONSTRAINT_FORMS)}"
            )
        if params.perturbation.kind != "none":
            raise ParameterError("free-form collocation: an external perturbation is not supported (perturbation.kind)")
        self.task, self.params = task, params
        self.objective = objective or Objective()
        self.grid = grid or ControlGrid()
        self.mesh, self.degree, self.constraints = mesh, degree, constraints
        self.t_grid = self.grid.times(task)
        self.n_controls = len(self.t_grid) - 1
        self.dt = float(self.t_grid[1] - self.t_grid[0])
        if mesh_times is None:
            self.mesh_times = (self.dt / mesh) * np.arange(self.n_controls * mesh + 1)
        else:
            self.mesh_times = _checked_mesh_times(mesh_times, self.t_grid)
        self.N = len(self.mesh_times) - 1
        # a uniform mesh keeps h = dt / mesh exactly (np.diff of the times differs from it by ulps)
        self.steps = np.diff(self.mesh_times) if mesh_times is not None else np.full(self.N, self.dt / mesh)
        """The length of each mesh interval (N,) [s]."""
        self.h = float(self.steps.min())
        """The shortest mesh step [s]; every mesh time is a multiple of it (the plain simulation's output step)."""
        if not np.allclose(self.mesh_times / self.h, np.rint(self.mesh_times / self.h), rtol=0, atol=1e-6):
            raise ParameterError("mesh_times: every mesh time must be a multiple of the shortest step")
        self.control_of = np.clip(np.searchsorted(self.t_grid, self.mesh_times[:-1] + 1e-12, "right") - 1, 0, None)
        """The control interval of each mesh interval (N,)."""
        self.tau, self.C = radau_matrices(degree)
        self.built_models: dict[float, ArmModel] = {} if models is None else models  # shared by a mesh continuation
        self._nlp_cache: dict[float, tuple] = {}
        self.projection_status = ""
        """IPOPT status of the last warm start's projection (:meth:`warm_start_from`)."""
        self.march_continued: list[int] = []
        """The mesh intervals the last :meth:`march` solved by its continuation in the step."""
        base = self.model(0.0)
        self.n = base.n_segments
        self.nz = 2 * self.n if constraints == "ggl" else self.n
        """Algebraic variables per collocation point: the pressures (and the GGL multipliers)."""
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

    def _interval_function(self, model: ArmModel, variable_step: bool = False) -> ca.Function:
        """Scaled residuals of one mesh interval: (xs0, Xs, Zs, u) -> (dynamics, constraints).

        With ``variable_step`` the step is a fifth input, hs = h' / T* (each mesh interval's own,
        or the march's continuation in the step); otherwise it is this mesh's first step (every
        step, on a uniform mesh). Zs holds the scaled pressures p / pscale (rows 0..n-1) and, for
        ``constraints = "ggl"``, the scaled stabilising multipliers mu (rows n..2n-1,
        mu = mu_s L / (T G_s) [1/s] with G_s = s_c / L the size of G)."""
        d, nx, n, nq = self.degree, self.nx, self.n, model.n_q
        T, form = self.task.target_time, self.constraints
        xs0 = ca.SX.sym("xs0", nx)
        Xs = ca.SX.sym("Xs", nx, d)
        Zs = ca.SX.sym("Zs", self.nz, d)
        u = ca.SX.sym("u", n)
        xsc = ca.DM(self.xscale)
        p = ca.SX.sym("p", n)
        acc = model.inverse_mass(model.force + ca.mtimes(model.jacobian.T, p))
        f = ca.Function("f", [model.q, model.v, model.a, p], [ca.vertcat(model.v, acc)])
        vel = ca.Function("vel", [model.q, model.v], [ca.mtimes(model.jacobian, model.v)])
        pos = ca.Function("pos", [model.q], [model.areas - ca.DM(model.target_area)])
        mu = ca.SX.sym("mu", n)
        # the GGL term G^T mu in scaled units: (G L / s_c)^T mu_s, in L / T per scaled time
        drift = ca.Function("drift", [model.q, mu], [ca.mtimes(model.jacobian.T, mu) * (self.L / self.area_scale)])
        h_scaled = ca.SX.sym("hs") if variable_step else float(self.steps[0]) / T
        pts = [xs0] + [Xs[:, j] for j in range(d)]
        dyn, alg = [], []
        for j in range(d):
            xp = sum(float(self.C[r, j]) * pts[r] for r in range(d + 1)) / h_scaled
            xj = Xs[:, j] * xsc
            q, v = xj[:nq], xj[nq:]
            rhs = f(q, v, u, Zs[:n, j] * self.pscale) * T / xsc
            if form == "ggl":
                rhs = rhs + ca.vertcat(drift(q, Zs[n:, j]), ca.DM.zeros(nq))
            dyn.append(xp - rhs)
            if form == "ggl":
                alg.append(ca.vertcat(pos(q) / self.area_scale, vel(q, v) * (T / self.area_scale)))
            elif form == "index3" or j == d - 1:
                alg.append(pos(q) / self.area_scale)
            else:
                alg.append(vel(q, v) * (T / self.area_scale))
        ins, names = [xs0, Xs, Zs, u], ["xs0", "Xs", "Zs", "u"]
        if variable_step:
            ins, names = [*ins, h_scaled], [*names, "hs"]
        return ca.Function("interval", ins, [ca.vertcat(*dyn), ca.vertcat(*alg)], names, ["dyn", "alg"])

    def task_constraints(self, model: ArmModel, X_end: ca.MX) -> tuple[ca.MX, np.ndarray, np.ndarray]:
        """Task constraints on the (scaled) mesh-point states X_end (nx, N): g, lbg, ubg."""
        task = self.task
        t0, t1 = task.window
        idx = [k for k in range(1, self.N + 1) if t0 - 1e-9 <= self.mesh_times[k] <= t1 + 1e-9]
        k_T = int(np.argmin(np.abs(self.mesh_times - t0)))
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

    def build_nlp(self, smoothing: float):
        """The NLP at force-velocity smoothing eps (cached): (w, J, g, lbg, ubg, lbx, ubx, n_eq, mesh function)."""
        if smoothing in self._nlp_cache:
            return self._nlp_cache[smoothing]
        model = self.model(smoothing)
        d, nx, n, N, K = self.degree, self.nx, self.n, self.N, self.n_controls
        F = self._interval_function(model, variable_step=True).map(N, "thread", 2)
        U = ca.MX.sym("U", n, K)
        X = ca.MX.sym("X", nx, d * N)
        Z = ca.MX.sym("Z", self.nz, d * N)
        x0s = ca.DM(self.initial_state() / self.xscale)
        X_end = X[:, d - 1 :: d]  # (nx, N): the state at each mesh point 1..N
        X_start = ca.horzcat(x0s, X_end[:, : N - 1])
        U_mesh = U[:, self.control_of.tolist()]
        dyn, alg = F(X_start, X, Z, U_mesh, ca.DM(self.steps[None, :] / self.task.target_time))
        g_task, lbt, ubt = self.task_constraints(model, X_end)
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

    def initial_state(self) -> np.ndarray:
        """The arm's state at t = 0 (q0 and zero velocities; unscaled, the model's order)."""
        m = self.model(0.0)
        return np.concatenate([m.q0, np.zeros(m.n_q)])

    # ------------------------------------------------------------------ start
    def collocation_times(self) -> np.ndarray:
        """Times of the collocation points, mesh interval by mesh interval (N d,) [s]."""
        return (self.mesh_times[:-1, None] + self.steps[:, None] * self.tau[None, 1:]).ravel()

    def initial_guess(self, a: np.ndarray, smoothing: float = 0.0, rtol: float = 1e-8) -> np.ndarray:
        """w from a plain IDAS simulation of field a (K x n), sampled at the collocation points,
        with its consistent pressures; sets the pressure scale from them."""
        model = self.model(smoothing)
        a = np.asarray(a, dtype=float)
        form = build_dae(model, PiecewiseConstantActivation(self.t_grid[:-1], a))
        d, N = self.degree, self.N
        times = self.collocation_times().reshape(N, d)
        x = self.initial_state()
        Xs, Zs = [], []
        # max_num_steps: IDAS's default (500 steps per output time) ended the M = 12 start of the
        # 4-segment optimum with IDA_TOO_MUCH_WORK (measured)
        opts = {"reltol": rtol, "abstol": 1e-10, "calc_ic": True, "max_num_steps": 100000}
        for k in range(self.n_controls):
            rows = times[self.control_of == k].ravel()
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
        Z = np.vstack([Z, np.zeros((self.nz - self.n, Z.shape[1]))])  # GGL: mu = 0 on the exact motion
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
        return np.vstack([self.initial_state()[None, :], ends.T])

    # ------------------------------------------------------------------ mesh refinement
    def task_row_times(self) -> np.ndarray:
        """The time [s] of each task constraint row (the mesh point it is imposed at)."""
        t0, t1 = self.task.window
        idx = [k for k in range(1, self.N + 1) if t0 - 1e-9 <= self.mesh_times[k] <= t1 + 1e-9]
        if self.task.kind == "rest":
            return np.array([t0, t0])
        return self.mesh_times[idx]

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
        objective_scale: float | None = None,
    ) -> CollocationSolution:
        """IPOPT with exact Hessian, one stage per smoothing value, each warm-started from the last.

        ``warm``: a primal-dual point on this mesh (:meth:`warm_start_from`, a coarser solve
        interpolated); then ``start_field`` is not simulated and the first stage is warm-started too,
        with barrier parameter ``warm_mu_init``. ``ipopt_options``: more IPOPT options (without the
        ``ipopt.`` prefix), e.g. for a trial. ``objective_scale`` [s] (a cold start): IPOPT
        minimises effort / objective_scale; None: the start's own effort (:func:`~.stages.objective_scale_of`).
        """
        start = time.perf_counter()
        if warm is None:
            w0 = self.initial_guess(start_field, smoothing[0])
            lam_g0 = lam_x0 = None
            e_ref = objective_scale_of(field_effort(self.t_grid, self.field_of(w0), self.objective), objective_scale)
        else:
            w0, lam_g0, lam_x0, e_ref = warm.w, warm.lam_g, warm.lam_x, warm.objective_scale

        def build(eps: float) -> NLP:
            w, J, g, lbg, ubg, lbx, ubx, _, _ = self.build_nlp(eps)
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
        w, J, g, lbg, ubg, lbx, ubx, n_eq, _ = self.build_nlp(smoothing[-1])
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
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla

        w, J, g, lbg, ubg, lbx, ubx, n_eq, _ = self.build_nlp(smoothing)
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
        free = free_variables(lam_x, n_u, w0, lbx, ubx)
        if free.size == 0:
            return math.nan
        Zm = np.zeros((w.numel(), free.size))
        Zm[free, np.arange(free.size)] = 1.0
        Zm[n_u:, :] = -spla.splu(Jx).solve(Ju[:, free])
        return projected_min_eig(H, Zm, Jg[n_eq:], lam_g[n_eq:])
