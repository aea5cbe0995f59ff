"""Multiple and single shooting of the free-form task (same Task, Objective, ControlGrid as collocation).

The plain simulator's equations (the index-1 DAE with its drift control, ``formulation.py``)
are integrated by IDAS over one mesh interval of length h at a time; the arm's dynamics do not
depend on time (no perturbation), so one interval map serves every interval:

    F(x_k, u_k) = x_{k+1},   with   A_k = dx_{k+1}/dx_k (8n x 8n),   B_k = dx_{k+1}/du_k (8n x n).

**Derivatives.** :class:`IntervalSensitivity` integrates the DAE together with its forward
variational equations for the 8n + n directions (x_k, u_k),

    S' = f_x S + f_z S_z + [0 | f_u],   0 = g_x S + g_z S_z + [0 | g_u],   S(0) = [I | 0],

in one IDAS run under the same error control as the state (so A_k and B_k are exact to the
integration tolerance, not finite differences), the augmented equations compiled to C with a
simplified block-diagonal Newton Jacobian (:func:`~.sensitivity.newton_jacobian`, as
:class:`~.sensitivity.ForwardReach` does for the wave). The interval map is a CasADi Function
whose Jacobian is that integration (``custom_jacobian``), so IPOPT gets the exact first
derivatives of the continuity conditions.

* **multiple shooting**: the states at the mesh points are decision variables (scaled by L and
  L/T*); the continuity conditions F(x_k, u_k) - x_{k+1} = 0 of all N intervals are one call
  of the interval map and one of its Jacobian, each evaluated for all intervals at once through
  ``map(N, 'thread', 2)``.
* **single shooting**: the mesh states are the chained plain interval steps, differentiated by
  CasADi's adjoint (reverse mode) of IDAS (``quad_err_con=True``): the NLP has few constraints
  and n K controls, and one adjoint sweep costs about what three plain integrations do, against
  the 20-50 of the forward variational equations.

**Hessian.** Single shooting: the Lagrangian's Hessian by forward differences of its exact
adjoint gradient (:mod:`.shooting_hessian`), IPOPT's ``hess_lag``; with it IPOPT converges
(Solve_Succeeded in 11-12 iterations on the CI problem, where L-BFGS wandered for 100: the
Lagrangian Hessian is indefinite, dominated by lambda times the curvature of S), and the reduced
Hessian's smallest eigenvalue is computed. Multiple shooting: one block per mesh interval,
forward differences of that interval's adjoint gradient, all intervals in one mapped call, plus
the task rows' symbolic Hessian and the effort's (:mod:`.multiple_shooting_hessian`). IPOPT's
limited-memory (L-BFGS) approximation, which wandered on both problems tried, is an option.
Convergence is measured, not assumed (docs/optimal_control.md).

The task constraints are the same functions of the mesh states as in collocation, and the mesh
states are by construction the integrator's: a converged multiple-shooting point re-simulated
by the plain simulator reproduces its states to the integration tolerance.
"""

from __future__ import annotations

import functools
import itertools
import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from ..codegen import compile_function, dynamics_function
from ..formulation import build_dae
from ..integration.options import integrator_options
from ..integration.ordering import reorder, state_order
from ..model.activation import PiecewiseConstantActivation
from ..model.arm import ArmModel
from ..parameters import ArmParameters, ParameterError, SolverOptions
from .collocation import CollocationSolution, CollocationTranscription
from .hessian_refresh import RefreshedHessian, check_refresh
from .multiple_shooting_hessian import MultipleShootingHessian, multiple_shooting_reduced_min_eig
from .sensitivity import newton_jacobian
from .shooting_hessian import (
    ADJOINT_ATOL,
    ConstraintJacobian,
    LagrangianHessian,
    SingleShootingHessian,
    reduced_hessian_min_eig,
)
from .stages import NLP, objective_scale_of, run_stages
from .task import ControlGrid, Objective, Task, field_effort

__all__ = ["IntervalSensitivity", "ShootingTranscription", "state_control_variational_dae"]


