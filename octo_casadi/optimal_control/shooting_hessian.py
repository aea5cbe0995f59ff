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
point enter the objective alone (their block is J's own). The n perturbed gradients of one
control interval are evaluated in parallel (``map(n, 'thread', 2)``). The objective's part is
exact (J is quadratic or linear in U).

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

__all__ = ["LagrangianHessian", "SingleShootingHessian", "effort_hessian_diagonal", "reduced_hessian_min_eig"]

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
    ``objective_scale``: e_ref, IPOPT minimises J / e_ref; ``step``: the forward-difference step.
    ``function()`` is the CasADi Function (x, p, lam_f, lam_g) -> triu(H) for nlpsol's
    ``hess_lag`` option; ``hessian(U, lam_f, lam_g)`` the dense matrix (vec(U) order).
    """

    def __init__(
        self, tr: ShootingTranscription, smoothing: float, objective_scale: float, step: float = FD_STEP
    ) -> None:
        if tr.multiple:
            raise ValueError("SingleShootingHessian needs a single-shooting transcription (multiple=False)")
        self.tr, self.smoothing, self.e_ref, self.d = tr, float(smoothing), float(objective_scale), float(step)
        model = tr.model(smoothing)
        nx, n, N, K, M = tr.nx, tr.n, tr.N, tr.n_controls, tr.mesh
        self.nx, self.n, self.N, self.K, self.M = nx, n, N, K, M
        step_fn = tr.interval(smoothing).step
        sc = ca.DM(tr.xscale)
        Xs = ca.MX.sym("Xs", nx, N)
        g_fn_expr, _, _ = tr.task_constraints(model, Xs)
        self.n_g = int(g_fn_expr.numel())
        dep = ca.Function("g", [Xs], [g_fn_expr]).sparsity_jac(0, 0)
        cols = sorted({j // nx for j in dep.get_col()}) if dep.nnz() else []
        self.k_last = cols[-1] + 1 if cols else 0  # last mesh point (1-based) any constraint uses
        # control intervals whose controls reach a constrained mesh point
        self.c_active = [c for c in range(K) if c * M < self.k_last]
        self._grad: dict[int, ca.Function] = {}
        for c in self.c_active:
            k0 = c * M
            x = ca.MX.sym("x", nx)
            X_before = ca.MX.sym("X_before", nx, k0)
            U_tail = ca.MX.sym("U_tail", n, K - c)
            lam = ca.MX.sym("lam", self.n_g)
            xk, chain = x, []
            for k in range(k0, self.k_last):
                xk = step_fn(xk, U_tail[:, k // M - c])
                chain.append(xk / sc)
            rest = ca.MX.zeros(nx, N - self.k_last)
            X_end = ca.horzcat(X_before, *chain, rest)
            g, _, _ = tr.task_constraints(model, X_end)
            grad = ca.gradient(ca.dot(lam, g), U_tail)
            f = ca.Function(f"hess_grad_{c}", [x, X_before, U_tail, lam], [grad])
            self._grad[c] = f.map(n, "thread", 2)
            if c == 0:
                self._grad_one = f
        self._mesh = tr.build_shooting(smoothing)[2]  # vec(U) -> the scaled mesh states (nx, N)
        self._J_diag = effort_hessian_diagonal(tr)
        self.n_w = n * K
        self.sparsity = ca.Sparsity.upper(self.n_w)
        self.calls = 0

    def hessian(self, u: np.ndarray, lam_f: float, lam_g: np.ndarray) -> np.ndarray:
        """The Lagrangian's Hessian (n K x n K, in vec(U) order: U[:, 0], U[:, 1], ...)."""
        self.calls += 1
        n, K, M, d = self.n, self.K, self.M, self.d
        u = np.asarray(u, dtype=float).ravel()
        lam_g = np.asarray(lam_g, dtype=float).ravel()
        U = u.reshape(n, K, order="F")
        H = np.zeros((n * K, n * K))
        if self.c_active and np.any(lam_g != 0.0):
            X_end = np.asarray(self._mesh(u)) * self.tr.xscale[:, None]  # (nx, N), unscaled
            x0 = self.tr.initial_state()
            base = None
            for c in self.c_active:
                k0 = c * M
                xs = x0 if k0 == 0 else X_end[:, k0 - 1]
                X_before = X_end[:, :k0] / self.tr.xscale[:, None]
                tail = U[:, c:]
                if base is None:  # the unperturbed gradient, with respect to every control
                    base = np.asarray(self._grad_one(xs, X_before, tail, lam_g)).ravel(order="F")
                cols = []
                for j in range(n):
                    t = tail.copy()
                    t[j, 0] += d
                    cols.append(t)
                G = np.asarray(
                    self._grad[c](np.tile(xs[:, None], (1, n)), np.tile(X_before, (1, n)), np.hstack(cols),
                                  np.tile(lam_g[:, None], (1, n)))
                )  # fmt: skip
                # (n, (K - c) n): the gradient with respect to U_tail, one block per perturbed control
                rows = slice(c * n, K * n)
                for j in range(n):
                    gp = G[:, j * (K - c) : (j + 1) * (K - c)].ravel(order="F")
                    H[rows, c * n + j] = (gp - base[c * n :]) / d
            # the block-lower triangle was computed; the block-upper one is its transpose
            blocks = np.repeat(np.arange(K), n)
            strict = np.where(blocks[:, None] > blocks[None, :], H, 0.0)
            diag = np.where(blocks[:, None] == blocks[None, :], H, 0.0)
            H = strict + strict.T + 0.5 * (diag + diag.T)
        H[np.diag_indices_from(H)] += float(lam_f) * self._J_diag / self.e_ref
        return H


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


def reduced_hessian_min_eig(H: np.ndarray, Jg: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray) -> float:
    """Smallest eigenvalue of H on the free controls (|lam_x| small), with the active constraints
    (|lam_g| > 0) projected out; NaN if that space is empty. H and Jg in the NLP's variables."""
    free = free_variables(lam_x)
    if free.size == 0:
        return math.nan
    return projected_min_eig(H, np.eye(H.shape[0])[:, free], np.asarray(Jg), lam_g)
