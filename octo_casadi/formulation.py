"""From the symbolic model to equations an integrator can solve.

The arm obeys the index-3 DAE (Y05 Eq. 1 and App. B)

    M q'' = f(q, q', a(t)) + G(q)^T p,        s(q) = s_c.

Both formulations here reduce it to index 1 at acceleration level, with Baumgarte drift
control: c = s(q) - s_c is made to obey c'' + k_v c' + k_p c = 0, i.e.

    G q'' = gamma - k_v G q' - k_p (s(q) - s_c),       gamma = -(dG/dt) q'.

* :func:`build_dae` keeps the pressures p as algebraic states z (for IDAS): the algebraic
  equation is the line above with q'' = M^-1 (f + G^T p) substituted, linear in p.
* :func:`build_ode` eliminates them (for CVODES): p solves the tridiagonal, symmetric
  positive definite system (G M^-1 G^T) p = rhs (Y05 Eq. 4), written out as a symbolic
  Thomas recursion, O(n) operations.

Both share the state x = (q, v), the parameters theta of the activation command (the
integrator's ``p``) and its controls u. Time (the model's symbol ``model.t``) enters through
the activation and the external perturbation; f is ``model.force + model.external_force``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from .model.activation import Activation
from .model.arm import ArmModel
from .parameters import ParameterError

__all__ = [
    "Formulation",
    "applied_force",
    "build_dae",
    "build_formulation",
    "build_ode",
    "consistent_state",
    "project_state",
    "tridiagonal_solve",
]


@dataclass(frozen=True)
class Formulation:
    """Semi-explicit equations in CasADi's integrator form, plus helpers.

    ``dae`` has keys x, z (DAE only), p, u, t, ode and alg (DAE only).
    """

    kind: Literal["dae", "ode"]
    model: ArmModel
    activation: Activation
    dae: dict
    pressure: ca.Function
    """(t, x, theta, u) -> p: the consistent pressures [N/m] (2-D: pressure times depth) of a state."""
    segment_activation: ca.Function
    """(t, theta, u) -> a: the segment activations [-]."""
    acceleration: ca.Function
    """(t, x, theta, u) -> q'' [m/s^2] with the consistent pressures."""

    @property
    def n_x(self) -> int:
        return 2 * self.model.n_q


def tridiagonal_solve(A: ca.SX, b: ca.SX) -> ca.SX:
    """Solve A x = b for a symmetric positive definite tridiagonal SX matrix A (Thomas algorithm).

    No pivoting is needed for SPD matrices; the cost is O(n) symbolic operations, so the
    eliminated ODE stays as cheap to evaluate as the DAE.
    """
    n = A.shape[0]
    c_prime = [None] * n
    d_prime = [None] * n
    m = A[0, 0]
    c_prime[0] = A[0, 1] / m if n > 1 else None
    d_prime[0] = b[0] / m
    for i in range(1, n):
        m = A[i, i] - A[i, i - 1] * c_prime[i - 1]
        c_prime[i] = A[i, i + 1] / m if i < n - 1 else None
        d_prime[i] = (b[i] - A[i, i - 1] * d_prime[i - 1]) / m
    x = [None] * n
    x[-1] = d_prime[-1]
    for i in range(n - 2, -1, -1):
        x[i] = d_prime[i] - c_prime[i] * x[i + 1]
    return ca.vertcat(*x)


def _symbols(model: ArmModel, activation: Activation):
    activation.check(model.n_segments)
    t = model.t  # the model's own time symbol, so that the external force is in the same t
    theta = ca.SX.sym("theta", activation.n_parameters)
    u = ca.SX.sym("u", activation.n_controls)
    a = activation.expression(t, theta, u, model.n_segments)
    force = applied_force(model)
    force = ca.substitute(force, model.a, a)
    return t, theta, u, a, force


def applied_force(model: ArmModel) -> ca.SX:
    """The force the equations of motion use: model.force + model.external_force (4n,) [N].

    Without a perturbation the external force has no nonzeros and ``model.force`` is returned
    itself, so the unperturbed equations are exactly what they were.
    """
    if model.external_force.nnz() == 0:
        return model.force
    return model.force + model.external_force


def _drift_rhs(model: ArmModel) -> ca.SX:
    """gamma - k_v G v - k_p (s - s_c): what G q'' must equal [m^2/s^2]."""
    k = model.params.constraint
    G, v = model.jacobian, model.v
    return model.gamma - k.velocity_gain * ca.mtimes(G, v) - k.position_gain * (model.areas - ca.DM(model.target_area))


def _eliminated_pressure(model: ArmModel, force: ca.SX) -> ca.SX:
    G = model.jacobian
    A = ca.mtimes(G, model.inverse_mass(G.T))
    rhs = _drift_rhs(model) - ca.mtimes(G, model.inverse_mass(force))
    return tridiagonal_solve(A, rhs)


def _common(kind, model, activation, t, theta, u, a, force, p_expr, dae) -> Formulation:
    x = ca.vertcat(model.q, model.v)
    acc = model.inverse_mass(force + ca.mtimes(model.jacobian.T, p_expr))
    return Formulation(
        kind=kind,
        model=model,
        activation=activation,
        dae=dae,
        pressure=ca.Function("pressure", [t, x, theta, u], [p_expr], ["t", "x", "theta", "u"], ["p"]),
        segment_activation=ca.Function("activation", [t, theta, u], [a], ["t", "theta", "u"], ["a"]),
        acceleration=ca.Function("acceleration", [t, x, theta, u], [acc], ["t", "x", "theta", "u"], ["qdd"]),
    )


def build_dae(model: ArmModel, activation: Activation) -> Formulation:
    """Index-1 DAE with the pressures as algebraic states (for IDAS)."""
    t, theta, u, a, force = _symbols(model, activation)
    p = ca.SX.sym("p", model.n_segments)
    acc = model.inverse_mass(force + ca.mtimes(model.jacobian.T, p))
    alg = ca.mtimes(model.jacobian, acc) - _drift_rhs(model)
    dae = {
        "x": ca.vertcat(model.q, model.v),
        "z": p,
        "p": theta,
        "u": u,
        "t": t,
        "ode": ca.vertcat(model.v, acc),
        "alg": alg,
    }
    return _common("dae", model, activation, t, theta, u, a, force, _eliminated_pressure(model, force), dae)


def build_ode(model: ArmModel, activation: Activation) -> Formulation:
    """ODE with the pressures eliminated (for CVODES)."""
    t, theta, u, a, force = _symbols(model, activation)
    p_expr = _eliminated_pressure(model, force)
    acc = model.inverse_mass(force + ca.mtimes(model.jacobian.T, p_expr))
    dae = {"x": ca.vertcat(model.q, model.v), "p": theta, "u": u, "t": t, "ode": ca.vertcat(model.v, acc)}
    return _common("ode", model, activation, t, theta, u, a, force, p_expr, dae)


def build_formulation(model: ArmModel, activation: Activation, solver: str) -> Formulation:
    """The formulation each solver needs: the DAE for IDAS, the ODE for CVODES."""
    if solver == "idas":
        return build_dae(model, activation)
    if solver == "cvodes":
        return build_ode(model, activation)
    raise ValueError(f"solver = {solver!r} is not allowed: use 'idas' or 'cvodes'")


def consistent_state(
    model: ArmModel, q: np.ndarray, v: np.ndarray, iterations: int = 20
) -> tuple[np.ndarray, np.ndarray]:
    """Project (q, v) onto the constraints: s(q) = s_c and G(q) v = 0 (see :func:`project_state`)."""
    area = model.function("areas")
    jac = model.function("constraint_jacobian")

    def constraint(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(area(q)).ravel() - model.target_area, np.asarray(jac(q))

    return project_state(constraint, model.mass, model.target_area, q, v, iterations)


def project_state(
    constraint: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    mass: np.ndarray,
    target_area: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    iterations: int = 20,
) -> tuple[np.ndarray, np.ndarray]:
    """Project (q, v) onto the constraints: s(q) = s_c and G(q) v = 0.

    ``constraint(q)`` gives the residuals s(q) - s_c [m^2] and their Jacobian G [m]; ``mass``
    the diagonal of M per free coordinate [kg]. Positions by Gauss-Newton steps of minimal
    mass-weighted change; velocities by the mass-weighted projection onto the null space of G.
    Returns new arrays.
    """
    w = 1.0 / np.asarray(mass, dtype=float)
    q, v = np.array(q, dtype=float), np.array(v, dtype=float)
    for name, value in (("q", q), ("v", v)):
        if value.shape != w.shape or not np.all(np.isfinite(value)):
            raise ParameterError(
                f"initial {name} has shape {value.shape}{'' if np.all(np.isfinite(value)) else ' with NaN or Inf'}: "
                f"use ({w.size},) finite numbers, x and y of each free mass (ArmLayout order)"
            )
    try:
        for _ in range(iterations):
            r, G = constraint(q)
            if np.max(np.abs(r) / target_area) < 1e-14:
                break
            q -= w * (G.T @ np.linalg.solve((G * w) @ G.T, r))
        G = constraint(q)[1]
        v -= w * (G.T @ np.linalg.solve((G * w) @ G.T, G @ v))
    except np.linalg.LinAlgError:
        raise ParameterError(
            "initial q: the area constraints cannot be satisfied from these positions (their Jacobian is singular, "
            "e.g. masses that coincide): start from positions of a sound arm, such as the model's posture q0"
        ) from None
    return q, v
