"""The external perturbation of ``params.perturbation`` (docs/model.md, "External perturbation").

A force pulse shared equally by the mass pairs in the perturbation's region, or a water current
around them whose force is the change of the one drag law, drag(v - w) - drag(v); both switched on
and off by a C2 smoothstep window in time. :func:`~octo_casadi.model.arm.build_arm_model` adds it
to the applied force as f_ext(t, q, v).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..parameters import ArmParameters

__all__ = ["external_point_force", "perturbation_window", "perturbed_pairs", "smoothstep"]


def smoothstep(x):
    """C2 smoothstep [-]: 0 for x <= 0, 10 x^3 - 15 x^4 + 6 x^5 on [0, 1], 1 for x >= 1 (SX or float)."""
    x = ca.fmin(ca.fmax(x, 0.0), 1.0)
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


def perturbation_window(t, start: float, duration: float, ramp: float):
    """The perturbation's time window [-] at time t [s] (docs/model.md, "External perturbation").

    Zero before ``start`` and from ``start + duration`` on, one between ``start + ramp`` and
    ``start + duration - ramp``, a C2 smoothstep on each ramp (its integral is ``duration - ramp``);
    ``ramp = 0`` is the rectangular window on [start, start + duration).
    """
    if ramp == 0.0:
        return ca.if_else(ca.logic_and(t >= start, t < start + duration), 1.0, 0.0)
    return smoothstep((t - start) / ramp) * smoothstep((start + duration - t) / ramp)


def perturbed_pairs(params: ArmParameters) -> np.ndarray:
    """Indices i = 0..n of the mass pairs whose rest position i/n lies in the perturbation's region.

    A pulse never acts on the clamped base pair 0 (it would do nothing); a current includes it when
    the region starts at 0 (the water flows past the base too, and the base corners' relative
    velocity enters the drag of compartment 0).
    """
    pert = params.perturbation
    n = params.geometry.n_segments
    lo, hi = pert.region
    frac = np.arange(n + 1) / n
    tol = 1e-12
    pairs = np.flatnonzero((frac >= lo - tol) & (frac <= hi + tol))
    if pert.kind == "pulse":
        pairs = pairs[pairs > 0]
    if not np.any(pairs > 0):
        from ..parameters import ParameterError

        raise ParameterError(
            f"perturbation.region = {(lo, hi)!r} holds no free mass pair of a {n}-segment arm (pair i sits at "
            f"i/n = i/{n}, pair 0 is clamped): widen the region"
        )
    return pairs


def external_point_force(params: ArmParameters, n_points: int, t, drag_on_points, vx, vy, drag_now) -> tuple | None:
    """f_ext(t, q, v) of ``params.perturbation`` on each of the ``n_points`` masses [N], as (fx, fy); None without one.

    ``drag_on_points(ux, uy)`` is the model's drag for point velocities relative to the water and
    ``drag_now`` its value at the points' own velocities (vx, vy), so that a current's force is the
    change of the one drag law, drag(v - w) - drag(v).
    """
    pert = params.perturbation
    if pert.kind == "none":
        return None
    window = perturbation_window(t, pert.start, pert.duration, pert.ramp)
    pairs = perturbed_pairs(params)
    points = np.concatenate([2 * pairs, 2 * pairs + 1])  # ventral and dorsal mass of each pair
    on = np.zeros(n_points)
    on[points] = 1.0
    if pert.kind == "pulse":
        share = on / np.count_nonzero(on)  # the total force, shared equally
        fx, fy = pert.force
        return ca.SX(ca.DM(fx * share)) * window, ca.SX(ca.DM(fy * share)) * window
    # current: the water moves at w(t) = window(t) (ux, uy) around the chosen pairs
    ux, uy = pert.velocity
    rel = drag_on_points(vx - ca.DM(ux * on) * window, vy - ca.DM(uy * on) * window)
    per_x, per_y, tan_x, tan_y = (r - d for r, d in zip(rel, drag_now, strict=True))
    return per_x + tan_x, per_y + tan_y
