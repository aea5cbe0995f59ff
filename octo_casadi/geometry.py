"""Numeric geometry of the arm: rest lengths, cross-sections, masses and the initial shape.

Parameters -> geometry is the first step of the pipeline; nothing here is symbolic.

Conventions (see :mod:`octo_casadi.model.layout`): mass pair ``i = 0..n`` sits at relaxed
arc length ``i L / n`` from the base; compartment (segment) ``j = 0..n-1`` lies between
pairs ``j`` and ``j + 1``. Point ``2 i`` is the ventral mass of pair ``i``, point ``2 i + 1``
the dorsal one. In the straight reference arm the arm runs along +x with its dorsal side
at +y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .parameters import ArmParameters, InitialShapeParameters

__all__ = ["ArmGeometry", "build_geometry", "initial_points", "posture_area_ratio", "straight_points"]


@dataclass(frozen=True)
class ArmGeometry:
    """Rest geometry and inertia of the arm, derived from :class:`ArmParameters`.

    All arrays are read-only NumPy arrays.
    """

    n_segments: int
    arc_length: np.ndarray
    """Relaxed arc-length position of each mass pair from the base, shape (n+1,) [m]."""
    width: np.ndarray
    """Relaxed width at each mass pair (= relaxed transverse muscle length), shape (n+1,) [m]."""
    depth: np.ndarray
    """Depth at each mass pair, equal to the relaxed width and constant in time (Y05), (n+1,) [m]."""
    segment_length: np.ndarray
    """Relaxed centre-line length of each compartment, L / n, shape (n,) [m]."""
    longitudinal_length: np.ndarray
    """Relaxed length of each compartment's dorsal and ventral longitudinal muscles: the slanted edge of
    the straight tapered arm, sqrt((L/n)^2 + ((w_j - w_j+1)/2)^2), 4.25e-4 longer than L / n for the
    paper's taper, so that the straight relaxed arm is exactly force free. Shape (n,) [m]."""
    segment_volume: np.ndarray
    """Compartment volume, integral of width x depth along it, shape (n,) [m^3]."""
    point_mass: np.ndarray
    """Mass of each point, a quarter of each adjacent compartment's mass, shape (2n+2,) [kg]."""
    point_weight: np.ndarray
    """Weight in water of each point, (rho_arm - rho_water) V g shared like the mass (Y05 Eq. 2), (2n+2,) [N]."""
    longitudinal_area: np.ndarray
    """Relaxed cross-section of each longitudinal muscle, w_r d / 2 (Y05), shape (n,) [m^2]."""
    transverse_area: np.ndarray
    """Relaxed cross-section of each transverse muscle, l_r d (Y05), shape (n+1,) [m^2]."""
    diagonal_length: np.ndarray
    """Relaxed length of both diagonals of each compartment of the straight arm,
    sqrt((L/n)^2 + ((w_j + w_j+1)/2)^2), shape (n,) [m] (the shear viscosity's l_d)."""

    @property
    def n_pairs(self) -> int:
        return self.n_segments + 1

    @property
    def n_points(self) -> int:
        return 2 * self.n_pairs

    @property
    def length(self) -> float:
        """Relaxed arm length [m]."""
        return float(self.arc_length[-1])


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    a.setflags(write=False)
    return a


def build_geometry(params: ArmParameters) -> ArmGeometry:
    """Rest geometry, cross-sections and masses of the arm (Y05 'Arm properties', Eq. 2).

    The width tapers linearly from base to tip; the depth equals the width. A compartment
    between pairs with widths w0 and w1 is a frustum with square cross-section, so its
    volume is l (w0^2 + w0 w1 + w1^2) / 3. Its mass (density x volume) and its weight in
    water are shared equally by its four corner masses.
    """
    g = params.geometry
    n = g.n_segments
    s = np.linspace(0.0, g.length, n + 1)
    width = g.base_width + (g.tip_width - g.base_width) * s / g.length
    depth = width.copy()
    seg_len = np.diff(s)
    w0, w1 = width[:-1], width[1:]
    volume = seg_len * (w0**2 + w0 * w1 + w1**2) / 3.0

    if g.mass_area == "target":  # the volume the constant-area constraint keeps (docs/model.md)
        volume = volume * posture_area_ratio(params)
    comp_mass = g.arm_density * volume
    comp_weight = (g.arm_density - params.environment.water_density) * volume * params.environment.gravity
    pair_mass = np.zeros(n + 1)
    pair_mass[:-1] += 0.25 * comp_mass
    pair_mass[1:] += 0.25 * comp_mass
    pair_weight = np.zeros(n + 1)
    pair_weight[:-1] += 0.25 * comp_weight
    pair_weight[1:] += 0.25 * comp_weight

    mean_width = 0.5 * (w0 + w1)
    long_area = 0.5 * mean_width * mean_width  # A = w_r d / 2 with d = w_r (Y05)
    # Transverse muscle at pair i represents the fibres of the half compartments beside it.
    trans_len = np.zeros(n + 1)
    trans_len[1:-1] = 0.5 * (seg_len[:-1] + seg_len[1:])
    trans_len[0] = g.transverse_end_fraction * seg_len[0]
    trans_len[-1] = g.transverse_end_fraction * seg_len[-1]
    trans_area = trans_len * depth  # A = l_r d (Y05)

    return ArmGeometry(
        n_segments=n,
        arc_length=_frozen(s),
        width=_frozen(width),
        depth=_frozen(depth),
        segment_length=_frozen(seg_len),
        longitudinal_length=_frozen(np.hypot(seg_len, 0.5 * (w0 - w1))),
        segment_volume=_frozen(volume),
        point_mass=_frozen(np.repeat(pair_mass, 2)),
        point_weight=_frozen(np.repeat(pair_weight, 2)),
        longitudinal_area=_frozen(long_area),
        transverse_area=_frozen(trans_area),
        diagonal_length=_frozen(np.hypot(seg_len, 0.5 * (w0 + w1))),
    )


