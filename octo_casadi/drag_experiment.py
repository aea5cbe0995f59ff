"""The drag experiment of Y05 (Eqs. 6-9, Figs. 2-3): drag coefficients from fall experiments.

An arm segment (a truncated cone) falls through seawater pulled by a load, horizontally (its
velocity perpendicular to its axis) or vertically (tangential). At terminal velocity the
forces balance (Y05 Eqs. 8-9)::

    d + f_A,segment + f_A,load - W_segment - W_load = 0,   f_A = rho_water V g,  W = m g

so the drag is the weight in water of segment and load, ``d = g (m_se - rho V_se + m_lo - rho V_lo)``.
Plotted against the squared terminal velocity it is a line through the origin (Y05 Fig. 3)
whose slope is ``0.5 rho P_a c_per`` for the perpendicular fall (Eq. 6, projected area
``P_a = 2 r l``) and ``0.5 rho S_a c_tan`` for the tangential one (Eq. 7, surface area
``S_a = 2 pi r l``).

:func:`drag_coefficients` turns slopes into coefficients; :func:`fit_drag_slope` fits a
slope to one's own fall data (terminal velocities and loads).

Which radius reproduces Y05's numbers (slopes 0.41 and 0.033, segment 82 mm long, radii 2.5
and 7 mm, c_per = 1.013 +/- 0.055, c_tan = 0.0256 +/- 0.0017)? Y05 writes "r-bar, the mean
segment radius"; with the arithmetic mean (4.75 mm) and seawater (1,022 kg/m^3, Y05 Eq. 2)
we get c_per = 1.030 and c_tan = 0.0264, 1.7 and 3.1 percent above the paper, well within its
uncertainties (5.4 and 6.6 percent). No single (radius, density) pair gives both published
values to three digits: their ratio 39.57 needs slopes in the ratio 12.60, not 0.41 / 0.033 =
12.42, so the published slopes are rounded. ``scripts/reproduce_fig3_drag.py`` tabulates the
conventions (docs/reproduction.md).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from .constants import STANDARD_GRAVITY

__all__ = ["DragCoefficients", "SlopeFit", "drag_coefficients", "fall_drag_force", "fit_drag_slope", "segment_radius"]

PAPER_SLOPE_PER = 0.41
"""Y05 Fig. 3 / Eq. for c_per: slope of drag [N] against squared velocity [m^2/s^2], perpendicular fall [kg/m]."""
PAPER_SLOPE_PER_ERROR = 0.02
PAPER_SLOPE_TAN = 0.033
"""Y05 Eq. for c_tan (the Fig. 3 caption rounds it to 0.03 +/- 0.002)."""
PAPER_SLOPE_TAN_ERROR = 0.002
PAPER_SEGMENT_LENGTH = 0.082
PAPER_RADIUS_DISTAL = 0.0025
PAPER_RADIUS_PROXIMAL = 0.007
SEAWATER_DENSITY = 1022.0

RadiusConvention = Literal["mean", "rms"]


def segment_radius(radius_distal: float, radius_proximal: float, convention: RadiusConvention = "mean") -> float:
    """The radius of a truncated cone used for its areas [m].

    ``'mean'``: the arithmetic mean (Y05's "mean segment radius"); ``'rms'``: the radius of the
    cylinder of equal length and volume, ``sqrt((r1^2 + r1 r2 + r2^2) / 3)``.
    """
    r1, r2 = float(radius_distal), float(radius_proximal)
    if r1 <= 0 or r2 <= 0:
        raise ValueError(f"segment radii must be positive, got {r1:g} and {r2:g} m")
    if convention == "mean":
        return 0.5 * (r1 + r2)
    if convention == "rms":
        return math.sqrt((r1 * r1 + r1 * r2 + r2 * r2) / 3.0)
    raise ValueError(f"radius convention {convention!r} is unknown: use 'mean' or 'rms'")


@dataclass(frozen=True)
class DragCoefficients:
    """Drag coefficients from fall-experiment slopes, with the areas used."""

    c_per: float
    c_tan: float
    c_per_error: float
    c_tan_error: float
    radius: float
    """[m] the radius used for the areas."""
    projected_area: float
    """P_a = 2 r l [m^2] (Eq. 6)."""
    surface_area: float
    """S_a = 2 pi r l [m^2] (Eq. 7)."""
    water_density: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def drag_coefficients(
    slope_per: float = PAPER_SLOPE_PER,
    slope_tan: float = PAPER_SLOPE_TAN,
    *,
    length: float = PAPER_SEGMENT_LENGTH,
    radius_distal: float = PAPER_RADIUS_DISTAL,
    radius_proximal: float = PAPER_RADIUS_PROXIMAL,
    water_density: float = SEAWATER_DENSITY,
    radius: RadiusConvention = "mean",
    slope_per_error: float = PAPER_SLOPE_PER_ERROR,
    slope_tan_error: float = PAPER_SLOPE_TAN_ERROR,
) -> DragCoefficients:
    """c_per and c_tan from the slopes of drag against squared velocity (Y05 Eqs. 6-7).

    ``c_per = slope_per / (0.5 rho 2 r l)``, ``c_tan = slope_tan / (0.5 rho 2 pi r l)``; the
    errors are the slopes' errors carried through (the dimensions taken as exact). Defaults:
    Y05's slopes, segment and seawater, with the mean radius.
    """
    if length <= 0 or water_density <= 0:
        raise ValueError(f"length and water density must be positive, got {length:g} m and {water_density:g} kg/m^3")
    for name, value in (("slope_per", slope_per), ("slope_tan", slope_tan)):
        if not value >= 0:
            raise ValueError(f"{name} = {value:g} N s^2/m^2 is out of range: drag slopes are >= 0")
    r = segment_radius(radius_distal, radius_proximal, radius)
    p_a = 2.0 * r * length
    s_a = 2.0 * math.pi * r * length
    k_per = 0.5 * water_density * p_a
    k_tan = 0.5 * water_density * s_a
    return DragCoefficients(
        c_per=slope_per / k_per,
        c_tan=slope_tan / k_tan,
        c_per_error=abs(slope_per_error) / k_per,
        c_tan_error=abs(slope_tan_error) / k_tan,
        radius=r,
        projected_area=p_a,
        surface_area=s_a,
        water_density=water_density,
    )


def fall_drag_force(
    load_mass,
    load_volume,
    segment_mass: float,
    segment_volume: float,
    *,
    water_density: float = SEAWATER_DENSITY,
    gravity: float = STANDARD_GRAVITY,
) -> np.ndarray:
    """Drag at terminal velocity from the force balance of Y05 Eqs. 8-9 [N].

    ``d = W_se + W_lo - f_A,se - f_A,lo = g [(m_se - rho V_se) + (m_lo - rho V_lo)]``; masses in
    kg, volumes in m^3 (arrays of loads allowed).
    """
    m_lo = np.asarray(load_mass, dtype=float)
    v_lo = np.asarray(load_volume, dtype=float)
    return gravity * ((segment_mass - water_density * segment_volume) + (m_lo - water_density * v_lo))


@dataclass(frozen=True)
class SlopeFit:
    """A least-squares line of drag force against squared terminal velocity."""

    slope: float
    """[N s^2/m^2 = kg/m]"""
    slope_error: float
    """standard error of the slope"""
    intercept: float
    """[N]; 0 when fitted through the origin"""
    drag: np.ndarray
    """the drag forces of the loads [N] (Eqs. 8-9)"""
    velocity_squared: np.ndarray
    r_squared: float


def fit_drag_slope(
    terminal_velocity,
    load_mass,
    *,
    segment_mass: float,
    segment_volume: float,
    load_volume=None,
    load_density: float | None = None,
    water_density: float = SEAWATER_DENSITY,
    gravity: float = STANDARD_GRAVITY,
    through_origin: bool = True,
) -> SlopeFit:
    """Fit the slope of drag against squared terminal velocity to fall data (Y05 Fig. 3).

    Parameters
    ----------
    terminal_velocity : the levelled-off velocity of each fall [m/s] (one per fall or per load).
    load_mass : the load of each fall [kg].
    segment_mass, segment_volume : the arm segment's mass [kg] (with anything inserted in it)
        and volume [m^3].
    load_volume : each load's volume [m^3]; or ``load_density`` [kg/m^3] to compute it.
    through_origin : fit ``d = slope v^2`` (Eqs. 6-7); False adds an intercept.

    Pass the slope to :func:`drag_coefficients` (``slope_per`` for horizontal falls,
    ``slope_tan`` for vertical ones).
    """
    v = np.asarray(terminal_velocity, dtype=float).ravel()
    m = np.asarray(load_mass, dtype=float).ravel()
    if v.shape != m.shape:
        raise ValueError(f"{v.size} terminal velocities but {m.size} loads: give one load per velocity")
    if v.size < 2:
        raise ValueError("at least two falls are needed to fit a slope")
    if not np.all(np.isfinite(v)) or not np.any(v != 0):
        raise ValueError("terminal_velocity must be finite and not all zero (the slope is drag over v^2)")
    if load_volume is not None and load_density is not None:
        raise ValueError("give load_volume or load_density, not both (they may disagree)")
    if load_volume is None:
        if load_density is None or load_density <= 0:
            raise ValueError("give load_volume or a positive load_density")
        vol = m / load_density
    else:
        vol = np.broadcast_to(np.asarray(load_volume, dtype=float), m.shape)
    d = fall_drag_force(m, vol, segment_mass, segment_volume, water_density=water_density, gravity=gravity)
    x = v * v
    if through_origin:
        slope = float(x @ d / (x @ x))
        intercept = 0.0
        resid = d - slope * x
        dof = max(x.size - 1, 1)
        err = math.sqrt(float(resid @ resid) / dof / float(x @ x))
        ss_tot = float(d @ d)
    else:
        design = np.column_stack([x, np.ones_like(x)])
        (slope, intercept), *_ = np.linalg.lstsq(design, d, rcond=None)
        slope, intercept = float(slope), float(intercept)
        resid = d - slope * x - intercept
        dof = max(x.size - 2, 1)
        sxx = float(((x - x.mean()) ** 2).sum())
        err = math.sqrt(float(resid @ resid) / dof / sxx) if sxx > 0 else math.inf
        ss_tot = float(((d - d.mean()) ** 2).sum())
    r2 = 1.0 - float(resid @ resid) / ss_tot if ss_tot > 0 else 1.0
    return SlopeFit(slope, err, intercept, d, x, r2)
