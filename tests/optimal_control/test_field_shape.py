"""The shape of an activation field (octo_casadi.optimal_control.field_shape).

What could be wrong and is checked: a sampled travelling wave's onsets lie on its front, so the
fitted front speed is the wave's n / ac_t; a field that runs from tip to base is not called
proximal-to-distal; a segment's active time is the length of its intervals at or above half its
own maximum; a segment never active has no onset and does not enter the fit.
"""

from __future__ import annotations

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.optimal_control.field_shape import field_shape
from octo_casadi.optimal_control.verification import wave_field_on


def test_a_sampled_wave_moves_at_its_front_speed():
    n, ac_t = 8, 0.5
    t_grid = np.linspace(0.0, 0.6, 121)  # 5 ms intervals
    a = wave_field_on(oc.WaveParameters(ac_a=0.3, ac_t=ac_t, profile="constant"), t_grid, n)
    shape = field_shape(t_grid, a, target_time=ac_t)
    assert shape["ordered_pairs"] == 1.0 and shape["front_correlation"] > 0.999
    # xi = n t / ac_t reaches i - i0 at t_i = (i - i0) ac_t / n: n / ac_t segments per second
    assert shape["front_speed"] == pytest.approx(n / ac_t, rel=0.02)
    assert shape["wave_front_speed"] == n / ac_t
    onset = np.array(shape["onset"])
    assert np.allclose(onset[1:], (np.arange(2, n + 1) - 1.0) * ac_t / n, atol=0.006)
    # the stiffening wave stays on behind its front: each segment active from its onset to the end
    assert np.allclose(shape["active_time"], 0.6 - onset, atol=0.006)


def test_a_field_from_tip_to_base_is_not_proximal_to_distal():
    t_grid = np.linspace(0.0, 0.4, 5)
    a = np.eye(4)[:, ::-1] * 0.2  # segment 4 first, segment 1 last
    shape = field_shape(t_grid, a)
    assert shape["ordered_pairs"] == 0.0
    assert shape["front_correlation"] == pytest.approx(-1.0) and shape["front_speed"] == pytest.approx(-10.0)


def test_active_time_and_an_inactive_segment():
    t_grid = np.array([0.0, 0.1, 0.2, 0.3, 0.5])
    a = np.array([[0.4, 0.0, 0.0], [0.1, 0.3, 0.0], [0.3, 0.3, 0.0], [0.0, 0.2, 0.0]])
    shape = field_shape(t_grid, a)
    assert shape["active_time"] == pytest.approx([0.2, 0.4, 0.0])  # 0.1 < 0.4 / 2; 0.2 >= 0.3 / 2
    assert shape["onset"][:2] == pytest.approx([0.05, 0.15]) and np.isnan(shape["onset"][2])
    assert shape["peak_time"][:2] == pytest.approx([0.05, 0.15])
    assert shape["active_segments"] == 2 and shape["front_speed"] is None  # two segments: no fit
    with pytest.raises(ValueError, match="activation has shape"):
        field_shape(t_grid, a[:3])
