"""The bend point of the centre line (Y05 RESULTS, 'Bend point path and velocity profile').

The bend point is the point of maximum curvature of the centre line (Y05 marked it by hand;
the discrete curvature is :mod:`octo_casadi.analysis.centreline`'s, whose functions are importable
from here too, as before); see :func:`bend_point` for how it is located to better than a segment,
followed over time, differentiated (footnote 8: ``V_tan = sqrt(x'^2 + y'^2)``) and when it
counts as gone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..trajectory import Trajectory
from .centreline import arc_length, centreline_points, curvature, curvature_arc_length, turning_angles
from .errors import AnalysisError

__all__ = [
    "DEFAULT_BEND_CURVATURE_THRESHOLD",
    "DEFAULT_PEAK_FRACTION",
    "DEFAULT_VELOCITY_POLYORDER",
    "DEFAULT_VELOCITY_WINDOW",
    "BendPoint",
    "arc_length",
    "bend_point",
    "curvature",
    "curvature_arc_length",
    "tangential_velocity",
    "turning_angles",
    "velocity_profile_difference",
]

DEFAULT_BEND_CURVATURE_THRESHOLD = 2.0
"""The bend has disappeared once its curvature is below this many 1/L (L: the arm's length at
t = 0), i.e. once its radius of curvature exceeds half the arm length (our choice; 8.3 1/m for
the paper's 0.24 m arm). Measured: until the arm is straight the bend of the standard reach
curves by 46-92 1/m (8-segment arm, ac_t 0.5 s: 27-48 1/m), and once it has gone no node curves
the same way by more than 2.2 1/m (3.9 1/m); any threshold from 4 to 30 1/m moves the
disappearance by at most 0.01 s (0.04 s on the 8-segment arm)."""

DEFAULT_PEAK_FRACTION = 0.5
"""The bend is the most proximal local maximum of curvature that reaches this fraction of the
frame's largest curvature (our choice: the floppy distal arm can carry a transient second peak
as high as the bend; the part proximal to the bend is straight)."""

DEFAULT_VELOCITY_WINDOW = 0.1
"""Savitzky-Golay window for differentiating the bend point's path [s] (our choice). On the discrete
arm the bend advances node by node (it lingers at a node, then moves on), once per ac_t / n = 0.05 s
in the standard reach; a window of two such passages (11 samples at the default 10 ms output step)
averages that out while staying short against the 0.5-1 s of a reach. Measured on the standard
reach from 0.56 to 0.80 s: V_tan jumps between 0.19 and 0.51 m/s with a 0.03 s window, stays within
0.18-0.25 m/s with 0.1 s; the peak V_tan is 0.325, 0.310 and 0.302 m/s with 0.05, 0.1 and 0.2 s."""

DEFAULT_VELOCITY_POLYORDER = 2
"""Polynomial order of the Savitzky-Golay fit (exact for constant acceleration)."""


def _samples(window: float, dt: float, polyorder: int, available: int) -> int:
    """Odd Savitzky-Golay window length in samples for a window in seconds (0: no fit possible)."""
    w = max(int(round(window / dt)), polyorder + 1)
    w += 1 - w % 2
    if w > available:
        w = available - (1 - available % 2)
    return w if w > polyorder else 0


def tangential_velocity(
    t: np.ndarray,
    path: np.ndarray,
    *,
    window: float = DEFAULT_VELOCITY_WINDOW,
    polyorder: int = DEFAULT_VELOCITY_POLYORDER,
) -> np.ndarray:
    """Speed along a planar path, ``V_tan = sqrt(x'^2 + y'^2)`` (Y05 footnote 8), (T,) [m/s].

    ``x'`` and ``y'`` are the first derivatives of Savitzky-Golay fits (``scipy.signal.savgol_filter``,
    ``mode='interp'``: the end samples take the derivative of the polynomial fitted to the first or
    last window) of degree ``polyorder`` over ``window`` seconds, rounded to an odd number of samples
    (at least ``polyorder + 1``, at most the number of samples). ``t`` must be equally spaced. With
    fewer samples than ``polyorder + 1`` the derivative is ``numpy.gradient``'s; a single sample gives NaN.
    """
    t = np.asarray(t, dtype=float)
    path = np.asarray(path, dtype=float)
    if path.shape != t.shape + (2,):
        raise AnalysisError(f"path has shape {path.shape}; it needs ({len(t)}, 2) for {len(t)} times")
    if not window > 0:
        raise AnalysisError(f"window = {window!r} is out of range: use a time > 0 [s]")
    if polyorder < 1:
        raise AnalysisError(f"polyorder = {polyorder!r} is out of range: use an integer >= 1")
    if len(t) < 2:
        return np.full(len(t), np.nan)
    dt = np.diff(t)
    if not np.allclose(dt, dt[0], rtol=1e-6, atol=1e-12) or dt[0] <= 0:
        raise AnalysisError("tangential velocity needs increasing, equally spaced times (the output grid of a run)")
    w = _samples(window, dt[0], polyorder, len(t))
    if w:
        from scipy.signal import savgol_filter  # 0.7 s to import: only where used

        vel = savgol_filter(path, w, polyorder, deriv=1, delta=dt[0], axis=0, mode="interp")
    else:
        vel = np.gradient(path, t, axis=0)
    return np.linalg.norm(vel, axis=1)


@dataclass(frozen=True)
class BendPoint:
    """The bend point of a run over time (arrays of length T; NaN / -1 where there is no bend).

    Attributes
    ----------
    t : output times [s].
    present : whether the bend exists: from the first frame with a bend to its disappearance.
    node : centre-line node nearest the bend (1..n-1), -1 without a bend.
    arc_length : its arc-length position from the base [m], located to better than a segment.
    fraction : ``arc_length`` over the current centre-line length [-] (0 base, 1 tip).
    position : its (x, y) in the plane (T, 2) [m]: the bend point's path (Y05 Fig. 7B).
    curvature : its curvature [1/m], signed by ``sign`` (so positive).
    velocity : its tangential velocity V_tan [m/s] (Y05 footnote 8, Figs. 7C and 8).
    disappear_time : first output time [s] at which the bend has gone after being present; None if never.
    threshold : curvature below which it has gone [1/m].
    tip_fraction : position at which it counts as having reached the tip, or None.
    sign : +1 or -1: the sense of curvature followed; 0: its magnitude.
    window : Savitzky-Golay window used for ``velocity`` [samples].
    """

    t: np.ndarray
    present: np.ndarray
    node: np.ndarray
    arc_length: np.ndarray
    fraction: np.ndarray
    position: np.ndarray
    curvature: np.ndarray
    velocity: np.ndarray
    disappear_time: float | None
    threshold: float
    tip_fraction: float | None
    sign: int
    window: int

    @property
    def peak_velocity(self) -> float | None:
        """Peak V_tan of the bend's propagation [m/s]: the largest V_tan from the end of the initial
        decrease on (the first sample after which V_tan rises; Y05's phase 1 is an initial decrease, in
        our runs the initial posture settling), to the bend's disappearance. None without a bend."""
        i = self.propagation_samples
        return None if i is None else float(np.max(self.velocity[i]))

    @property
    def peak_velocity_time(self) -> float | None:
        """Time of :attr:`peak_velocity` [s]."""
        i = self.propagation_samples
        return None if i is None else float(self.t[i[int(np.argmax(self.velocity[i]))]])

    @property
    def propagation_samples(self) -> np.ndarray | None:
        """Indices of the samples :attr:`peak_velocity` searches: those with a bend and a finite V_tan
        from the end of the initial decrease on (the first sample after which V_tan rises; all of them
        if it never rises). None without a bend. The samples before the first are the initial settling."""
        idx = np.flatnonzero(self.present & np.isfinite(self.velocity))
        if not idx.size:
            return None
        rises = np.flatnonzero(np.diff(self.velocity[idx]) > 0)
        return idx[rises[0] :] if rises.size else idx

    @property
    def propagation_start_time(self) -> float | None:
        """Time of the first of :attr:`propagation_samples` [s]: the initial settling lasts until then."""
        i = self.propagation_samples
        return None if i is None else float(self.t[i[0]])

    @property
    def start_fraction(self) -> float | None:
        """Position along the arm (fraction of its length) where the bend is first seen."""
        idx = np.flatnonzero(self.present)
        return float(self.fraction[idx[0]]) if idx.size else None

    @property
    def end_fraction(self) -> float | None:
        """Position along the arm (fraction of its length) where the bend is last seen."""
        idx = np.flatnonzero(self.present)
        return float(self.fraction[idx[-1]]) if idx.size else None

    def path_deviation(self) -> float | None:
        """Largest distance of the bend's path from the chord between its first and last points,
        over the chord's length [-] (0 for a straight path; Y05 Fig. 7B: 'almost straight')."""
        p = self.position[self.present]
        if len(p) < 2:
            return None
        chord = p[-1] - p[0]
        size = float(np.linalg.norm(chord))
        if size == 0.0:
            return None
        rel = p - p[0]
        return float(np.max(np.abs(rel[:, 0] * chord[1] - rel[:, 1] * chord[0])) / size**2)


