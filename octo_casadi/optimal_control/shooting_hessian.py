"""The Hessian of single shooting's Lagrangian, by forward differences of its exact gradient.

Single shooting's decision variables are the controls U (n x K) alone; the mesh states are the
chained interval maps x_{k+1} = F(x_k, u_k) of :class:`~.shooting.IntervalSensitivity` (IDAS
on the simulator's DAE). Its Lagrangian, with IPOPT's multipliers,

    L(U) = lam_f J(U) / e_ref + lam_g^T g(X(U)),

has an exact gradient from one adjoint (reverse) sweep of the chained integrators (CasADi's
reverse mode of IDAS with ``quad_err_con=True``): about as costly as three plain integrations,
against the 20-50 of the forward variational equations. Its Hessian is measured to be
indefinite and dominated by lam_g times the curvature of S, which IPOPT's limited-memory
approximation cannot represent. CasADi's own second derivatives (forward over adjoint) need the
derivatives of the compiled DAE's Jacobian, which the compiled function does not have.

So the Hessian here is the forward difference, column by column, of that exact gradient,

    H e_j = (grad L(U + d e_j) - grad L(U)) / d,    d = 1e-4 (activations in [0, 1]),

exploiting causality: a change of the controls of control interval c moves the states only
from mesh interval c M on, so its column is taken from a chain that starts at the stored state
x_{cM} and gives the gradient with respect to the controls of intervals c, ..., K-1 only (the
block-lower triangle); the rest follows by symmetry. Controls after the last constrained mesh
point enter the objective alone (their block is J's own). The gradients of one
Hessian (the unperturbed one and the n perturbed ones of every control interval) are the columns
of one mapped call on two threads, ordered so that the two threads' shares of chained intervals
are equal (:func:`balanced_order`). The objective's part is exact (J is quadratic or linear in U).

The differenced gradients' adjoint sweeps have a looser absolute tolerance than the state's
(:data:`ADJOINT_ATOL`, for multipliers scaled to at most 1; the forward integrations are the same):
the sweeps take half the steps, and the Hessian's noise grows from about 1e-3 to 1e-2 relative,
which only IPOPT's steps see. The reduced Hessian of the certificate is taken at the state's.

A forward difference (not a central one) halves the cost and steps into the bounds' interior
at a = 0; its O(d) truncation error only slows IPOPT's Newton steps, while IPOPT's optimality
test uses the exact gradient. (CasADi's forward-over-adjoint Hessian through the uncompiled DAE,
the exact alternative, did not finish one evaluation on the CI problem in 900 s.) Measured
solves: docs/optimal_control.md, "Shooting".
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from .stages import free_variables, projected_min_eig

if TYPE_CHECKING:
    from .shooting import ShootingTranscription

__all__ = [
    "ADJOINT_ATOL",
    "ConstraintJacobian",
    "LagrangianHessian",
    "SingleShootingHessian",
    "balanced_order",
    "effort_hessian_diagonal",
    "reduced_hessian_min_eig",
]

ADJOINT_ATOL = 1e-6
"""Absolute tolerance of the adjoint sweeps of the differenced gradients IPOPT's Hessians are made
of, the multipliers scaled to at most 1 (the task rows are of unit size); our choice, measured
on the CI hold task at its optimum: the two-interval gradient 1.7 times faster than at the state's
atol 1e-10, within 7e-7 (relative) of an rtol 1e-11 integration, against 7e-8; so the Hessian's
noise grows from ~1e-3 to ~1e-2 relative, which only IPOPT's steps see (its optimality test uses
the exact gradient). The certificate's reduced Hessian is taken at the state's atol."""

FD_STEP = 1e-4
"""Forward-difference step in the activations (dimensionless, in [0, 1]); our choice: the gradient
is exact to about 1e-7 relative at rtol 1e-8, so the noise is ~1e-3 relative and the truncation
error ~1e-4 relative for a smooth gradient."""


def effort_hessian_diagonal(tr: ShootingTranscription) -> np.ndarray:
    """d^2 J / d vec(U)^2 (n K,), the effort's curvature [s]: 2 dt w_i for sum w_i a_i^2, 0 for sum w_i a_i."""
    W = np.asarray(tr.weights, dtype=float)
    return np.tile(2.0 * tr.dt * W, tr.n_controls) if tr.objective.kind == "squared" else np.zeros(tr.n * tr.n_controls)


