"""Smooth reach measures of a state, as CasADi expressions, for optimal control.

The analysis module measures a saved trajectory; an optimisation needs the same measure as
a differentiable function of the state x = (q, v) at one time, so that IPOPT can use it as
a constraint through the integrator's sensitivities.

* straightness S(x) = |c_n - c_0| / sum_k |c_{k+1} - c_k|, where c_k are the midpoints of the
  mass pairs (base pair k = 0): 1 for a straight arm, the same definition as
  :func:`octo_casadi.analysis.straightness`. It is smooth wherever no two consecutive
  centre-line nodes coincide (they never do in a sound arm).
* the log gap -log(1 - S): the same constraint, well scaled for IPOPT.
"""

from __future__ import annotations

import math

import casadi as ca

from ..model.arm import ArmModel

__all__ = ["GAP_EPS", "log_gap", "straightness_function"]

GAP_EPS = 1.0e-9
"""Keeps log_gap finite for a perfectly straight arm (S = 1)."""


def log_gap(S):
    """-log(1 - S + eps): the reach constraint on a log scale (SX/MX or float).

    S approaches 1 as the arm straightens, so 1 - S spans orders of magnitude between a
    bent and an extended arm; on the log scale the constraint's gradient is well scaled on
    both sides of the threshold. Monotone in S, so the feasible set is the same.
    """
    return -ca.log(1.0 + GAP_EPS - S) if isinstance(S, (ca.MX, ca.SX)) else -math.log(1.0 + GAP_EPS - S)


def straightness_function(model: ArmModel) -> ca.Function:
    """x -> S: the straightness [-] of the centre line of state x = (q, v) (8n,)."""
    x = ca.SX.sym("x", 2 * model.n_q)
    px, py = model.points(x[: model.n_q])
    cx = 0.5 * (px[0::2] + px[1::2])
    cy = 0.5 * (py[0::2] + py[1::2])
    dx, dy = cx[1:] - cx[:-1], cy[1:] - cy[:-1]
    path = ca.sum1(ca.sqrt(dx * dx + dy * dy))
    chord = ca.sqrt((cx[-1] - cx[0]) ** 2 + (cy[-1] - cy[0]) ** 2)
    return ca.Function("straightness", [x], [chord / path], ["x"], ["S"])
