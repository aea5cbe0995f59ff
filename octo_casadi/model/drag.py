"""Water drag on the compartments, Y05 Eqs. 6-7.

Each compartment is treated as a cylinder segment along its current centre-line axis
(from the midpoint of one mass pair to the next) of length l and radius r = half its
current width (the mean of its two transverse muscle lengths). Its velocity is split
into the components along the axis (u_t) and normal to it (u_n):

    d_per = -1/2 rho_w c_per P_a |u_n| u_n n,   P_a = 2 r l       (Eq. 6)
    d_tan = -1/2 rho_w c_tan S_a |u_t| u_t t,   S_a = 2 pi r l    (Eq. 7)

|u| u is written with fabs, which CasADi differentiates to 2 |u|: the model stays
continuously differentiable at u = 0. The Reynolds-dependent option uses
c_per = 1 + 10 Re_n^-2/3 (Re_n = 2 r |u_n| / nu) and c_tan = 0.64 Re_t^-1/2
(Re_t = l |u_t| / nu, l the compartment's length: our reading of Y05's 'cumulative
cylinder's length'), with |u| floored smoothly in the Reynolds numbers only. The radius r
is the current width's half by default; ``drag.radius = 'relaxed'`` uses the relaxed width.
"""

from __future__ import annotations

import math

import casadi as ca

from ..parameters import DragParameters, EnvironmentParameters

__all__ = ["DragTerms", "compartment_drag"]


class DragTerms:
    """Perpendicular and tangential drag forces of one set of velocities (SX columns)."""

    def __init__(self, per_x, per_y, tan_x, tan_y):
        self.per_x, self.per_y, self.tan_x, self.tan_y = per_x, per_y, tan_x, tan_y


def _coefficients(u_n, u_t, radius, length, drag: DragParameters, env: EnvironmentParameters):
    if drag.model == "reynolds":
        floor2 = drag.reynolds_velocity_floor**2
        re_n = 2.0 * radius * ca.sqrt(u_n * u_n + floor2) / env.kinematic_viscosity
        re_t = length * ca.sqrt(u_t * u_t + floor2) / env.kinematic_viscosity
        return 1.0 + 10.0 * re_n ** (-2.0 / 3.0), 0.64 * re_t ** (-0.5)
    return drag.c_per, drag.c_tan


def compartment_drag(vx, vy, tx, ty, radius, length, drag: DragParameters, env: EnvironmentParameters) -> DragTerms:
    """Drag forces [N] on bodies of the given radius [m] and length [m] moving at (vx, vy) [m/s].

    (tx, ty) is the unit axis of each compartment; the normal is (-ty, tx).
    """
    nx, ny = -ty, tx
    u_n = vx * nx + vy * ny
    u_t = vx * tx + vy * ty
    c_per, c_tan = _coefficients(u_n, u_t, radius, length, drag, env)
    k_per = 0.5 * env.water_density * c_per * (2.0 * radius * length)
    k_tan = 0.5 * env.water_density * c_tan * (2.0 * math.pi * radius * length)
    d_n = -k_per * ca.fabs(u_n) * u_n
    d_t = -k_tan * ca.fabs(u_t) * u_t
    return DragTerms(d_n * nx, d_n * ny, d_t * tx, d_t * ty)