def _refine(s: np.ndarray, k: np.ndarray, j: int) -> tuple[float, float]:
    """Vertex of the parabola through the discrete maximum j and its neighbours: (arc length, curvature)."""
    if j == 0 or j == len(k) - 1:
        return float(s[j]), float(k[j])
    x0, x1, x2 = s[j - 1 : j + 2]
    y0, y1, y2 = k[j - 1 : j + 2]
    d1, d2 = (y1 - y0) / (x1 - x0), (y2 - y1) / (x2 - x1)
    a = (d2 - d1) / (x2 - x0)
    if a >= 0.0:  # flat: all three equal
        return float(x1), float(y1)
    b = d1 - a * (x0 + x1)
    xs = float(np.clip(-b / (2.0 * a), x0, x2))
    return xs, float(y0 + d1 * (xs - x0) + a * (xs - x0) * (xs - x1))


def bend_point(
    data,
    t: np.ndarray | None = None,
    *,
    curvature_threshold: float | None = None,
    tip_fraction: float | None = None,
    sign: int | None = None,
    peak_fraction: float = DEFAULT_PEAK_FRACTION,
    window: float = DEFAULT_VELOCITY_WINDOW,
    polyorder: int = DEFAULT_VELOCITY_POLYORDER,
) -> BendPoint:
    """Locate the bend point at every output time, its path, its tangential velocity and its disappearance.

    Parameters
    ----------
    data : a :class:`Trajectory`, or centre-line points (T, n+1, 2) with their times ``t``.
    curvature_threshold : the bend has gone once its curvature is below this [1/m]; default
        :data:`DEFAULT_BEND_CURVATURE_THRESHOLD` / L with L the centre-line length at the first time.
    tip_fraction : if given, the bend has also gone once it reaches this fraction of the arm's
        current length. Off by default: on a discrete arm the bend cannot be located beyond the
        last interior node, and it stays there, still sharp, while the last segment unrolls.
    sign : +1 follows counter-clockwise curvature, -1 clockwise, 0 its magnitude; default: the sense
        of the total turning of the first frame (the curl the reach unrolls), magnitude if that is
        below 1e-3 rad.
    peak_fraction : see :data:`DEFAULT_PEAK_FRACTION`.
    window, polyorder : Savitzky-Golay differentiation of the path (:func:`tangential_velocity`).

    In each frame the bend is the most proximal local maximum of the signed node curvature
    (:func:`curvature`) reaching ``peak_fraction`` of the frame's largest; it is placed at the
    vertex of the parabola through that node and its two neighbours in (arc length, curvature)
    (at the node itself when it is the first or last interior node), and in the plane on the
    cubic spline through the centre-line nodes in arc length. It is present from the first frame
    whose bend reaches the curvature threshold until the first later frame where it does not (or
    reaches ``tip_fraction``): that frame's time is the disappearance time, and from there on the
    bend's arrays are NaN. The velocity is computed over the frames where the bend is present.
    """
    c = centreline_points(data)
    if isinstance(data, Trajectory):
        t = data.t
    if t is None:
        raise AnalysisError("bend_point needs the times t when given centre-line points")
    t = np.asarray(t, dtype=float)
    if c.ndim != 3 or len(t) != c.shape[0]:
        raise AnalysisError(f"centre line of shape {c.shape} does not match {len(t)} times: use (T, n+1, 2)")
    if not 0.0 < peak_fraction <= 1.0:
        raise AnalysisError(f"peak_fraction = {peak_fraction!r} is out of range: use a number in (0, 1]")
    if tip_fraction is not None and not 0.0 < tip_fraction <= 1.0:
        raise AnalysisError(f"tip_fraction = {tip_fraction!r} is out of range: use a number in (0, 1] or None")
    if not window > 0:
        raise AnalysisError(f"window = {window!r} is out of range: use a time > 0 [s]")
    if polyorder < 1:
        raise AnalysisError(f"polyorder = {polyorder!r} is out of range: use an integer >= 1")
    s_all = arc_length(c)
    kappa = curvature(c)
    s_nodes = s_all[:, 1:-1]
    if curvature_threshold is None:
        curvature_threshold = DEFAULT_BEND_CURVATURE_THRESHOLD / float(s_all[0, -1])
    if not curvature_threshold > 0.0:
        raise AnalysisError(f"curvature_threshold = {curvature_threshold!r} is out of range: use a curvature > 0 [1/m]")
    if sign is None:
        total = float(np.sum(turning_angles(c[0])))
        sign = 0 if abs(total) < 1e-3 else int(np.sign(total))
    if sign not in (-1, 0, 1):
        raise AnalysisError(f"sign = {sign!r} is not allowed: use +1, -1, 0 or None")
    k_all = np.abs(kappa) if sign == 0 else sign * kappa

    T = len(t)
    node = np.full(T, -1)
    s_b = np.full(T, np.nan)
    k_b = np.full(T, np.nan)
    for i in range(T):
        k = k_all[i]
        kmax = k.max()
        if not np.isfinite(kmax) or kmax <= 0.0:
            continue
        left = np.concatenate([[True], k[1:] >= k[:-1]])
        right = np.concatenate([k[:-1] >= k[1:], [True]])
        j = int(np.flatnonzero(left & right & (k >= peak_fraction * kmax))[0])
        node[i] = j + 1
        s_b[i], k_b[i] = _refine(s_nodes[i], k, j)
    frac = s_b / s_all[:, -1]
    ok = np.nan_to_num(k_b, nan=-np.inf) >= curvature_threshold
    if tip_fraction is not None:
        ok &= np.nan_to_num(frac, nan=np.inf) < tip_fraction
    present = np.zeros(T, dtype=bool)
    disappear = None
    first = np.flatnonzero(ok)
    if first.size:
        i0 = int(first[0])
        gone = np.flatnonzero(~ok[i0:])
        i1 = i0 + int(gone[0]) if gone.size else T
        present[i0:i1] = True
        disappear = float(t[i1]) if i1 < T else None

    from scipy.interpolate import CubicSpline  # 0.8 s to import: only where used

    pos = np.full((T, 2), np.nan)
    for i in np.flatnonzero(present):
        pos[i] = CubicSpline(s_all[i], c[i], axis=0)(s_b[i])
    vel = np.full(T, np.nan)
    idx = np.flatnonzero(present)
    w = 0
    if idx.size:
        vel[idx] = tangential_velocity(t[idx], pos[idx], window=window, polyorder=polyorder)
        if idx.size > 1:
            w = _samples(window, float(t[idx[1]] - t[idx[0]]), polyorder, idx.size)
    absent = ~present
    node[absent] = -1
    s_b[absent] = frac[absent] = k_b[absent] = np.nan
    return BendPoint(
        t=t,
        present=present,
        node=node,
        arc_length=s_b,
        fraction=frac,
        position=pos,
        curvature=k_b,
        velocity=vel,
        disappear_time=disappear,
        threshold=float(curvature_threshold),
        tip_fraction=tip_fraction,
        sign=int(sign),
        window=w,
    )