def state_control_variational_dae(d: dict) -> dict:
    """The DAE ``d`` (integrator dict form) augmented with its forward variational equations for
    the directions (x(0), u): S = dx/d(x0, u) (n_x x (n_x + n_u)), S_z = dz/d(x0, u)."""
    x, u = d["x"], d["u"]
    z = d.get("z", ca.SX(0, 1))
    k = x.numel() + u.numel()
    Sx = ca.SX.sym("Sx", x.numel(), k)
    Sz = ca.SX.sym("Sz", z.numel(), k)

    def variational(expr):
        forcing = ca.horzcat(ca.SX(expr.numel(), x.numel()), ca.jacobian(expr, u))
        return ca.mtimes(ca.jacobian(expr, x), Sx) + ca.mtimes(ca.jacobian(expr, z), Sz) + forcing

    aug = {
        "x": ca.vertcat(x, ca.vec(Sx)),
        "p": d["p"],
        "u": u,
        "t": d["t"],
        "ode": ca.vertcat(d["ode"], ca.vec(variational(d["ode"]))),
    }
    if "alg" in d:
        aug["z"] = ca.vertcat(z, ca.vec(Sz))
        aug["alg"] = ca.vertcat(d["alg"], ca.vec(variational(d["alg"])))
    return aug


class IntervalSensitivity:
    """The interval map x(0), u -> x(h) of the arm's DAE and its exact Jacobians.

    ``step``: (x, u) -> xf, the DAE alone; ``sensitivity``: (x, u) -> (xf, A, B), the DAE with
    its variational equations (module docstring). States in the model's order, unscaled. IDAS
    starts every interval from the consistent pressures of (x, u) and their derivatives.

    Parameters
    ----------
    model : the arm (no external perturbation: the dynamics must not depend on time).
    h : interval length [s].
    options : tolerances, state order and linear solver (duration and output step unused).
    backend : 'compiled' (C, cached) or 'vm'.
    sensitivity_atol : absolute tolerance of the sensitivities in IDAS's error test; None: each
        column gets its state's tolerance (A and B accurate to the tolerance in their own right);
        a larger value lets IDAS take fewer steps (1e10 takes the sensitivities out of the error
        test: they follow the state's steps); measured in docs/optimal_control.md.
    """

    def __init__(
        self,
        model: ArmModel,
        h: float,
        options: SolverOptions,
        backend: str = "compiled",
        sensitivity_atol: float | None = None,
    ) -> None:
        if model.params.perturbation.kind != "none":
            raise ParameterError("shooting: an external perturbation is not supported (perturbation.kind)")
        if backend not in ("compiled", "vm"):
            raise ParameterError(f"backend = {backend!r} is not allowed: use 'compiled' or 'vm'")
        self.model, self.h = model, float(h)
        n, nq = model.n_segments, model.n_q
        nx = 2 * nq
        self.nx, self.n = nx, n
        form = build_dae(model, PiecewiseConstantActivation(np.zeros(1), np.zeros((1, n))))
        order = state_order(options.state_order, n)
        inverse = np.argsort(order)
        dae = reorder(form.dae, order)
        aug = state_control_variational_dae(dae)
        k = nx + n
        base = integrator_options(options, nq, n, model.params.perturbation)
        tol = np.asarray(base.pop("abstolv"), dtype=float)
        tol_x, tol_z = tol[:nx][order], tol[nx:]
        # the error-control options only act on derivatives: single shooting differentiates the
        # chained plain steps in reverse mode (the adjoint's quadratures must be under error control)
        plain_opts = {
            **base,
            "abstolv": np.concatenate([tol_x, tol_z]).tolist(),
            "fsens_err_con": True,
            "quad_err_con": True,
        }
        self._order, self._inverse, self._form, self._tag = order, inverse, form, None
        self._aug, self._base, self._tol_x, self._tol_z, self._k = aug, base, tol_x, tol_z, k
        self._backend, self._sensitivity_atol, self._dae = backend, sensitivity_atol, dae
        plain: Any = dae
        self.compile_time = 0.0
        if backend == "compiled":
            self._tag = f"{n}" + ("" if options.state_order == "model" else f"_{options.state_order}")
            compiled = compile_function(dynamics_function(dae, f"octo_arm_interval_dae_{self._tag}"))
            plain = compiled.function
            self.compile_time = compiled.compile_time
        self._plain, self._plain_opts = plain, plain_opts
        self._steps: dict[float, ca.Function] = {}
        self.step = self._step_function("interval_step", plain_opts)

    def _step_function(self, name: str, opts: dict[str, Any]) -> ca.Function:
        step_int = ca.integrator(name, "idas", self._plain, 0.0, [self.h], opts)
        x = ca.MX.sym("x", self.nx)
        u = ca.MX.sym("u", self.n)
        p0 = self._form.pressure(0.0, x, ca.DM(0, 1), u)
        xf_s = step_int(x0=x[self._order.tolist()], z0=p0, p=ca.DM(0, 1), u=u)["xf"]
        return ca.Function(name, [x, u], [xf_s[self._inverse.tolist()]], ["x", "u"], ["xf"])

    def adjoint_step(self, adjoint_atol: float) -> ca.Function:
        """``step`` whose reverse mode (the adjoint sweep and its quadratures) has the absolute
        tolerance ``adjoint_atol`` instead of the state's atol; the forward integration is the
        same (its per-component tolerances are ``abstolv``'s, which IDAS's adjoint does not use).
        For gradients that are differenced (:class:`~.shooting_hessian.SingleShootingHessian`)."""
        key = float(adjoint_atol)
        if key not in self._steps:
            self._steps[key] = self._step_function("interval_step_adjoint", {**self._plain_opts, "abstol": key})
        return self._steps[key]

    @functools.cached_property
    def sensitivity(self) -> ca.Function:
        """(x, u) -> (xf, A, B): the DAE with its variational equations, built (and compiled) when
        first used: single shooting differentiates the plain steps in reverse mode instead."""
        nx, n, k, order, inverse = self.nx, self.n, self._k, self._order, self._inverse
        aug, form = self._aug, self._form
        tol_x, tol_z, sensitivity_atol = self._tol_x, self._tol_z, self._sensitivity_atol
        # each column of S gets the tolerance of its state (A: per unit state, B: per unit activation)
        sens_x = np.tile(tol_x, k) if sensitivity_atol is None else np.full(nx * k, float(sensitivity_atol))
        aug_tol = np.concatenate([tol_x, sens_x, np.tile(tol_z, 1 + k)])
        aug_opts = {**self._base, "abstolv": aug_tol.tolist()}
        augmented: Any = aug
        if self._backend == "compiled":
            fa = dynamics_function(aug, f"octo_arm_interval_sens_{self._tag}")
            compiled_aug = compile_function(fa, jacobian=newton_jacobian(fa, aug, self._dae, k))
            augmented = compiled_aug.function
            self.compile_time += compiled_aug.compile_time
        sens_int = ca.integrator("interval_sensitivity", "idas", augmented, 0.0, [self.h], aug_opts)

        x = ca.MX.sym("x", nx)
        u = ca.MX.sym("u", n)
        no_theta = ca.DM(0, 1)
        p0 = form.pressure(0.0, x, no_theta, u)
        xs = x[order.tolist()]

        xsx = ca.SX.sym("x", nx)
        usx = ca.SX.sym("u", n)
        p_sx = form.pressure(0.0, xsx, ca.SX(0, 1), usx)
        dp = ca.Function(
            "dp", [xsx, usx], [ca.horzcat(ca.jacobian(p_sx, xsx)[:, order.tolist()], ca.jacobian(p_sx, usx))]
        )
        S0 = np.hstack([np.eye(nx), np.zeros((nx, n))])
        out = sens_int(
            x0=ca.vertcat(xs, ca.DM(S0.ravel(order="F"))),
            z0=ca.vertcat(p0, ca.vec(dp(x, u))),
            p=no_theta,
            u=u,
        )["xf"]
        S = ca.reshape(out[nx:], nx, k)[inverse.tolist(), :]  # rows: the model's order
        A = S[:, inverse.tolist()]  # columns: directions x0 in the solver's order -> the model's
        B = S[:, nx:]
        return ca.Function(
            "interval_sensitivity", [x, u], [out[:nx][inverse.tolist()], A, B], ["x", "u"], ["xf", "A", "B"]
        )

    def function(self) -> ca.Function:
        """F(x, u) -> xf whose Jacobian is the variational integration (for chained calls)."""
        x, u, xf = ca.MX.sym("x", self.nx), ca.MX.sym("u", self.n), ca.MX.sym("out_xf", self.nx)
        _, A, B = self.sensitivity(x, u)
        jac = ca.Function("jac_F", [x, u, xf], [A, B], ["x", "u", "out_xf"], ["jac_xf_x", "jac_xf_u"])
        return ca.Function(
            "F", [x, u], [self.step(x, u)], ["x", "u"], ["xf"],
            {"custom_jacobian": jac, "jac_penalty": 0, "never_inline": True},
        )  # fmt: skip

    def mapped(self, N: int, parallelization: str = "thread", workers: int = 2) -> ca.Function:
        """G(X, U) -> Xf for N intervals at once (columns), the intervals evaluated in parallel
        (``F.map(N, parallelization, workers)``); its Jacobian is block-diagonal, one (A_k, B_k)
        per interval, from the mapped variational integration."""
        nx, n = self.nx, self.n
        X, U, Xf = ca.MX.sym("X", nx, N), ca.MX.sym("U", n, N), ca.MX.sym("out_Xf", nx, N)
        step = self.step.map(N, parallelization, workers)
        sens = self.sensitivity.map(N, parallelization, workers)
        _, A, B = sens(X, U)
        JA = ca.diagcat(*ca.horzsplit(A, nx))
        JB = ca.diagcat(*ca.horzsplit(B, n))
        jac = ca.Function("jac_G", [X, U, Xf], [JA, JB], ["X", "U", "out_Xf"], ["jac_Xf_X", "jac_Xf_U"])
        return ca.Function(
            "G", [X, U], [step(X, U)], ["X", "U"], ["Xf"],
            {"custom_jacobian": jac, "jac_penalty": 0, "never_inline": True},
        )  # fmt: skip