def posture_area_ratio(params: ArmParameters) -> np.ndarray:
    """Each compartment's area in the initial posture over its area in the straight relaxed arm, (n,) [-].

    The areas are the shoelace areas of the quadrilaterals of the four corner masses (the constant-area
    targets of Y05 App. A are those of the initial posture).
    """
    relaxed = build_geometry(params.replace(geometry=params.geometry.replace(mass_area="relaxed")))

    def quad_areas(points: np.ndarray) -> np.ndarray:
        v, d = points[0::2], points[1::2]  # ventral, dorsal of each pair
        corners = np.stack([v[:-1], v[1:], d[1:], d[:-1]], axis=1)  # counter-clockwise in the straight arm
        x, y = corners[..., 0], corners[..., 1]
        return 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)

    return quad_areas(initial_points(relaxed, params.initial_shape)) / quad_areas(straight_points(relaxed))


def _points_from_centreline(centre: np.ndarray, normal_angle: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Ventral/dorsal points at -/+ half the width along the normal of each node, (2n+2, 2)."""
    normal = np.stack([-np.sin(normal_angle), np.cos(normal_angle)], axis=1)
    points = np.empty((2 * len(width), 2))
    points[0::2] = centre - 0.5 * width[:, None] * normal  # ventral
    points[1::2] = centre + 0.5 * width[:, None] * normal  # dorsal
    return points


def straight_points(geometry: ArmGeometry, base_angle: float = 0.0) -> np.ndarray:
    """Point positions of the straight relaxed arm, shape (2n+2, 2) [m]."""
    direction = np.array([np.cos(base_angle), np.sin(base_angle)])
    centre = geometry.arc_length[:, None] * direction[None, :]
    angle = np.full(geometry.n_pairs, base_angle)
    return _points_from_centreline(centre, angle, geometry.width)


def tangent_angle(s: np.ndarray, length: float, shape: InitialShapeParameters) -> np.ndarray:
    """Tangent angle of the initial centre line at arc length s [rad].

    The curvature is a Gaussian bump of standard deviation ``bend_width`` L centred at
    ``bend_position`` L, normalised so that the tangent turns by ``curl_angle`` between
    base and tip.
    """
    centre = shape.bend_position * length
    sigma = shape.bend_width * length

    def cumulative(x: np.ndarray) -> np.ndarray:
        # math.erf, not scipy.special.erf (0.3 s to import in every run); the two differ by at most
        # 2 ulp (4e-16 relative), below the integrator's rounding
        u = np.asarray((x - centre) / (np.sqrt(2.0) * sigma), dtype=float)
        return np.reshape([math.erf(v) for v in u.ravel()], u.shape)

    total = cumulative(np.asarray(length)) - cumulative(np.asarray(0.0))
    fraction = (cumulative(np.asarray(s)) - cumulative(np.asarray(0.0))) / total
    return shape.base_angle + shape.curl_angle * fraction


def initial_points(geometry: ArmGeometry, shape: InitialShapeParameters) -> np.ndarray:
    """Point positions of the pre-reach posture, shape (2n+2, 2) [m].

    The centre-line nodes are placed so that each compartment keeps its relaxed
    centre-line length (the chord between consecutive nodes equals the segment length);
    each mass pair straddles its node along the local normal at its relaxed width.
    The base node is at the origin.
    """
    s = geometry.arc_length
    mid = 0.5 * (s[:-1] + s[1:])
    chord_angle = tangent_angle(mid, geometry.length, shape)
    steps = geometry.segment_length[:, None] * np.stack([np.cos(chord_angle), np.sin(chord_angle)], axis=1)
    centre = np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
    node_angle = tangent_angle(s, geometry.length, shape)
    return _points_from_centreline(centre, node_angle, geometry.width)