class LagrangianHessian:
    """What a shooting Hessian gives IPOPT: ``hessian(w, lam_f, lam_g)`` (dense, n_w x n_w, for the
    NLP's variables and IPOPT's multipliers), its upper-triangle ``sparsity``, ``n_w`` and ``n_g``;
    ``function()`` wraps it as the CasADi Function for nlpsol's ``hess_lag``."""

    n_w: int
    n_g: int
    sparsity: ca.Sparsity
    calls: int
    seconds: float = 0.0
    """Wall time [s] of the Hessians IPOPT asked for (``function()``'s calls)."""
    _callback: _HessLag | None = None

    def hessian(self, w: np.ndarray, lam_f: float, lam_g: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def function(self) -> ca.Function:
        """(x, p, lam_f, lam_g) -> triu_hess_gamma_x_x, for nlpsol's ``hess_lag``."""
        if self._callback is None:
            self._callback = _HessLag(self)
        return self._callback


class SingleShootingHessian(LagrangianHessian):
    """hess_lag for IPOPT on a single-shooting NLP (``ShootingTranscription(multiple=False)``).

    ``tr``: the transcription; ``smoothing``: its stage's force-velocity smoothing;
    ``objective_scale``: e_ref, IPOPT minimises J / e_ref; ``step``: the forward-difference step;
    ``workers``: the threads the gradients are evaluated on; ``adjoint_atol``: the absolute
    tolerance of the gradients' adjoint sweeps for multipliers scaled to at most 1 (e.g.
    :data:`ADJOINT_ATOL`); None: the state's, so that they are IPOPT's exact gradients;
    ``jacobian``: IPOPT's ``jac_g`` (:class:`ConstraintJacobian`), whose Jacobian and mesh
    states at the same point give the unperturbed gradient and the chains' starts.
    ``function()`` is the CasADi Function (x, p, lam_f, lam_g) -> triu(H) for nlpsol's
    ``hess_lag`` option; ``hessian(U, lam_f, lam_g)`` the dense matrix (vec(U) order).

    Every gradient of one Hessian (the unperturbed one and the n perturbed ones of each
    control interval, whose chains differ in length) is one column of a single mapped call of a
    switch over the intervals' gradient functions, the columns ordered so that each thread's
    contiguous share costs about the same (:func:`balanced_order`).
    """

    def __init__(
        self,
        tr: ShootingTranscription,
        smoothing: float,
        objective_scale: float,
        step: float = FD_STEP,
        workers: int = 2,
        adjoint_atol: float | None = None,
        jacobian: ConstraintJacobian | None = None,
    ) -> None:
        if tr.multiple:
            raise ValueError("SingleShootingHessian needs a single-shooting transcription (multiple=False)")
        self.tr, self.smoothing, self.e_ref, self.d = tr, float(smoothing), float(objective_scale), float(step)
        self.workers = int(workers)
        model = tr.model(smoothing)
        nx, n, N, K, M = tr.nx, tr.n, tr.N, tr.n_controls, tr.mesh
        self.nx, self.n, self.N, self.K, self.M = nx, n, N, K, M
        self.adjoint_atol, self.jacobian = adjoint_atol, jacobian
        interval = tr.interval(smoothing)
        step_fn = interval.step if adjoint_atol is None else interval.adjoint_step(adjoint_atol)
        sc = ca.DM(tr.xscale)
        Xs = ca.MX.sym("Xs", nx, N)
        g_fn_expr, _, _ = tr.task_constraints(model, Xs)
        self.n_g = int(g_fn_expr.numel())
        dep = ca.Function("g", [Xs], [g_fn_expr]).sparsity_jac(0, 0)
        cols = sorted({j // nx for j in dep.get_col()}) if dep.nnz() else []
        self.k_last = cols[-1] + 1 if cols else 0  # last mesh point (1-based) any constraint uses
        # control intervals whose controls reach a constrained mesh point
        self.c_active = [c for c in range(K) if c * M < self.k_last]
        cases = []
        for c in self.c_active:
            # the chain restarted at the stored state x_{cM}: the gradient with respect to U[:, c:]
            k0 = c * M
            x = ca.MX.sym("x", nx)
            X_before = ca.MX.sym("X_before", nx, N)
            U = ca.MX.sym("U", n, K)
            lam = ca.MX.sym("lam", self.n_g)
            xk, chain = x, []
            for k in range(k0, self.k_last):
                xk = step_fn(xk, U[:, k // M])
                chain.append(xk / sc)
            X_end = ca.horzcat(X_before[:, :k0], *chain, ca.MX.zeros(nx, N - self.k_last))
            g, _, _ = tr.task_constraints(model, X_end)
            grad = ca.densify(ca.gradient(ca.dot(lam, g), U))
            cases.append(ca.Function(f"hess_gradient_{c}", [x, X_before, U, lam], [grad]))
        self._cost = [self.k_last - c * M for c in self.c_active]
        """Mesh intervals each case integrates (its cost, for the threads' shares)."""
        self._switch = None
        if cases:
            x, Xb, U, lam = cases[0].mx_in()
            none = ca.Function("hess_gradient_none", [x, Xb, U, lam], [ca.DM.zeros(n, K)])
            self._switch = ca.Function.conditional("hess_gradients", cases, none)
        self._maps: dict[int, ca.Function] = {}
        self._mesh = tr.build_shooting(smoothing)[2]  # vec(U) -> the scaled mesh states (nx, N)
        self._J_diag = effort_hessian_diagonal(tr)
        self.n_w = n * K
        self.sparsity = ca.Sparsity.upper(self.n_w)
        self.calls = 0
        self.gradients = 0
        """Chained gradients evaluated so far (the cost: each about three plain integrations of its chain)."""
        self.failed_columns: list[tuple[int, int]] = []
        """(Hessian call, control index in vec(U)) of every column left out because its chain's
        integration failed both ways (the forward and the backward difference)."""

    def _mapped(self, P: int) -> ca.Function:
        if P not in self._maps:
            self._maps[P] = self._switch.map(P, "thread", self.workers)
        return self._maps[P]

    def _by_column(
        self, which: np.ndarray, xs: np.ndarray, Xs: np.ndarray, Us: np.ndarray, lam: np.ndarray
    ) -> np.ndarray:
        """The mapped call's columns one at a time (n, K P); NaN in a column whose integration failed."""
        P, K = which.shape[1], self.K
        Xs1 = Xs[:, : self.N]
        G = np.full((self.n, K * P), np.nan)
        for col in range(P):
            try:
                G[:, col * K : (col + 1) * K] = np.asarray(
                    self._switch(which[0, col], xs[:, col], Xs1, Us[:, col * K : (col + 1) * K], lam[:, col])
                )
            except RuntimeError:
                pass
        return G

    def hessian(self, u: np.ndarray, lam_f: float, lam_g: np.ndarray) -> np.ndarray:
        """The Lagrangian's Hessian (n K x n K, in vec(U) order: U[:, 0], U[:, 1], ...).

        A column whose chain IDAS cannot integrate is taken by the backward difference; if that
        fails too, it is left out (its constraint curvature zero) and recorded in ``failed_columns``.
        """
        self.calls += 1
        n, K, M, d = self.n, self.K, self.M, self.d
        u = np.asarray(u, dtype=float).ravel()
        lam_g = np.asarray(lam_g, dtype=float).ravel()
        U = u.reshape(n, K, order="F")
        H = np.zeros((n * K, n * K))
        if self.c_active and np.any(lam_g != 0.0):
            known = None if self.jacobian is None else self.jacobian.at(u)
            Xs = np.asarray(self._mesh(u)) if known is None else known[1]  # (nx, N), scaled
            X_end = Xs * self.tr.xscale[:, None]
            x0 = self.tr.initial_state()
            # (case, perturbed control or None): the unperturbed gradient (unless known), each interval's n
            items: list[tuple[int, int | None]] = [] if known is not None else [(0, None)]
            items += [(i, j) for i in range(len(self.c_active)) for j in range(n)]
            order = balanced_order([self._cost[i] for i, _ in items], self.workers)
            P = len(order)
            which = np.full(P, len(self.c_active), dtype=float)  # padding: the zero case
            xs = np.zeros((self.nx, P))
            Us = np.tile(U, (1, P))
            for col, item in enumerate(order):
                if item < 0:
                    continue
                i, j = items[item]
                c = self.c_active[i]
                which[col] = i
                xs[:, col] = x0 if c == 0 else X_end[:, c * M - 1]
                if j is not None:
                    Us[j, col * K + c] += d
            self.gradients += len(items)
            scale = np.abs(lam_g).max()  # the adjoint sweeps' tolerance is for multipliers of at most 1
            lam = np.tile(lam_g[:, None] / scale, (1, P))
            args = (which[None, :], xs, np.tile(Xs, (1, P)), Us, lam)
            try:
                G = scale * np.asarray(self._mapped(P)(*args))
            except RuntimeError:  # IDAS failed in some column: column by column, to keep the others
                G = scale * self._by_column(*args)
            # (n, K P): one gradient with respect to U per column
            grads, steps = {}, {}
            for col, item in enumerate(order):
                if item >= 0:
                    grads[items[item]] = G[:, col * K : (col + 1) * K].ravel(order="F")
                    steps[items[item]] = d
            base = grads[(0, None)] if known is None else known[0].T @ lam_g
            if not np.isfinite(base).all():
                raise RuntimeError("the Hessian's unperturbed gradient failed: IDAS could not integrate the chain")
            for key in [key for key, g in grads.items() if key[1] is not None and not np.isfinite(g).all()]:
                i, j = key
                c = self.c_active[i]
                # the backward difference instead; if that fails too the column is left out (IPOPT's
                # optimality test is still the exact gradient's: only its step sees the missing curvature)
                x_c = x0 if c == 0 else X_end[:, c * M - 1]
                U_b = U.copy()
                U_b[j, c] -= d
                self.gradients += 1
                g_b = scale * self._by_column(np.array([[float(i)]]), x_c[:, None], Xs, U_b, lam[:, :1])
                grads[key], steps[key] = g_b.ravel(order="F"), -d
                if not np.isfinite(grads[key]).all():
                    self.failed_columns.append((self.calls, c * n + j))
                    grads[key] = base
            for i, c in enumerate(self.c_active):
                for j in range(n):
                    H[c * n :, c * n + j] = (grads[(i, j)][c * n :] - base[c * n :]) / steps[(i, j)]
            # the block-lower triangle was computed; the block-upper one is its transpose
            blocks = np.repeat(np.arange(K), n)
            strict = np.where(blocks[:, None] > blocks[None, :], H, 0.0)
            diag = np.where(blocks[:, None] == blocks[None, :], H, 0.0)
            H = strict + strict.T + 0.5 * (diag + diag.T)
        H[np.diag_indices_from(H)] += float(lam_f) * self._J_diag / self.e_ref
        return H


def balanced_order(costs: list[float], workers: int) -> list[int]:
    """The items (indices into ``costs``) in the order that gives each of ``workers`` threads of a
    mapped call about the same cost: CasADi's ``map(P, 'thread', workers)`` gives each thread a
    contiguous run of P / workers evaluations (P a multiple of ``workers``; -1 marks a padding
    evaluation of no cost). Largest first, each to the least loaded thread with room."""
    workers = max(1, int(workers))
    per = -(-len(costs) // workers)  # ceil
    loads, shares = [0.0] * workers, [[] for _ in range(workers)]
    for item in sorted(range(len(costs)), key=lambda k: -costs[k]):
        t = min((t for t in range(workers) if len(shares[t]) < per), key=lambda t: loads[t])
        shares[t].append(item)
        loads[t] += costs[item]
    return [k for share in shares for k in share + [-1] * (per - len(share))]


class ConstraintJacobian:
    """nlpsol's ``jac_g`` for a single-shooting NLP, (x, p) -> (g, jac_g_x), which keeps the last
    point's Jacobian and mesh states: IPOPT asks for the Jacobian and then the Hessian at each
    iterate, and the Hessian's unperturbed gradient, J^T lam_g, and the states its chains restart
    from are then already known (:class:`SingleShootingHessian` ``jacobian``)."""

    def __init__(self, tr: ShootingTranscription, smoothing: float) -> None:
        nlp, _, mesh_fn = tr.build_shooting(smoothing)
        w = ca.MX.sym("w", nlp.w.numel())
        X = mesh_fn(w)  # the scaled mesh states (nx, N)
        g, _, _ = tr.task_constraints(tr.model(smoothing), X)
        self.function = ca.Function("jac_g_states", [w], [g, ca.jacobian(g, w), X])
        """w -> (g, jac_g_w, the scaled mesh states): what one evaluation computes."""
        self.x: np.ndarray | None = None
        self.jac: np.ndarray | None = None
        self.states: np.ndarray | None = None
        """The last point's Jacobian (dense, n_g x n_w) and scaled mesh states (nx, N)."""
        self.callback = _JacG(self)

    def evaluate(self, x: np.ndarray) -> tuple[ca.DM, ca.DM]:
        g, jac, X = self.function(x)
        self.x, self.jac, self.states = np.array(x, dtype=float), np.asarray(ca.densify(jac)), np.asarray(X)
        return g, jac

    def at(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(Jacobian, scaled mesh states) if the last evaluation was at ``x``, else None."""
        if self.x is None or self.x.shape != np.shape(x) or not np.array_equal(self.x, x):
            return None
        return self.jac, self.states


class _JacG(ca.Callback):
    """The CasADi face of :meth:`ConstraintJacobian.evaluate` (kept alive by its owner)."""

    def __init__(self, owner: ConstraintJacobian) -> None:
        ca.Callback.__init__(self)
        self.owner = owner
        self.construct("single_shooting_jac_g", {})

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 2

    def get_name_in(self, i: int) -> str:
        return ("x", "p")[i]

    def get_name_out(self, i: int) -> str:
        return ("g", "jac_g_x")[i]

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.owner.function.size1_in(0), 1) if i == 0 else ca.Sparsity.dense(0, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self.owner.function.sparsity_out(i)

    def eval(self, arg: list[Any]) -> list[Any]:
        return list(self.owner.evaluate(np.asarray(arg[0]).ravel()))


class _HessLag(ca.Callback):
    """The CasADi face of :meth:`LagrangianHessian.hessian` (kept alive by its owner)."""

    def __init__(self, owner: LagrangianHessian) -> None:
        ca.Callback.__init__(self)
        self.owner = owner
        self.n_w = owner.n_w
        self.construct(f"{type(owner).__name__}_hess_lag", {})

    def get_n_in(self) -> int:
        return 4

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ("x", "p", "lam_f", "lam_g")[i]

    def get_name_out(self, i: int) -> str:
        return "triu_hess_gamma_x_x"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        sizes = (self.n_w, 0, 1, self.owner.n_g)
        return ca.Sparsity.dense(sizes[i], 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self.owner.sparsity

    def eval(self, arg: list[Any]) -> list[Any]:
        start = time.perf_counter()
        H = self.owner.hessian(np.asarray(arg[0]).ravel(), float(arg[2]), np.asarray(arg[3]).ravel())
        self.owner.seconds += time.perf_counter() - start
        return [ca.project(ca.DM(H), self.owner.sparsity)]


def reduced_hessian_min_eig(
    H: np.ndarray,
    Jg: np.ndarray,
    lam_g: np.ndarray,
    lam_x: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> float:
    """Smallest eigenvalue of H on the free controls (:func:`~.stages.free_variables`; ``bounds``:
    the point and its lower and upper bounds), with the active constraints (|lam_g| > 0) projected
    out; NaN if that space is empty. H and Jg in the NLP's variables."""
    free = free_variables(lam_x, None, *(bounds or (None, None, None)))
    if free.size == 0:
        return math.nan
    return projected_min_eig(H, np.eye(H.shape[0])[:, free], np.asarray(Jg), lam_g)
