"""Physically impossible arm states: found in positions, reported with where and when.

Three checks, all on point positions (NumPy, no CasADi):

* non-finite coordinates (NaN or Inf) of a mass;
* a compartment folded inside out or self-intersecting: its signed area (corners
  counter-clockwise as in the model layout) is not positive, or two opposite edges cross
  (a "bow tie"). A concave ("dart") compartment is a possible shape and is not flagged;
* a muscle shortened to (almost) nothing: length below ``MIN_LENGTH_FRACTION`` of its
  relaxed length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.layout import ArmLayout

__all__ = ["MIN_LENGTH_FRACTION", "StateProblem", "first_problem", "folded_compartments"]

MIN_LENGTH_FRACTION = 0.05
"""Our choice: a muscle shorter than 5 percent of its relaxed length counts as collapsed
(F_a vanishes below 0.4 l0 = 0.5 relaxed lengths already; nothing in a reach comes close)."""


@dataclass(frozen=True)
class StateProblem:
    """The first impossible state found: at which output index, what kind, and a message."""

    index: int
    message: str
    kind: str = "geometry"
    """'non-finite' (the numbers are meaningless from here on) or 'geometry' (a folded
    compartment or a collapsed muscle: the model went where a real arm cannot)."""


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def _crossing(p1, p2, p3, p4) -> np.ndarray:
    """Whether segments p1-p2 and p3-p4 cross properly (each arg: (x, y) arrays of equal shape)."""
    d1 = _cross(p2[0] - p1[0], p2[1] - p1[1], p3[0] - p1[0], p3[1] - p1[1])
    d2 = _cross(p2[0] - p1[0], p2[1] - p1[1], p4[0] - p1[0], p4[1] - p1[1])
    d3 = _cross(p4[0] - p3[0], p4[1] - p3[1], p1[0] - p3[0], p1[1] - p3[1])
    d4 = _cross(p4[0] - p3[0], p4[1] - p3[1], p2[0] - p3[0], p2[1] - p3[1])
    return (d1 * d2 < 0) & (d3 * d4 < 0)


def folded_compartments(x: np.ndarray, y: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Whether each compartment is inside out or self-intersecting, shape (..., n) [bool]."""
    from ..model.constraints import compartment_areas

    c = [(x[..., corners[:, k]], y[..., corners[:, k]]) for k in range(4)]
    inside_out = compartment_areas(x, y, corners) <= 0
    bow_tie = _crossing(c[0], c[1], c[2], c[3]) | _crossing(c[1], c[2], c[3], c[0])
    return inside_out | bow_tie


def first_problem(
    t: np.ndarray, points: np.ndarray, layout: ArmLayout, relaxed_length: np.ndarray
) -> StateProblem | None:
    """The earliest output time at which the arm is in an impossible state, or None.

    Parameters
    ----------
    t : output times (T,) [s]; points : positions (T, 2n+2, 2) [m] in the model's point order;
    layout : index maps; relaxed_length : relaxed length of each muscle (3n+1,) [m].
    """
    finite = np.isfinite(points).all(axis=-1)  # (T, P)
    bad_t = np.flatnonzero(~finite.all(axis=1))
    first: StateProblem | None = None
    if bad_t.size:
        k = int(bad_t[0])
        pt = int(np.flatnonzero(~finite[k])[0])
        side = ("ventral", "dorsal")[pt % 2]
        first = StateProblem(
            k, f"at t = {t[k]:.6g} s the {side} mass of pair {pt // 2} has a non-finite position", "non-finite"
        )
    upto = len(t) if first is None else first.index
    if upto == 0:
        return first
    x, y = points[:upto, :, 0], points[:upto, :, 1]
    folded = folded_compartments(x, y, layout.compartment_corners)  # (T, n)
    if folded.any():
        k = int(np.flatnonzero(folded.any(axis=1))[0])
        j = int(np.flatnonzero(folded[k])[0])
        first = StateProblem(k, f"at t = {t[k]:.6g} s compartment {j} is folded inside out or self-intersecting")
        upto = k
    if upto == 0:
        return first
    ends = layout.muscle_endpoints
    d = points[:upto, ends[:, 1]] - points[:upto, ends[:, 0]]
    ratio = np.linalg.norm(d, axis=-1) / relaxed_length
    collapsed = ratio < MIN_LENGTH_FRACTION
    if collapsed.any():
        k = int(np.flatnonzero(collapsed.any(axis=1))[0])
        mus = int(np.flatnonzero(collapsed[k])[0])
        name = layout.muscle_names()[mus]
        first = StateProblem(
            k, f"at t = {t[k]:.6g} s muscle {name} has collapsed to {ratio[k, mus]:.3g} of its relaxed length"
        )
    return first