def velocity_profile_difference(
    bend: BendPoint, reference: BendPoint, *, time_scale: float = 1.0, reference_time_scale: float = 1.0
) -> float:
    """Relative RMS difference of two bend-point velocity profiles (Y05 Fig. 8's curves) [-].

    Each profile is taken on its normalised time t / time_scale (e.g. the run's extension time, so
    that a faster reach of the same shape compares equal); ``bend``'s profile is interpolated onto
    ``reference``'s samples where both bends are present, and the result is
    ||V - V_ref|| / ||V_ref|| over those samples. NaN if the two are never present together.
    """
    if not time_scale > 0 or not reference_time_scale > 0:
        raise AnalysisError(
            f"time scales = ({time_scale}, {reference_time_scale}) are out of range: use positive values [s]"
        )
    tau = bend.t[bend.present] / time_scale
    v = bend.velocity[bend.present]
    tau_ref = reference.t[reference.present] / reference_time_scale
    v_ref = reference.velocity[reference.present]
    keep = np.isfinite(v)
    tau, v = tau[keep], v[keep]
    if tau.size < 2:
        return float("nan")
    both = np.isfinite(v_ref) & (tau_ref >= tau[0]) & (tau_ref <= tau[-1])
    if not both.any():
        return float("nan")
    diff = np.interp(tau_ref[both], tau, v) - v_ref[both]
    return float(np.linalg.norm(diff) / np.linalg.norm(v_ref[both]))
