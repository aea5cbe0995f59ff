"""Muscle force laws of Y05: the nonlinear Hill-type model (Eq. 10) and the linear one (Eq. 11).

Every function works on CasADi SX/MX/DM and on floats; the tension is positive when the
muscle pulls its two ends together.

Force-length curves (our choice, Y05 publishes only their plot, Fig. 4A, from unpublished
data of Matzner & Hochner):

* active, F_a(x) = (1 - ((x - 1) / w)^2)_+^2 with w = 1 - 0.4: peak 1 at l0, zero with zero
  slope at 0.4 l0 (where Y05's linear fit puts the zero of both curves) and 1.6 l0,
  smooth in between;
* passive, F_p(x) = ((x - x_s)_+ / (x_u - x_s))^k with slack length x_s = 0.8 l0 (the relaxed
  length: footnote 6), F_p(x_u = 1.5) = 1 and k = 3, so the curve is twice continuously
  differentiable where the muscle goes slack. A kinked curve (k = 1) is what stops the
  trajectory from converging as tolerances tighten.

Force-velocity (Y05, piecewise linear after Zajac 1989): F_v = 0 for v* <= -1, 1 + v* for
-1 < v* < 0.8, 1.8 beyond, with v* = (dl/dt) / (vmax l0). A positive smoothing width
rounds its two corners (an option; the default is Y05's curve exactly).

Parallel viscosity (our choice, default on): Eq. 10 damps a muscle only through its active
part, so an unactivated muscle is a pure spring. We add the linear model's viscous element
alpha0 A / l_r dl/dt (alpha0 = 9 N s/m^2, Y05 Eq. 11), some 450 times weaker than the
force-velocity damping of an active muscle at ac_a = 0.625; ``passive_damping = 0``
restores Eq. 10 exactly.
"""

from __future__ import annotations

import casadi as ca

from ..parameters import LinearMuscleParameters, NonlinearMuscleParameters

__all__ = [
    "active_force_length",
    "force_velocity",
    "linear_passive_energy",
    "linear_tension",
    "nonlinear_tension",
    "passive_energy",
    "passive_force_length",
]

FV_MAX = 1.8
"""Plateau of the force-velocity curve in lengthening (Y05, after Zajac 1989) [-]."""


def active_force_length(x, p: NonlinearMuscleParameters):
    """Normalised active force F_a at normalised length x = l / l0 [-]."""
    half_width = 1.0 - p.active_zero_length
    u = 1.0 - ((x - 1.0) / half_width) ** 2
    return ca.fmax(u, 0.0) ** 2


def passive_force_length(x, p: NonlinearMuscleParameters):
    """Normalised passive force F_p at normalised length x = l / l0 [-]."""
    span = p.passive_unit_length - p.passive_slack_length
    return (ca.fmax(x - p.passive_slack_length, 0.0) / span) ** p.passive_exponent


def passive_energy(x, p: NonlinearMuscleParameters):
    """Integral of F_p from the slack length to x, in units of l0 (so E = A sigma_max l0 this)."""
    span = p.passive_unit_length - p.passive_slack_length
    k = p.passive_exponent
    return span * (ca.fmax(x - p.passive_slack_length, 0.0) / span) ** (k + 1.0) / (k + 1.0)


def _softplus(y):
    """log(1 + exp(y)), written so that it neither overflows nor loses precision."""
    return ca.fmax(y, 0.0) + ca.log1p(ca.exp(-ca.fabs(y)))


def force_velocity(v_star, p: NonlinearMuscleParameters):
    """Normalised force-velocity factor F_v at v* = v / vmax (Y05, Fig. 4B) [-]."""
    y = 1.0 + v_star
    eps = p.force_velocity_smoothing
    if eps == 0.0:
        return ca.fmin(ca.fmax(y, 0.0), FV_MAX)
    return eps * _softplus(y / eps) - eps * _softplus((y - FV_MAX) / eps)


def nonlinear_tension(length, velocity, activation, area, relaxed_length, optimal_length, p: NonlinearMuscleParameters):
    """Tension of the Hill-type muscle, Y05 Eq. 10, plus the parallel viscosity [N].

    Parameters
    ----------
    length : muscle length l [m]; velocity : dl/dt [m/s]; activation : a in [0, 1];
    area : cross-section A [m^2]; relaxed_length : l_r [m]; optimal_length : l0 [m].
    """
    x = length / optimal_length
    v_star = velocity / (p.max_shortening_velocity * optimal_length)
    hill = (
        area
        * p.max_stress
        * (activation * active_force_length(x, p) * force_velocity(v_star, p) + passive_force_length(x, p))
    )
    return hill + p.passive_damping * area / relaxed_length * velocity


def linear_coefficients(area, relaxed_length, optimal_length, p: LinearMuscleParameters):
    """k0 [N/m], kmax [N/m] and alpha [N s/m] of Y05 Eq. 11.

    Stiffness (or alpha0) times the relaxed cross-section, over the relaxed length l_r
    (Y05's text) or over l0 (``stiffness_length = 'optimal'``, Y05 Fig. 4C).
    """
    ref = relaxed_length if p.stiffness_length == "relaxed" else optimal_length
    return (
        p.passive_stiffness * area / ref,
        p.active_stiffness * area / ref,
        p.damping * area / ref,
    )


def linear_tension(length, velocity, activation, area, relaxed_length, optimal_length, p: LinearMuscleParameters):
    """Tension of the damped linear spring, Y05 Eq. 11 [N]; l_rest = 0.4 l0."""
    k0, kmax, alpha = linear_coefficients(area, relaxed_length, optimal_length, p)
    rest = p.rest_length_ratio * optimal_length
    return (k0 + kmax * activation) * (length - rest) + alpha * velocity


def linear_passive_energy(length, area, relaxed_length, optimal_length, p: LinearMuscleParameters):
    """Elastic energy of the passive spring k0, (k0/2)(l - l_rest)^2 [J]."""
    k0, _, _ = linear_coefficients(area, relaxed_length, optimal_length, p)
    rest = p.rest_length_ratio * optimal_length
    return 0.5 * k0 * (length - rest) ** 2
