"""Muscle force laws of Y05: the nonlinear Hill-type model (Eq. 10) and the linear one (Eq. 11).

Every function works on CasADi SX/MX/DM and on floats; the tension is positive when the
muscle pulls its two ends together.

Force-length curves (our choice, Y05 publishes only their plot, Fig. 4A, from unpublished
data of Matzner & Hochner). A family of shapes is offered (``active_curve``, ``passive_curve``:
see :func:`active_force_length` and :func:`passive_force_length`); the defaults are

* active, F_a(x) = (1 - ((x - 1) / w)^2)_+^2 with w = 1 - 0.4: peak 1 at l0, zero with zero
  slope at 0.4 l0 (where Y05's linear fit puts the zero of both curves) and 1.6 l0 (our
  symmetric choice),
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

import math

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
    """Normalised active force F_a at normalised length x = l / l0 [-], of the shape ``p.active_curve``.

    Every member peaks at F_a(1) = 1 and vanishes at 1 -/+ w, w = 1 - ``active_zero_length``
    (0.4 and 1.6 l0 by default: 0.4 l0 is where Y05's linear fit puts zero force, 1.6 l0 our
    symmetric choice), zero outside:

    * ``"quartic"`` (our choice, the default): (1 - z^2)_+^2, z = (x - 1) / w; zero slope at the ends;
    * ``"parabola"``: (1 - z^2)_+ (our choice: the simplest polynomial with these conditions); a kink
      at the ends;
    * ``"gaussian"``: (exp(-((x - 1)/b)^2) - e)_+ / (1 - e), e = exp(-(w/b)^2): the Gaussian of
      Thelen (2003), exp(-(x - 1)^2 / gamma) with gamma = 0.45 (b = 0.67), narrowed (b =
      ``active_gaussian_width`` = 0.3, our choice), shifted and rescaled so that it vanishes at the ends.
    """
    w = 1.0 - p.active_zero_length
    z = (x - 1.0) / w
    if p.active_curve == "parabola":
        return ca.fmax(1.0 - z * z, 0.0)
    if p.active_curve == "gaussian":
        floor = math.exp(-((w / p.active_gaussian_width) ** 2))
        bell = ca.exp(-(((x - 1.0) / p.active_gaussian_width) ** 2))
        return ca.fmax(bell - floor, 0.0) / (1.0 - floor)
    return ca.fmax(1.0 - z * z, 0.0) ** 2


def _passive_shape(z, p: NonlinearMuscleParameters):
    """The passive curve ``p.passive_curve`` and its integral at z = (x - slack)_+ / (unit - slack) >= 0.

    Each is normalised to 1 at z = 1 (x = ``passive_unit_length``), so the curves differ in shape,
    not in the force they give there. Returns (F, integral of F over z from 0) [-].
    """
    if p.passive_curve == "exponential":
        k = p.passive_exponential_shape
        norm = math.expm1(k) - k
        ekz = ca.exp(k * z)
        return (ekz - 1.0 - k * z) / norm, ((ekz - 1.0) / k - z - 0.5 * k * z * z) / norm
    if p.passive_curve == "toe_linear":
        zt = p.passive_toe_fraction
        norm = 1.0 - 0.5 * zt
        beyond = ca.fmax(z - zt, 0.0)
        return (z * z - beyond * beyond) / (2.0 * zt * norm), (z**3 - beyond**3) / (6.0 * zt * norm)
    k = p.passive_exponent
    return z**k, z ** (k + 1.0) / (k + 1.0)


def passive_force_length(x, p: NonlinearMuscleParameters):
    """Normalised passive force F_p at normalised length x = l / l0 [-], of the shape ``p.passive_curve``.

    Zero up to the slack (relaxed) length x_s = ``passive_slack_length`` (Y05 footnote 6), with zero
    slope there; ``passive_scale`` times 1 at x_u = ``passive_unit_length``. With z = (x - x_s)_+ /
    (x_u - x_s):

    * ``"cubic"`` (our choice, the default): z^k, k = ``passive_exponent`` (C2 at x_s for k = 3);
    * ``"exponential"``: (e^(k z) - 1 - k z) / (e^k - 1 - k), adapted from the exponential
      parallel-elastic curve of Thelen (2003), (e^(k (x - 1)/eps0) - 1) / (e^k - 1) with k_PE = 4
      (k = ``passive_exponential_shape``): its onset moved to the slack length, its span to
      [x_s, x_u], and its tangent at the onset taken off so that it starts with zero slope (C1);
    * ``"toe_linear"``: quadratic toe then linear, g(z) = z^2 / (2 z_t) up to z_t =
      ``passive_toe_fraction``, z - z_t/2 beyond, over g(1) (C1): our choice, the toe-and-linear
      form of tendon curves (Zajac 1989) used for the parallel element.
    """
    span = p.passive_unit_length - p.passive_slack_length
    force, _ = _passive_shape(ca.fmax(x - p.passive_slack_length, 0.0) / span, p)
    return p.passive_scale * force


def passive_energy(x, p: NonlinearMuscleParameters):
    """Integral of F_p from the slack length to x, in units of l0 (so E = A sigma_max l0 this)."""
    span = p.passive_unit_length - p.passive_slack_length
    _, integral = _passive_shape(ca.fmax(x - p.passive_slack_length, 0.0) / span, p)
    return p.passive_scale * span * integral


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
