"""Reach metrics of the centre line: its length, straightness, extension time, final length.

* centre line: midpoints of the mass pairs (:attr:`Trajectory.centreline`), and its arc length;
* straightness: base-to-tip distance over centre-line length (1 for a straight arm);
* extension time: first output time at which the straightness reaches a threshold
  (default 0.95) and stays above it for the rest of the run;
* final length: the centre-line length at the last output time.
"""

from __future__ import annotations

import numpy as np

from ..constants import DEFAULT_STRAIGHTNESS_THRESHOLD
from ..trajectory import Trajectory

__all__ = [
    "DEFAULT_STRAIGHTNESS_THRESHOLD",
    "centreline_length",
    "extension_time",
    "final_length",
    "straightness",
]


def centreline_length(trajectory: Trajectory) -> np.ndarray:
    """Length of the centre line (polyline through the pair midpoints) at each output time (T,) [m]."""
    c = trajectory.centreline
    return np.linalg.norm(np.diff(c, axis=1), axis=2).sum(axis=1)


def straightness(trajectory: Trajectory) -> np.ndarray:
    """Base-to-tip distance over centre-line length at each output time (T,) [-]."""
    c = trajectory.centreline
    return np.linalg.norm(c[:, -1] - c[:, 0], axis=1) / centreline_length(trajectory)


def extension_time(trajectory: Trajectory, threshold: float = DEFAULT_STRAIGHTNESS_THRESHOLD) -> float | None:
    """First time [s] from which the straightness stays >= threshold to the end; None if never."""
    if not 0.0 < threshold <= 1.0:
        raise ValueError(f"threshold = {threshold!r} is out of range: use a number in (0, 1]")
    ok = straightness(trajectory) >= threshold
    if not ok[-1]:
        return None
    below = np.flatnonzero(~ok)
    first = 0 if below.size == 0 else below[-1] + 1
    return float(trajectory.t[first])


def final_length(trajectory: Trajectory) -> float:
    """Centre-line length at the last output time [m] (the relaxed arm is 0.24 m long)."""
    return float(centreline_length(trajectory)[-1])
