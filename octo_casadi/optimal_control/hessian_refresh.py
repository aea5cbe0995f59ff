"""A single-shooting Hessian refreshed every few iterations, symmetric-rank-one updated in between.

Most of a single-shooting iteration is its Hessian (:class:`~.shooting_hessian.SingleShootingHessian`:
one chained adjoint gradient per control, 70-82% of the wall time of the measured 4- and 8-segment
solves). Its constraint part C = sum_i lam_i d^2 g_i / dU^2 is what costs; the effort's part is
exact and free. :class:`RefreshedHessian` takes C by those forward differences at the first
iterate and every ``refresh``-th one after, and in between updates the last C by the symmetric
rank-one (SR1) formula from the secant pair

    s = U_k - U_{k-1},    y = (J_g(U_k) - J_g(U_{k-1}))^T lam_k,

whose Jacobians IPOPT has already asked for (:class:`~.shooting_hessian.ConstraintJacobian`): the
update costs no integration. SR1, not BFGS, because C is indefinite (eigenvalues of both signs,
measured; docs/optimal_control.md, "Why IPOPT wandered"): BFGS keeps its matrix positive definite
and cannot represent it. The update is skipped when its denominator is small (the standard rule,
|r^T s| <= ``SR1_SKIP`` |r| |s|, r = y - C s; or when the secant is already met to rounding), so that it stays bounded.

With ``secant_tol`` the refresh is also taken as soon as the last matrix fails to predict the
step: its relative secant error |y - C s| / |y| above ``secant_tol`` (the SR1 model's own measure of
how far the curvature moved since it was taken) brings the exact Hessian forward to this iterate,
``refresh`` staying the longest run of updates. Every secant error met is kept
(``secant_errors``), so a run reports how good the updated matrices were.

The certificate is unchanged: IPOPT's optimality test uses the exact gradient, and the reduced
Hessian at the answer is a fresh exact one (:meth:`~.shooting.ShootingTranscription.reduced_hessian_min_eig`).
Only IPOPT's steps see the approximation, which may take more iterations than the exact Hessian;
the trade is measured in docs/optimal_control.md, "Hessian refresh".
"""

from __future__ import annotations

import numpy as np

from ..parameters import ParameterError
from .shooting_hessian import ConstraintJacobian, LagrangianHessian, SingleShootingHessian, effort_hessian_diagonal

__all__ = ["SR1_SKIP", "RefreshedHessian", "check_refresh"]

SR1_SKIP = 1e-8
"""The SR1 update is skipped when |r^T s| <= SR1_SKIP |r| |s| (r = y - C s); the usual safeguard
(Nocedal & Wright, Numerical Optimization, 2nd ed., eq. 6.26)."""


def check_refresh(refresh: object, secant_tol: object, applies: bool, where: str) -> None:
    """Refuse a refresh period that is not an integer >= 1, a secant tolerance that is not a
    positive number (or None) or comes without a period > 1, and either away from single
    shooting's exact Hessian (``applies`` False; ``where`` names what it was asked for)."""
    if not (isinstance(refresh, int) and not isinstance(refresh, bool) and refresh >= 1):
        raise ParameterError(f"hessian_refresh = {refresh!r} is out of range: use an integer >= 1")
    if secant_tol is not None and not (
        isinstance(secant_tol, int | float) and not isinstance(secant_tol, bool) and 0 < secant_tol < float("inf")
    ):
        raise ParameterError(f"hessian_secant_tol = {secant_tol!r} is out of range: use a number > 0, or None")
    if secant_tol is not None and refresh == 1:
        raise ParameterError(
            f"hessian_secant_tol = {secant_tol} needs hessian_refresh > 1 (with 1 every Hessian is exact)"
        )
    if not applies:
        if refresh > 1:
            raise ParameterError(f"hessian_refresh = {refresh} is for {where}: use 1")
        if secant_tol is not None:
            raise ParameterError(f"hessian_secant_tol = {secant_tol} is for {where}: leave it unset")


class RefreshedHessian(LagrangianHessian):
    """hess_lag of ``exact`` (its constraint part) every ``refresh``-th call, SR1-updated in between.

    ``exact``: the forward-difference Hessian, whose ``jacobian`` (IPOPT's ``jac_g``) gives the
    secant pairs; ``refresh``: 1 is ``exact`` itself at every iterate; ``secant_tol``: refresh
    early when the relative secant error exceeds it (None: only every ``refresh``-th call).
    ``exact_calls`` counts the refreshes (``early`` those brought forward by ``secant_tol``),
    ``updates`` and ``skipped`` the SR1 updates made and skipped, ``secant_errors`` every
    relative secant error |y - C s| / |y| met between refreshes.
    """

    def __init__(self, exact: SingleShootingHessian, refresh: int, secant_tol: float | None = None) -> None:
        if exact.jacobian is None:
            raise ValueError("RefreshedHessian needs the exact Hessian's ConstraintJacobian (jacobian=...)")
        check_refresh(refresh, secant_tol, True, "")
        self.exact, self.refresh, self.secant_tol = exact, refresh, secant_tol
        self.early = 0
        self.secant_errors: list[float] = []
        self.jacobian: ConstraintJacobian = exact.jacobian
        self.n_w, self.n_g, self.sparsity = exact.n_w, exact.n_g, exact.sparsity
        self.calls = 0
        self.exact_calls = 0
        self.updates = 0
        self.skipped = 0
        self._C: np.ndarray | None = None
        self._u: np.ndarray | None = None
        self._J: np.ndarray | None = None
        self._since = 0
        self._J_diag = effort_hessian_diagonal(exact.tr)

    @property
    def failed_columns(self) -> list[tuple[int, int]]:
        return self.exact.failed_columns

    def _jacobian_at(self, u: np.ndarray) -> np.ndarray:
        known = self.jacobian.at(u)
        if known is None:
            self.jacobian.evaluate(u)
            known = self.jacobian.at(u)
        return np.array(known[0], dtype=float)

    def hessian(self, u: np.ndarray, lam_f: float, lam_g: np.ndarray) -> np.ndarray:
        """The Lagrangian's Hessian (n K x n K, vec(U) order) for IPOPT's step at (u, lam_f, lam_g)."""
        self.calls += 1
        u = np.asarray(u, dtype=float).ravel()
        lam_g = np.asarray(lam_g, dtype=float).ravel()
        J = self._jacobian_at(u)
        due = self._C is None or self._since + 1 >= self.refresh
        if not due:
            s = u - self._u
            y = (J - self._J).T @ lam_g
            r = y - self._C @ s
            err = float(np.linalg.norm(r) / max(np.linalg.norm(y), 1e-300))
            self.secant_errors.append(err)
            if self.secant_tol is not None and err > self.secant_tol:
                due = True
                self.early += 1
        if due:
            self._C = self.exact.hessian(u, 0.0, lam_g)  # the constraint part alone
            self.exact_calls += 1
            self._since = 0
        else:
            den = float(r @ s)
            met = np.linalg.norm(r) <= 1e-12 * max(np.linalg.norm(y), np.linalg.norm(self._C @ s))
            if not met and abs(den) > SR1_SKIP * np.linalg.norm(r) * np.linalg.norm(s):
                self._C = self._C + np.outer(r, r) / den
                self.updates += 1
            else:
                self.skipped += 1
            self._since += 1
        self._u, self._J = u, J
        H = self._C.copy()
        H[np.diag_indices_from(H)] += float(lam_f) * self._J_diag / self.exact.e_ref
        return H
