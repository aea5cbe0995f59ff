"""The bend point (octo_casadi.analysis.bend): located to a fraction of a segment, followed, differentiated,
gone; Y05 Fig. 7B's nearly straight path."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.special import erf

from octo_casadi.analysis import (
    arc_length,
    bend_point,
    extension_time,
    tangential_velocity,
)
from tests.problems import standard_reach


def bump_line(n: int, centre: float, width: float, turn: float = 1.5, length: float = 0.24) -> np.ndarray:
    """Centre-line nodes, equally spaced in arc length, of a curve whose curvature is a Gaussian bump.

    The tangent angle is ``turn * Phi((s - centre) / width)``: curvature ``turn / (width sqrt(2 pi))``
    at its peak ``s = centre``.
    """
    s = np.linspace(0.0, length, 20001)
    theta = turn * 0.5 * (1.0 + erf((s - centre) / (np.sqrt(2.0) * width)))
    x = cumulative_trapezoid(np.cos(theta), s, initial=0.0)
    y = cumulative_trapezoid(np.sin(theta), s, initial=0.0)
    nodes = np.linspace(0.0, length, n + 1)
    return np.stack([np.interp(nodes, s, x), np.interp(nodes, s, y)], axis=-1)


@pytest.mark.parametrize("offset", np.linspace(0.0, 1.0, 6))
def test_bend_point_is_located_to_a_fraction_of_a_segment(offset: float) -> None:
    n, length = 20, 0.24
    h = length / n
    centre = (9 + offset) * h
    pts = bump_line(n, centre, 1.5 * h)
    bend = bend_point(pts[None], np.array([0.0]))
    assert bend.present[0]
    assert abs(bend.arc_length[0] - centre) < 0.1 * h  # the nearest node alone is up to h/2 off
    assert bend.fraction[0] == pytest.approx(bend.arc_length[0] / arc_length(pts)[-1])
    # in the plane: on the curve, at that arc length
    fine = bump_line(2000, centre, 1.5 * h)
    true_point = fine[int(round(centre / length * 2000))]
    assert np.linalg.norm(bend.position[0] - true_point) < 0.1 * h


def test_bend_point_follows_the_bump_and_disappears() -> None:
    """A bump travelling to the tip with a clockwise (negative) curl: followed, and gone when it flattens."""
    n, length = 16, 0.24
    t = np.arange(0.0, 1.0001, 0.01)
    centres = 0.2 * length + 0.6 * length * t
    turn = np.where(t < 0.7, -1.5, -0.05)  # flattens at t = 0.7
    lines = np.stack([bump_line(n, c, 0.03, tr) for c, tr in zip(centres, turn, strict=True)])
    bend = bend_point(lines, t)
    assert bend.sign == -1 and np.all(bend.curvature[bend.present] > 0)
    assert bend.disappear_time == pytest.approx(0.7)
    assert bend.present[t < 0.7].all() and not bend.present[t >= 0.7].any()
    assert np.all(np.isnan(bend.position[~bend.present]))
    np.testing.assert_allclose(bend.arc_length[bend.present], centres[t < 0.7], atol=0.1 * length / n)
    # the speed along the arm is 0.6 L/s; the bend's path bends with the arm, so V_tan is close to it
    assert bend.peak_velocity == pytest.approx(0.6 * length, rel=0.15)
    # the tip criterion ends it earlier, once it is 60% along
    early = bend_point(lines, t, tip_fraction=0.6)
    assert early.disappear_time == pytest.approx(t[np.argmax(centres / length >= 0.6)], abs=0.011)
    # a straight arm has no bend
    flat = bend_point(np.repeat(bump_line(n, 0.1, 0.03, 0.0)[None], 5, axis=0), t[:5])
    assert not flat.present.any() and flat.disappear_time is None and flat.peak_velocity is None


def test_tangential_velocity_of_a_point_at_known_speed() -> None:
    t = np.arange(0.0, 1.0 + 1e-9, 0.01)
    speed, radius = 0.3, 0.1
    w = speed / radius
    circle = np.stack([radius * np.cos(w * t), radius * np.sin(w * t)], axis=-1)
    np.testing.assert_allclose(tangential_velocity(t, circle), speed, rtol=0.01)
    # constant acceleration along a line: exact for the quadratic fit
    acc = 0.8
    line = np.stack([0.1 + 0.3 * acc * t**2, 0.4 * acc * t**2], axis=-1)
    np.testing.assert_allclose(tangential_velocity(t, line), acc * t, atol=1e-12)
    # robust to noise: 0.1 mm jitter, where finite differences are off by several percent
    noisy = circle + 1e-4 * np.random.default_rng(0).standard_normal(circle.shape)
    smooth_err = np.max(np.abs(tangential_velocity(t, noisy) / speed - 1.0))
    raw_err = np.max(np.abs(np.linalg.norm(np.gradient(noisy, t, axis=0), axis=1) / speed - 1.0))
    assert smooth_err < 0.04 and smooth_err < 0.6 * raw_err
    with pytest.raises(ValueError, match="equally spaced"):
        tangential_velocity(t**2, circle)


def test_standard_reach_bend_path_is_nearly_straight() -> None:
    """Y05 Fig. 7B: 'the path of the bend point is almost straight' (20 segments; on 8 it zigzags node to node)."""
    traj = standard_reach()
    bend = bend_point(traj)
    assert bend.path_deviation() < 0.12  # a quarter-circle path: 0.21
    assert bend.start_fraction < 0.25 and bend.end_fraction > 0.9
    ext = extension_time(traj)
    assert ext is not None and ext <= bend.disappear_time <= ext + 0.1


def test_propagation_samples_start_where_the_initial_decrease_ends() -> None:
    """V_tan falls for the first samples (the settling), then rises: the peak is searched from the
    first rise on, and that is the public propagation start the velocity figure shades up to."""
    from octo_casadi.analysis.bend import BendPoint

    t = np.arange(8) * 0.1
    v = np.array([0.9, 0.5, 0.2, 0.3, 0.6, 0.4, np.nan, 0.1])
    present = np.ones(8, bool)
    present[-1] = False
    nan = np.full(8, np.nan)
    bend = BendPoint(t, present, np.zeros(8, int), nan, nan, np.full((8, 2), np.nan), nan, v, None, 0.0, None, 1, 5)
    np.testing.assert_array_equal(bend.propagation_samples, [2, 3, 4, 5])
    assert bend.propagation_start_time == pytest.approx(0.2)
    assert bend.peak_velocity == pytest.approx(0.6) and bend.peak_velocity_time == pytest.approx(0.4)
    none = BendPoint(t, np.zeros(8, bool), np.zeros(8, int), nan, nan, nan, nan, v, None, 0.0, None, 1, 5)
    assert none.propagation_samples is None and none.propagation_start_time is None


def _profile(t: np.ndarray, v: np.ndarray):
    from octo_casadi.analysis.bend import BendPoint

    nan = np.full(t.size, np.nan)
    return BendPoint(
        t=t, present=np.isfinite(v), node=np.zeros(t.size, int), arc_length=nan, fraction=nan,
        position=np.zeros((t.size, 2)), curvature=nan, velocity=v, disappear_time=None, threshold=1.0,
        tip_fraction=None, sign=1, window=5,
    )  # fmt: skip


def test_velocity_profile_difference_compares_shapes_on_normalised_time() -> None:
    from octo_casadi.analysis import velocity_profile_difference

    t = np.linspace(0.0, 1.0, 201)
    bell = np.sin(np.pi * t) ** 2
    ref = _profile(t, bell)
    assert velocity_profile_difference(ref, ref) == 0.0
    # the same shape played twice as fast compares equal on t / (its own duration), not on t
    t_fast = np.linspace(0.0, 0.5, 201)
    fast = _profile(t_fast, np.sin(np.pi * t_fast / 0.5) ** 2)
    assert velocity_profile_difference(fast, ref, time_scale=0.5) < 1e-3
    assert velocity_profile_difference(fast, ref) > 0.5
    # twice the speed at every instant: a relative difference of exactly 1
    assert abs(velocity_profile_difference(_profile(t, 2 * bell), ref) - 1.0) < 1e-12
    # only where both bends are present
    absent = bell.copy()
    absent[:100] = np.nan
    assert velocity_profile_difference(_profile(t, absent), ref) < 1e-12
    assert np.isnan(velocity_profile_difference(_profile(t, np.full(t.size, np.nan)), ref))
