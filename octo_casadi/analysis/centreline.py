"""Arc length, turning angles and curvature of the centre line, the bend point's measure (Y05 RESULTS).

The centre line is the polyline through the midpoints of the mass pairs, nodes 0 (base) to
n (tip). With ``l_j`` the length of segment j (node j to j+1) and ``phi_i`` the signed
turning angle at interior node i (from segment i-1 to segment i, positive
counter-clockwise, in (-pi, pi]):

* curvature at the nodes, ``kappa_i = phi_i / ((l_{i-1} + l_i) / 2)``, i = 1..n-1: the
  turning angle over the arc length that node stands for (half of each adjacent segment);
* curvature between the nodes (at segment midpoints), ``kappa_j = (phi_j + phi_{j+1}) / (2 l_j)``,
  j = 0..n-1, with no turning at the base and tip nodes (``phi_0 = phi_n = 0``): half of
  each end's turning angle is given to the segment.

Both sum to the total turning (sum of kappa times its arc length = sum of phi). For points on
a circle of radius R with chords subtending ``dtheta``, both give
``dtheta / (2 R sin(dtheta / 2)) = (1 + dtheta^2 / 24 + ...) / R``: exact to second order.
"""

from __future__ import annotations

import numpy as np

from ..trajectory import Trajectory
from .errors import AnalysisError

__all__ = ["arc_length", "centreline_points", "curvature", "curvature_arc_length", "turning_angles"]


def centreline_points(data) -> np.ndarray:
    """The centre-line points (..., N, 2) [m] of a :class:`Trajectory`, or ``data`` as such an array (N >= 3)."""
    c = data.centreline if isinstance(data, Trajectory) else np.asarray(data, dtype=float)
    if c.ndim < 2 or c.shape[-1] != 2 or c.shape[-2] < 3:
        raise AnalysisError(f"a centre line needs shape (..., N, 2) with N >= 3 points, not {c.shape}")
    return c


def arc_length(data) -> np.ndarray:
    """Arc length of every centre-line node from the base, (..., n+1) [m] (cumulative chord lengths).

    ``data``: a :class:`Trajectory` or centre-line points of shape (..., n+1, 2).
    """
    c = centreline_points(data)
    seg = np.linalg.norm(np.diff(c, axis=-2), axis=-1)
    return np.concatenate([np.zeros(seg.shape[:-1] + (1,)), np.cumsum(seg, axis=-1)], axis=-1)


def turning_angles(data) -> np.ndarray:
    """Signed turning angle at each interior node, (..., n-1) [rad], positive counter-clockwise, in (-pi, pi]."""
    d = np.diff(centreline_points(data), axis=-2)
    a, b = d[..., :-1, :], d[..., 1:, :]
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = np.sum(a * b, axis=-1)
    return np.arctan2(cross, dot)


def curvature(data, where: str = "nodes") -> np.ndarray:
    """Signed discrete curvature of the centre line [1/m] (module docstring).

    ``where = 'nodes'``: at the interior nodes 1..n-1, shape (..., n-1);
    ``'segments'``: between the nodes, at the segment midpoints, shape (..., n).
    Positive where the centre line (base to tip) turns counter-clockwise.
    """
    c = centreline_points(data)
    phi = turning_angles(c)
    seg = np.linalg.norm(np.diff(c, axis=-2), axis=-1)
    if where == "nodes":
        return phi / (0.5 * (seg[..., :-1] + seg[..., 1:]))
    if where == "segments":
        pad = np.zeros(phi.shape[:-1] + (1,))
        full = np.concatenate([pad, phi, pad], axis=-1)
        return 0.5 * (full[..., :-1] + full[..., 1:]) / seg
    raise AnalysisError(f"where = {where!r} is not allowed: use 'nodes' or 'segments'")


def curvature_arc_length(data, where: str = "nodes") -> np.ndarray:
    """Arc length from the base [m] of the points where :func:`curvature` is given (same shape)."""
    s = arc_length(data)
    if where == "nodes":
        return s[..., 1:-1]
    if where == "segments":
        return 0.5 * (s[..., :-1] + s[..., 1:])
    raise AnalysisError(f"where = {where!r} is not allowed: use 'nodes' or 'segments'")