class ShootingTranscription(CollocationTranscription):
    """Shooting on the mesh of :class:`CollocationTranscription` (whose grid, scaling and task
    constraints it reuses); ``multiple`` chooses multiple (True) or single (False) shooting.

    ``rtol``, ``atol``: the interval integrations' tolerances (atol in m; velocities atol / T_v);
    None: 1e-8 and 1e-10 for single shooting, 1e-10 and 1e-12 for multiple shooting, whose
    continuity rows must vanish to the constraint-violation tolerance 1e-8 and are only as smooth
    as the interval map (measured on the CI problem at the optimum: the map's noise about a smooth
    curve is 2e-8 in scaled states at 1e-8 / 1e-10, and IPOPT's constraint violation stayed at
    3e-8-2e-7; 2.7e-10 at 1e-10 / 1e-12, for 1.75 times the steps); ``backend``:
    'compiled' (the variational equations in C) or 'vm'; ``sensitivity_atol``: see
    :class:`IntervalSensitivity` (our choice: 1e-6, measured on the 4-segment arm at rtol 1e-8:
    A and B within 3e-4 of an rtol 1e-11 integration in scaled units, where they reach 76,
    at 0.4 of the cost of the default error control); ``threads``: 1 or 2, the threads of
    CasADi's maps (:attr:`threads`).
    """

    def __init__(
        self,
        task: Task,
        params: ArmParameters,
        *,
        objective: Objective | None = None,
        grid: ControlGrid | None = None,
        mesh: int = 4,
        multiple: bool = True,
        rtol: float | None = None,
        atol: float | None = None,
        backend: str = "compiled",
        sensitivity_atol: float | None = 1e-6,
        models: dict[float, ArmModel] | None = None,
        threads: int = 2,
    ) -> None:
        super().__init__(task, params, objective=objective, grid=grid, mesh=mesh, models=models)
        if threads not in (1, 2):
            raise ParameterError(f"threads = {threads!r} is not allowed: use 1 or 2")
        self.threads = int(threads)
        """Threads of CasADi's maps (the Hessian's gradients, multiple shooting's intervals): 1 where
        the starts already run on separate processes. With 2 the Hessian is not reproducible from call
        to call (measured at one point of the CI problem, three calls: up to 4e-5 of its largest entry
        with exact adjoints, 1% at ``ADJOINT_ATOL``; on 1 thread the calls were equal)."""
        self.multiple = bool(multiple)
        self.method = "multiple-shooting" if multiple else "single-shooting"
        self.rtol = float(rtol) if rtol is not None else (1e-10 if multiple else 1e-8)
        self.atol = float(atol) if atol is not None else (1e-12 if multiple else 1e-10)
        self.backend = backend
        self.sensitivity_atol = sensitivity_atol
        self._intervals: dict[float, IntervalSensitivity] = {}

    def interval(self, smoothing: float) -> IntervalSensitivity:
        """The interval map of the arm with force-velocity smoothing eps (built once per eps)."""
        key = float(smoothing)
        if key not in self._intervals:
            options = SolverOptions(rtol=self.rtol, atol=self.atol)
            self._intervals[key] = IntervalSensitivity(
                self.model(key), self.h, options, self.backend, self.sensitivity_atol
            )
        return self._intervals[key]

    def doubled(self, sol: CollocationSolution, **kw: Any) -> CollocationSolution:
        """The same problem on twice the mesh (the mesh check), started from ``sol``, this mesh's answer.

        Single shooting: the NLP's variables are the same controls on both meshes and the finer
        mesh only adds task rows (at its new mesh points), so the start is ``sol``'s primal-dual
        point: its controls and bound multipliers, each task row's multiplier where its mesh point
        is one of this mesh's, 0 where it is new (measured on the CI hold task: Solve_Succeeded in
        2 iterations instead of 10 from the controls alone). Multiple shooting: the controls,
        with the states of their own chained interval maps (``primal_warm``: the cold start of
        the doubled problem failed in IDAS, measured). ``kw``: :meth:`solve`'s options.
        """
        finer = ShootingTranscription(
            self.task,
            self.params,
            objective=self.objective,
            grid=self.grid,
            mesh=2 * self.mesh,
            multiple=self.multiple,
            rtol=self.rtol,
            atol=self.atol,
            backend=self.backend,
            sensitivity_atol=self.sensitivity_atol,
            models=self.built_models,
            threads=self.threads,
        )
        kw = {"reduced_hessian": False, "objective_scale": sol.objective_scale, **kw}
        if self.multiple or sol.lam_g is None or sol.lam_x is None:
            return finer.solve(sol.activation, primal_warm=True, **kw)
        t_coarse, t_fine = self.task_row_times(), finer.task_row_times()
        lam_g = np.zeros(len(t_fine))
        for i, t in enumerate(t_fine):
            hit = np.flatnonzero(np.abs(t_coarse - t) < 1e-9 * max(1.0, t))
            if hit.size:
                lam_g[i] = sol.lam_g[hit[0] if self.task.kind != "rest" else i]
        return finer.solve(sol.activation, lam_g0=lam_g, lam_x0=np.asarray(sol.lam_x), **kw)

    def build_shooting(self, smoothing: float) -> tuple[NLP, int, ca.Function]:
        """The shooting NLP at force-velocity smoothing eps (cached): the NLP, its number of
        continuity rows, and w -> the scaled mesh states (nx, N)."""
        if smoothing in self._nlp_cache:
            return self._nlp_cache[smoothing]
        model = self.model(smoothing)
        nx, n, N, K = self.nx, self.n, self.N, self.n_controls
        interval = self.interval(smoothing)
        sc = ca.DM(self.xscale)
        U = ca.MX.sym("U", n, K)
        U_mesh = U[:, np.repeat(np.arange(K), self.mesh).tolist()]
        x0s = ca.DM(self.initial_state() / self.xscale)
        if self.multiple:
            X = ca.MX.sym("X", nx, N)
            X_start = ca.horzcat(x0s, X[:, : N - 1])
            G = interval.mapped(N, workers=self.threads)
            Sc = ca.repmat(sc, 1, N)
            cont = G(X_start * Sc, U_mesh) / Sc - X
            w = ca.vertcat(ca.vec(U), ca.vec(X))
            g_eq = ca.vec(cont)
            X_end = X
        else:
            step = interval.step  # differentiated by CasADi's adjoint of IDAS (module docstring)
            x = ca.MX(ca.DM(self.initial_state()))
            cols = []
            for k in range(N):
                x = step(x, U_mesh[:, k])
                cols.append(x / sc)
            X_end = ca.horzcat(*cols)
            w = ca.vec(U)
            g_eq = ca.MX(0, 1)
        g_task, lbt, ubt = self.task_constraints(model, X_end)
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
        built = (NLP(w, J, g, lbg, ubg, lbx, ubx), n_eq, mesh_fn)
        self._nlp_cache[smoothing] = built
        return built

    def reduced_hessian_min_eig(
        self,
        smoothing: float,
        w0: np.ndarray,
        lam_g: np.ndarray,
        lam_x: np.ndarray,
        e_ref: float | None = None,
        hess: LagrangianHessian | None = None,
    ) -> float:
        """Smallest eigenvalue of the Lagrangian's Hessian at (w0, lam_g, lam_x), IPOPT's point and
        multipliers for the objective J / e_ref, on the directions the active constraints and
        bounds leave free (:func:`~.shooting_hessian.reduced_hessian_min_eig`,
        :func:`~.multiple_shooting_hessian.multiple_shooting_reduced_min_eig`): one more Hessian
        (``hess``, or a new one of this stage); NaN if no direction is free."""
        w0 = np.asarray(w0, dtype=float).ravel()
        if e_ref is None:
            e_ref = objective_scale_of(field_effort(self.t_grid, self.field_of(w0), self.objective))
        nlp, n_eq, _ = self.build_shooting(smoothing)
        if self.multiple:
            hess = hess or MultipleShootingHessian(self, smoothing, e_ref, workers=self.threads)
            H = hess.hessian(w0, 1.0, lam_g)
            Jg = np.asarray(ca.Function("jg", [nlp.w], [ca.jacobian(nlp.g, nlp.w)])(w0))
            return multiple_shooting_reduced_min_eig(
                H, Jg, lam_g, lam_x, self.n * self.n_controls, n_eq, (w0, nlp.lbx, nlp.ubx)
            )
        jac = ConstraintJacobian(self, smoothing)  # its Jacobian is also the Hessian's unperturbed gradient
        jac.evaluate(w0)
        hess = hess or SingleShootingHessian(self, smoothing, e_ref, jacobian=jac, workers=self.threads)
        return reduced_hessian_min_eig(hess.hessian(w0, 1.0, lam_g), jac.jac, lam_g, lam_x, (w0, nlp.lbx, nlp.ubx))

    def initial_guess_shooting(self, a: np.ndarray, smoothing: float) -> np.ndarray:
        """w of field a (K x n): the controls and, for multiple shooting, the chained interval maps' states."""
        a = np.asarray(a, dtype=float)
        U = a.T.ravel(order="F")  # vec(U), U = a.T (n x K)
        if not self.multiple:
            return U
        step = self.interval(smoothing).step
        x = self.initial_state()
        cols = []
        for k in range(self.N):
            x = np.asarray(step(x, a[k // self.mesh])).ravel()
            cols.append(x / self.xscale)
        return np.concatenate([U, np.concatenate(cols)])

    def solve(
        self,
        start_field: np.ndarray,
        *,
        smoothing: tuple[float, ...] = (0.0,),
        tol: float = 1e-6,
        constr_viol_tol: float = 1e-8,
        max_iter: int = 300,
        print_level: int = 0,
        reduced_hessian: bool = True,
        progress=None,
        hessian: str | None = None,
        primal_warm: bool = False,
        objective_scale: float | None = None,
        lam_g0: np.ndarray | None = None,
        lam_x0: np.ndarray | None = None,
        ipopt_options: dict[str, Any] | None = None,
        hessian_refresh: int = 1,
        hessian_secant_tol: float | None = None,
        checkpoint: Callable[[np.ndarray, int, float, dict], None] | None = None,
        warm_mu_init: float = 1e-6,
        **_: Any,
    ) -> CollocationSolution:
        """IPOPT on the shooting NLP, one stage per smoothing value.

        ``hessian``: 'exact' (forward differences of exact adjoint gradients:
        :class:`~.shooting_hessian.SingleShootingHessian` of the chained intervals,
        :class:`~.multiple_shooting_hessian.MultipleShootingHessian` interval by interval) or
        'limited-memory' (IPOPT's L-BFGS, which wandered on every problem tried); None: 'exact'.
        ``reduced_hessian``: with the exact Hessian, the smallest eigenvalue of the reduced
        Hessian at a converged answer (one more Hessian); not available with L-BFGS.
        ``primal_warm``: ``start_field`` is close to the answer (e.g. a coarser mesh's optimum): the
        first stage starts at barrier parameter 1e-6 with the bounds pushed by 1e-9 only
        (:func:`~.stages.run_stages`), instead of IPOPT's cold start at 0.1.
        ``objective_scale`` [s]: IPOPT minimises effort / objective_scale; None: the start's own
        effort (at least 1e-6), see :func:`~.stages.objective_scale_of`.
        ``lam_g0``, ``lam_x0``: multipliers of this NLP's rows and variables for the scaled
        objective (``objective_scale``), e.g. a coarser mesh's (:meth:`doubled`): the
        first stage is warm-started from the primal-dual point at barrier parameter 1e-6.
        ``ipopt_options``: further IPOPT options (without the 'ipopt.' prefix), e.g. for a trial.
        ``hessian_refresh``: single shooting's exact Hessian is taken at every ``hessian_refresh``-th
        iterate and SR1-updated in between (:class:`~.hessian_refresh.RefreshedHessian`); 1: at every one.
        ``hessian_secant_tol``: also refresh as soon as the updated matrix's relative secant error
        exceeds it (None: on the period alone).
        ``checkpoint(field, iteration, effort, state)``: called after every IPOPT iteration with that
        iterate's field (K x n), the iterates so far counted from 0 (over the stages: a later stage's
        first iterate, the last one's answer, counts once more), its effort [s]
        and ``state``: its stage's index and, for single shooting, its multipliers ``lam_g`` and
        ``lam_x`` (:meth:`~.checkpoint.StartCheckpoints.iterate_writer`).
        ``warm_mu_init``: the barrier parameter a warm start (``lam_g0``) begins at.
        """
        if hessian is None:
            hessian = "exact"
        allowed = ("exact", "limited-memory")
        if hessian not in allowed:
            raise ParameterError(
                f"hessian = {hessian!r} is not available for {self.method}: use {' or '.join(map(repr, allowed))}"
            )
        check_refresh(
            hessian_refresh,
            hessian_secant_tol,
            not self.multiple and hessian == "exact",
            "single shooting's exact Hessian only",
        )
        start = time.perf_counter()
        w0 = self.initial_guess_shooting(start_field, smoothing[0])
        effort_of = lambda x: field_effort(self.t_grid, self.field_of(x), self.objective)  # noqa: E731
        common: dict[str, Any] = {
            "effort_of": effort_of,
            "name": self.method.replace("-", "_"),
            "tol": tol,
            "constr_viol_tol": constr_viol_tol,
            "max_iter": max_iter,
            "print_level": print_level,
            "progress": progress,
            "primal_warm": primal_warm,
            "warm_mu_init": warm_mu_init,
        }
        if checkpoint is not None:
            count = itertools.count(0)

            def keep(x: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray, stage: int, before: int = 0) -> None:
                # single shooting's variables are the controls alone: its multipliers resume it warm
                duals = {} if self.multiple else {"lam_g": lam_g, "lam_x": lam_x}
                checkpoint(self.field_of(x), next(count), effort_of(x), {"stage": before + stage, **duals})

            common["on_iterate"] = keep
        hess = None
        if hessian == "limited-memory":
            run = run_stages(
                lambda eps: self.build_shooting(eps)[0],
                w0,
                smoothing,
                ipopt_options={"hessian_approximation": hessian, **(ipopt_options or {})},
                objective_scale=objective_scale,
                lam_g0=lam_g0,
                lam_x0=lam_x0,
                **common,
            )
        else:
            # one run per stage: each stage's hess_lag is that stage's model
            e_ref = objective_scale_of(effort_of(w0), objective_scale)
            w, lam_g, lam_x = w0, lam_g0, lam_x0
            stages: list[dict[str, Any]] = []
            total = 0
            for i, eps in enumerate(smoothing):
                if checkpoint is not None:  # one run_stages per stage: its stage index counted on
                    common["on_iterate"] = functools.partial(keep, before=i)
                solver_options: dict[str, Any] = {}
                if self.multiple:
                    hess = MultipleShootingHessian(self, eps, e_ref, workers=self.threads)
                else:  # the Jacobian IPOPT asks for first gives the Hessian's unperturbed gradient
                    jac_g = ConstraintJacobian(self, eps)
                    hess = SingleShootingHessian(
                        self, eps, e_ref, adjoint_atol=ADJOINT_ATOL, jacobian=jac_g, workers=self.threads
                    )
                    if hessian_refresh > 1:
                        hess = RefreshedHessian(hess, hessian_refresh, hessian_secant_tol)
                    solver_options["jac_g"] = jac_g.callback
                run = run_stages(
                    lambda e: self.build_shooting(e)[0],
                    w,
                    (eps,),
                    ipopt_options={"hessian_approximation": "exact", **(ipopt_options or {})},
                    solver_options={"hess_lag": hess.function(), **solver_options},
                    lam_g0=lam_g,
                    lam_x0=lam_x,
                    objective_scale=e_ref,
                    **common,
                )
                w, lam_g, lam_x = run.w, run.lam_g, run.lam_x
                for st in run.stages:
                    st["hessians"] = hess.calls
                    st["exact_hessians"] = getattr(hess, "exact_calls", hess.calls)
                    if isinstance(hess, RefreshedHessian):
                        st["early_refreshes"] = hess.early
                        st["secant_errors"] = [round(e, 6) for e in hess.secant_errors]
                    st["hessian_time"] = hess.seconds
                    st["hessian_blocks_left_out"] = len(getattr(hess, "failed_blocks", ()))
                    st["hessian_columns_left_out"] = len(getattr(hess, "failed_columns", ()))
                stages += run.stages
                total += run.iterations
            run.stages, run.iterations = stages, total
        nlp, n_eq, mesh_fn = self.build_shooting(smoothing[-1])
        X_end = np.asarray(mesh_fn(run.w)) * self.xscale[:, None]
        states = np.vstack([self.initial_state()[None, :], X_end.T])
        jac_fn = ca.Function("jg", [nlp.w], [ca.jacobian(nlp.g, nlp.w)])
        jac_nnz = jac_fn.sparsity_out(0).nnz()
        eig = None
        converged = run.ipopt_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        if hess is not None and reduced_hessian and converged:
            t_eig = time.perf_counter()
            # single shooting: the certificate's Hessian of exact gradients, not the faster one IPOPT stepped with
            eig = self.reduced_hessian_min_eig(
                smoothing[-1], run.w, run.lam_g, run.lam_x, run.objective_scale, hess if self.multiple else None
            )
            run.stages[-1]["reduced_hessian_time"] = time.perf_counter() - t_eig
        return CollocationSolution(
            ipopt_status=run.ipopt_status,
            t_grid=self.t_grid,
            activation=self.field_of(run.w),
            effort=field_effort(self.t_grid, self.field_of(run.w), self.objective),
            iterations=run.iterations,
            mesh_times=self.mesh_times,
            mesh_states=states,
            kkt_error=run.kkt_error,
            constraint_violation=run.constraint_violation,
            stages=run.stages,
            wall_time=time.perf_counter() - start,
            size={
                "variables": int(nlp.w.numel()),
                "constraints": int(nlp.g.numel()),
                "jacobian_nonzeros": int(jac_nnz),
            },
            reduced_hessian_min_eig=eig,
            w=run.w,
            lam_g=run.lam_g,
            lam_x=run.lam_x,
            objective_scale=run.objective_scale,
        )
