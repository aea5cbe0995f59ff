"""The reach constraint of the minimal-amplitude problem, as a CasADi callback IPOPT can call.

IPOPT sees g(w) = log gap of S(T*; theta(w)) (:func:`~octo_casadi.optimal_control.measure.log_gap`)
and its exact gradient, both from one integration of the forward variational equations
(:class:`~octo_casadi.optimal_control.sensitivity.ForwardReach`).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..integration.interrupt import interrupt_requested
from .measure import GAP_EPS, log_gap
from .sensitivity import ForwardReach

__all__ = ["ReachConstraint", "ReachConstraintJacobian"]


class ReachConstraint(ca.Callback):
    """w -> log gap of S(T*; theta(w)), with the exact gradient from a :class:`ForwardReach`, for IPOPT.

    One augmented integration gives the value and the gradient; it is cached per w, since
    IPOPT asks for the Jacobian at points whose value it has just evaluated.
    """

    def __init__(self, reach: ForwardReach, theta_of, n_w: int) -> None:
        ca.Callback.__init__(self)
        self.reach, self.theta_of, self.n_w = reach, theta_of, n_w
        self._last: tuple[tuple[float, ...], float, np.ndarray] | None = None
        self._jacobian = None
        self.construct("reach_constraint", {"enable_fd": False})

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.n_w, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(1, 1)

    def value(self, w: np.ndarray) -> tuple[float, np.ndarray]:
        """(log gap, its gradient with respect to w)."""
        key = tuple(float(v) for v in w)
        # After Ctrl-C: no more integrations, and no traceback from this callback; the last value
        # stands in (NaN before any) and IPOPT stops at its next iteration.
        if self._last is None or (self._last[0] != key and not interrupt_requested()):
            try:
                S, dS = self.reach(self.theta_of(np.asarray(key)))
            except BaseException:
                if not interrupt_requested():
                    raise
                S, dS = (math.nan, np.full(len(key), math.nan)) if self._last is None else self._last[1:]
            self._last = (key, S, dS)
        _, S, dS = self._last
        return log_gap(S), dS / (1.0 + GAP_EPS - S)

    def eval(self, arg):
        return [self.value(np.asarray(arg[0]).ravel())[0]]

    def has_jacobian(self) -> bool:
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jacobian = ReachConstraintJacobian(name, self, opts)
        return self._jacobian


class ReachConstraintJacobian(ca.Callback):
    """(w, g) -> dg/dw of a :class:`ReachConstraint`."""

    def __init__(self, name: str, parent: ReachConstraint, opts: dict) -> None:
        ca.Callback.__init__(self)
        self.parent = parent
        self.construct(name, {**opts, "enable_fd": False})

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.parent.n_w, 1) if i == 0 else ca.Sparsity.dense(1, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(1, self.parent.n_w)

    def eval(self, arg):
        return [ca.DM(self.parent.value(np.asarray(arg[0]).ravel())[1]).T]
