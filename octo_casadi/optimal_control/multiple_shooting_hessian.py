"""The Hessian of multiple shooting's Lagrangian, interval by interval, from exact interval gradients.

Multiple shooting's variables are the controls U (n x K) and the scaled mesh states X (8n x N);
its constraints are the continuity conditions c_k = F(x_k s, u_k) / s - X_k of every mesh
interval k (x_k = X_{k-1} scaled, x_0 the fixed rest state, u_k the controls of its control
interval, s the state scale) and the task rows g(X). With IPOPT's multipliers,

    L = lam_f J(U) / e_ref + sum_k lam_k^T c_k + lam_t^T g(X),

and the second derivatives separate: lam_k^T c_k couples only (x_k, u_k) (the -X_k term is
linear), g is a function of the mesh states, J of the controls. So

    H = lam_f J'' / e_ref  +  sum_k P_k^T H_k P_k  +  lam_t^T g''(X),

with H_k = d^2 (lam_k / s)^T F(x_k s, u_k) / d(x_k, u_k)^2 ((8n + n) square; n square for k = 0,
whose start is fixed). J'' is exact (J is quadratic or linear); g'' is CasADi's symbolic
Hessian of the task rows (cheap, SX). Each H_k is the forward difference, column by column, of
the interval's exact gradient d (lam_k / s)^T F / d(x, u) (one adjoint sweep of the interval's
IDAS run, ``quad_err_con=True``; :mod:`.shooting_hessian` has why not CasADi's own second
derivatives), symmetrised:

    H_k e_j = (grad(z_k + d_j e_j) - grad(z_k)) / d_j,   z_k = (x_k, u_k),

with d_j = :data:`CONTROL_STEP` in the activations and :data:`STATE_STEP` in the scaled states. Every interval's
base and perturbed gradients are independent: they are one call of the gradient Function mapped
over all of them (``map(P, 'thread', 2)``). An interval whose multipliers are negligible
(:data:`SKIP_MULTIPLIER`; as IPOPT gives them when nothing downstream is constrained) costs nothing.
An interval whose adjoint integration fails is left out of that Hessian and recorded
(``failed_blocks``): seen once, IDAS's backward initial conditions (``IDACalcICB``) at the third
iterate of a cold-started 6-interval solve, with activations of 0.004 and multipliers of 650; the
step is then IPOPT's on a partial Hessian, and its optimality test still the exact gradient's.

Against single shooting's Hessian (:class:`~.shooting_hessian.SingleShootingHessian`) this one
differentiates each interval apart, so a change of the controls never runs through a chain of
intervals, at the cost of 8n + n + 1 interval gradients per interval instead of n + 1 chains per
control interval. Measured solves: docs/optimal_control.md, "Shooting".
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .shooting_hessian import LagrangianHessian, effort_hessian_diagonal
from .stages import free_variables, projected_min_eig

if TYPE_CHECKING:
    from .shooting import ShootingTranscription

__all__ = ["CONTROL_STEP", "STATE_STEP", "MultipleShootingHessian", "multiple_shooting_reduced_min_eig"]

CONTROL_STEP = 1e-5
"""Forward-difference step in the activations (dimensionless); our choice, measured on the tiny
check problem (tests/optimal_control/test_shooting.py): at a distal activation of 0.005 the
interval's gradient is so curved that a step of 1e-4 misses one entry by 33%, 1e-5 by 3%
(single shooting's 1e-4, :data:`~.shooting_hessian.FD_STEP`, met no activation that small)."""

SKIP_MULTIPLIER = 1e-8
"""An interval whose multipliers are all below this fraction of the largest continuity multiplier
is left out (its block is that small against the others', far below the differences' error):
the intervals after the last constrained mesh point, whose end states nothing else constrains,
have multipliers that IPOPT drives to zero."""

STATE_STEP = 1e-5
"""Forward-difference step in the scaled mesh states (q / L, v / (L / T*)); our choice: a state
moved off the area constraints is pulled back by the simulator's stiff drift control, whose
nonlinearity larger steps measure too (the test's central differences use the same step); the
gradient's integration error (~1e-7 relative) gives ~1e-2 relative noise at this step."""


class MultipleShootingHessian(LagrangianHessian):
    """hess_lag for IPOPT on a multiple-shooting NLP (``ShootingTranscription(multiple=True)``).

    ``tr``: the transcription; ``smoothing``: its stage's force-velocity smoothing;
    ``objective_scale``: e_ref, IPOPT minimises J / e_ref; ``step``, ``state_step``: the
    forward-difference steps in the activations and in the scaled states; ``workers``: the threads
    the intervals' gradients are evaluated on.
    ``hessian(w, lam_f, lam_g)``: the dense matrix in the NLP's variables (vec(U), vec(X));
    ``function()``: the CasADi Function for nlpsol's ``hess_lag`` (upper triangle, block sparse).
    """

    def __init__(
        self,
        tr: ShootingTranscription,
        smoothing: float,
        objective_scale: float,
        step: float = CONTROL_STEP,
        state_step: float = STATE_STEP,
        workers: int = 2,
    ) -> None:
        if not tr.multiple:
            raise ValueError("MultipleShootingHessian needs a multiple-shooting transcription (multiple=True)")
        self.tr, self.smoothing, self.e_ref = tr, float(smoothing), float(objective_scale)
        self.workers = int(workers)
        nx, n, N, K, M = tr.nx, tr.n, tr.N, tr.n_controls, tr.mesh
        self.nx, self.n, self.N, self.K, self.M = nx, n, N, K, M
        self.n_u, self.n_eq = n * K, nx * N
        self.n_w = self.n_u + self.n_eq
        sc = ca.DM(tr.xscale)
        z = ca.MX.sym("z", nx + n)  # (scaled start state, controls) of one interval
        lam = ca.MX.sym("lam", nx)
        xf = tr.interval(smoothing).step(z[:nx] * sc, z[nx:])
        self._grad = ca.Function(
            "interval_lagrangian_gradient", [z, lam], [ca.gradient(ca.dot(lam / sc, xf), z)], ["z", "lam"], ["grad"]
        )
        self._maps: dict[int, ca.Function] = {}
        self.steps = np.concatenate([np.full(nx, float(state_step)), np.full(n, float(step))])
        Xs = ca.MX.sym("X", nx, N)
        g_task, _, _ = tr.task_constraints(tr.model(smoothing), Xs)
        self.n_g = self.n_eq + int(g_task.numel())
        lam_t = ca.MX.sym("lam_t", g_task.numel())
        H_task = ca.hessian(ca.dot(lam_t, g_task), Xs)[0]
        self._task = ca.Function("task_hessian", [Xs, lam_t], [H_task]).expand()
        self._x0s = tr.initial_state() / tr.xscale
        self._J_diag = effort_hessian_diagonal(tr)
        pattern = np.zeros((self.n_w, self.n_w), dtype=bool)
        for k in range(N):
            idx = self.variables(k)
            pattern[np.ix_(idx, idx)] = True
        ts = self._task.sparsity_out(0)
        pattern[self.n_u + np.array(ts.row(), dtype=int), self.n_u + np.array(ts.get_col(), dtype=int)] = True
        pattern[np.diag_indices(self.n_w)] = True
        rows, cols = np.nonzero(np.triu(pattern))
        self.sparsity = ca.Sparsity.triplet(self.n_w, self.n_w, rows.tolist(), cols.tolist())
        self.calls = 0
        self.gradients = 0
        """Interval gradients evaluated so far (the cost: each is about three plain interval integrations)."""
        self.failed_blocks: list[tuple[int, int]] = []
        """(Hessian call, mesh interval) of every block left out because an integration failed."""

    def variables(self, k: int) -> np.ndarray:
        """Indices in w of mesh interval k's (x_k, u_k), in z's order; x_0 is fixed (no index)."""
        u = self.n * (k // self.M) + np.arange(self.n)
        if k == 0:
            return u
        return np.concatenate([self.n_u + self.nx * (k - 1) + np.arange(self.nx), u])

    def _mapped(self, P: int) -> ca.Function:
        if P not in self._maps:
            self._maps[P] = self._grad.map(P, "thread", self.workers)
        return self._maps[P]

    def hessian(self, w: np.ndarray, lam_f: float, lam_g: np.ndarray) -> np.ndarray:
        """The Lagrangian's Hessian (n_w x n_w) at w for the multipliers (lam_f, lam_g) of f = J / e_ref."""
        self.calls += 1
        nx, n, N, K = self.nx, self.n, self.N, self.K
        w = np.asarray(w, dtype=float).ravel()
        lam_g = np.asarray(lam_g, dtype=float).ravel()
        U = w[: self.n_u].reshape(n, K, order="F")
        X = w[self.n_u :].reshape(nx, N, order="F")
        lam_c = lam_g[: self.n_eq].reshape(nx, N, order="F")
        H = np.zeros((self.n_w, self.n_w))
        points, lams, plan = [], [], []
        big = np.abs(lam_c).max(initial=0.0)
        for k in range(N):
            if not np.abs(lam_c[:, k]).max() > SKIP_MULTIPLIER * big:
                continue
            z = np.concatenate([self._x0s if k == 0 else X[:, k - 1], U[:, k // self.M]])
            dirs = np.arange(nx, nx + n) if k == 0 else np.arange(nx + n)
            plan.append((k, len(points), dirs))
            points.append(z)
            for j in dirs:
                zp = z.copy()
                zp[j] += self.steps[j]
                points.append(zp)
            lams += [lam_c[:, k]] * (1 + dirs.size)
        if points:
            Z, L = np.column_stack(points), np.column_stack(lams)
            self.gradients += len(points)
            try:
                G = np.asarray(self._mapped(len(points))(Z, L))
            except RuntimeError:  # IDAS failed somewhere: interval by interval, to keep the others
                G = np.full((nx + n, len(points)), np.nan)
                for _, i0, dirs in plan:
                    cols = slice(i0, i0 + 1 + dirs.size)
                    try:
                        G[:, cols] = np.asarray(self._mapped(1 + dirs.size)(Z[:, cols], L[:, cols]))
                    except RuntimeError:
                        pass
            for k, i0, dirs in plan:
                if not np.isfinite(G[:, i0 : i0 + 1 + dirs.size]).all():
                    self.failed_blocks.append((self.calls, k))
                    continue  # left out: IPOPT's optimality test is still the exact gradient's
                cols = (G[:, i0 + 1 : i0 + 1 + dirs.size] - G[:, [i0]]) / self.steps[dirs]
                block = cols[dirs, :]
                idx = self.variables(k)
                H[np.ix_(idx, idx)] += 0.5 * (block + block.T)
        H[self.n_u :, self.n_u :] += np.asarray(self._task(X, lam_g[self.n_eq :]))
        H[np.diag_indices(self.n_u)] += float(lam_f) * self._J_diag / self.e_ref
        return H


def multiple_shooting_reduced_min_eig(
    H: np.ndarray,
    Jg: np.ndarray,
    lam_g: np.ndarray,
    lam_x: np.ndarray,
    n_u: int,
    n_eq: int,
    bounds: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> float:
    """Smallest eigenvalue of H on the directions that keep the continuity rows (the first n_eq of
    Jg, which fix the states from the controls) and move only the free controls
    (:func:`~.stages.free_variables` among the first n_u variables; ``bounds``: the point and its
    lower and upper bounds), the active task rows projected out; NaN if none is left."""
    free = free_variables(lam_x, n_u, *(bounds or (None, None, None)))
    if free.size == 0:
        return math.nan
    Jg = np.asarray(Jg)
    J_eq = Jg[:n_eq]
    Z = np.zeros((Jg.shape[1], free.size))
    Z[free, np.arange(free.size)] = 1.0
    Z[n_u:] = -np.linalg.solve(J_eq[:, n_u:], J_eq[:, free])
    return projected_min_eig(H, Z, Jg[n_eq:], np.asarray(lam_g)[n_eq:])
