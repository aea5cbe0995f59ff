"""The arm's parameter groups (octo_casadi.parameters.arm): the paper's defaults, the initial shape's range."""

from __future__ import annotations

import math

import pytest

from octo_casadi.parameters import (
    ArmParameters,
    ParameterError,
    WaveParameters,
)


def test_paper_defaults() -> None:
    """The defaults are the values of Y05 (part I)."""
    p = ArmParameters()
    assert (p.geometry.length, p.geometry.base_width, p.geometry.tip_width) == (0.240, 0.015, 0.001)
    assert p.geometry.n_segments == 20
    assert (p.geometry.arm_density, p.environment.water_density) == (1042.0, 1022.0)
    assert p.muscle.nonlinear.max_stress == 8.0e4
    assert p.muscle.relaxed_length_ratio == 0.8
    assert p.muscle.nonlinear.max_shortening_velocity == 10.0
    assert (p.muscle.linear.passive_stiffness, p.muscle.linear.active_stiffness) == (2000.0, 1.32e5)
    assert (p.muscle.linear.damping, p.muscle.linear.rest_length_ratio) == (9.0, 0.4)
    assert (p.drag.c_per, p.drag.c_tan) == (1.013, 0.0256)
    w = WaveParameters()
    assert (w.ac_a, w.ac_t, w.i0) == (0.625, 1.0, 1.0)
    assert w.termination_length == 0.4  # Fig. 8F: the amplitude falls to zero over about 0.4 of the arm
    assert p.environment.gravity == 9.81  # Y05 Eq. 2: the weight in water of each mass [m/s^2]


def test_curl_angle_range() -> None:
    from octo_casadi.parameters import InitialShapeParameters

    assert InitialShapeParameters(curl_angle=-math.pi).curl_angle == -math.pi
    with pytest.raises(ParameterError, match="curl_angle"):
        InitialShapeParameters(curl_angle=10.0)
