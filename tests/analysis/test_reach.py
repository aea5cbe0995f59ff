"""Reach metrics of the centre line (octo_casadi.analysis.reach): the extension time's definition."""

from __future__ import annotations

import numpy as np
import pytest

from octo_casadi.analysis import (
    extension_time,
    straightness,
)
from tests.problems import ci_reach


@pytest.mark.parametrize("threshold", [0.9, 0.95, 0.99])
def test_extension_time_is_the_first_frame_from_which_the_arm_stays_straight(threshold: float) -> None:
    """Its definition (docs/analysis.md): S >= threshold at that frame and at every later one, and
    S < threshold at the frame before."""
    traj = ci_reach()
    s = straightness(traj)
    t = extension_time(traj, threshold)
    assert t is not None
    i = int(np.searchsorted(traj.t, t))
    assert traj.t[i] == t and i > 0
    assert np.all(s[i:] >= threshold) and s[i - 1] < threshold
