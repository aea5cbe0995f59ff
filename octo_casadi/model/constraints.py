"""The constant-area (constant-volume) constraints of Y05 Appendices A and B.

Each compartment's area is the shoelace sum over its four corners, taken in the order
(ventral j, ventral j+1, dorsal j+1, dorsal j): positive for the reference arm, which
runs along +x with its dorsal side at +y. With s(q) the areas and G = ds/dq, the
pressures p are the Lagrange multipliers of s(q) = s_c and act on the masses as
f_c = C p with C = G^T (Y05 Eq. 3): a positive pressure pushes the compartment's
corners outwards.
"""

from __future__ import annotations

import numpy as np

__all__ = ["compartment_areas"]


def compartment_areas(x, y, corners: np.ndarray):
    """Areas of all compartments by the shoelace formula (Y05 Appendix A) [m^2].

    Parameters
    ----------
    x, y : coordinates of all points [m]; NumPy arrays of shape (n_points,) or (T, n_points),
        or CasADi column vectors.
    corners : (n_compartments, 4) point indices, counter-clockwise.

    Returns
    -------
    Areas of shape (n_compartments,) (or (T, n_compartments) for stacked NumPy input).
    """
    total = 0.0
    for k in range(4):
        a, b = corners[:, k], corners[:, (k + 1) % 4]
        if isinstance(x, np.ndarray):
            total = total + x[..., a] * y[..., b] - x[..., b] * y[..., a]
        else:
            total = total + x[a] * y[b] - x[b] * y[a]
    return 0.5 * total
