"""Analysis: curvature, the bend point and its velocity, drag work, muscle lengths, Psi, all metrics."""

from __future__ import annotations

import dataclasses
import json
from functools import cache

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.special import erf

import octo_casadi as oc
from octo_casadi.analysis import (
    AnalysisError,
    arc_length,
    bend_point,
    centreline_length,
    curvature,
    curvature_arc_length,
    drag_work,
    extension_time,
    final_length,
    mechanical_energy,
    muscle_lengths,
    psi,
    reach_metrics,
    shear_work,
    straightness,
    tangential_velocity,
)
from tests.problems import small_params, standard_reach, straight_relaxed

# --- synthetic centre lines -------------------------------------------------------------------------


def circle_points(radius: float, n: int, span: float = 1.5 * np.pi, *, clockwise: bool = False, phase: float = 0.3):
    """n+1 points on a circle of ``radius``, equally spaced over ``span`` radians, shifted off the origin."""
    a = phase + np.linspace(0.0, span, n + 1) * (-1.0 if clockwise else 1.0)
    return np.stack([0.07 + radius * np.cos(a), -0.02 + radius * np.sin(a)], axis=-1)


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


@pytest.mark.parametrize("radius", [0.01, 0.05, 0.3])
@pytest.mark.parametrize("n", [12, 40])
def test_curvature_of_a_circle_is_one_over_its_radius(radius: float, n: int) -> None:
    span = 1.5 * np.pi
    dtheta = span / n
    pts = circle_points(radius, n, span)
    exact = (dtheta / 2) / np.sin(dtheta / 2)  # the documented second-order factor, 1 + dtheta^2 / 24
    for where, count in (("nodes", n - 1), ("segments", n)):
        k = curvature(pts, where)
        inner = k if where == "nodes" else k[1:-1]  # the end segments carry half a turn only
        assert k.shape == (count,)
        np.testing.assert_allclose(inner * radius, exact, rtol=1e-12)
        assert abs(inner[0] * radius - 1.0) < dtheta**2 / 20
    # clockwise: the same magnitude, the other sign
    np.testing.assert_allclose(curvature(circle_points(radius, n, span, clockwise=True)) * radius, -exact, rtol=1e-12)


def test_curvature_integrates_to_the_total_turning() -> None:
    rng = np.random.default_rng(3)
    pts = np.cumsum(
        rng.uniform(0.005, 0.02, (30, 1))
        * np.stack([np.cos(np.cumsum(rng.normal(0, 0.3, 30))), np.sin(np.cumsum(rng.normal(0, 0.3, 30)))], -1),
        axis=0,
    )
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    d = np.diff(pts, axis=0)
    total = np.sum(np.diff(np.unwrap(np.arctan2(d[:, 1], d[:, 0]))))
    k_nodes, k_segs = curvature(pts, "nodes"), curvature(pts, "segments")
    assert np.sum(k_nodes * 0.5 * (seg[:-1] + seg[1:])) == pytest.approx(total, rel=1e-12)
    assert np.sum(k_segs * seg) == pytest.approx(total, rel=1e-12)
    s = arc_length(pts)
    assert s[0] == 0.0 and s[-1] == pytest.approx(seg.sum())
    np.testing.assert_allclose(curvature_arc_length(pts, "segments"), 0.5 * (s[1:] + s[:-1]))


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


# --- runs ------------------------------------------------------------------------------------------


@cache
def ci_reach() -> oc.Trajectory:
    """A CI-sized standard reach: 8 segments, ac_t 0.5 s, 0.8 s simulated."""
    return oc.simulate(small_params(8), oc.TravellingWave(ac_t=0.5), oc.SolverOptions(duration=0.8))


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


def test_ci_reach_bend_moves_from_base_to_tip_and_vanishes_as_the_arm_straightens() -> None:
    traj = ci_reach()
    m = reach_metrics(traj)
    assert m["extension_time"] == extension_time(traj)
    assert m["straightness_final"] == pytest.approx(straightness(traj)[-1])
    assert m["final_length"] == pytest.approx(final_length(traj)) == pytest.approx(centreline_length(traj)[-1])
    bend = bend_point(traj)
    frac = bend.fraction[bend.present]
    assert frac[0] < 0.3 and frac[-1] > 0.8
    assert np.all(frac > np.maximum.accumulate(frac) - 0.1)  # never back by more than a tenth of the arm
    assert m["bend_disappear_time"] is not None and m["extension_time"] is not None
    assert abs(m["bend_disappear_time"] - m["extension_time"]) < 0.1
    assert 0.0 < m["bend_peak_velocity"] < 2.0
    # drag dissipates; the two parts are of one magnitude (Y05: 'almost the same')
    per, tan = m["drag_work_perpendicular"], m["drag_work_tangential"]
    assert per < 0 and tan < 0 and 1 / 3 < per / tan < 3
    r = m["muscle_length_range"]
    assert set(r) == {"longitudinal_dorsal", "longitudinal_ventral", "longitudinal", "transverse", "all"}
    for v in r.values():
        assert 0.3 < v["min"] <= v["p5"] < v["p95"] <= v["max"] < 1.6
    json.dumps(m, allow_nan=False)


def test_standard_reach_bend_path_is_nearly_straight() -> None:
    """Y05 Fig. 7B: 'the path of the bend point is almost straight' (20 segments; on 8 it zigzags node to node)."""
    traj = standard_reach()
    bend = bend_point(traj)
    assert bend.path_deviation() < 0.12  # a quarter-circle path: 0.21
    assert bend.start_fraction < 0.25 and bend.end_fraction > 0.9
    ext = extension_time(traj)
    assert ext is not None and ext <= bend.disappear_time <= ext + 0.1


def test_saved_and_fresh_trajectories_give_the_same_metrics(tmp_path) -> None:
    traj = ci_reach()
    again = oc.Trajectory.load(traj.save(tmp_path / "run.npz"))
    assert reach_metrics(again) == reach_metrics(traj)


def test_drag_work_is_dissipative_and_closes_the_energy_balance() -> None:
    """Passive, undamped muscles: the mechanical energy changes by exactly the drag work."""
    params = small_params(6, passive_damping=0.0)
    opts = oc.SolverOptions(duration=0.3, output_step=0.002, rtol=1e-8, atol=1e-10)
    traj = oc.simulate(params, oc.TravellingWave(ac_a=0.0), opts)
    drag = drag_work(traj)
    energy = mechanical_energy(traj)
    assert np.all(drag.power_perpendicular <= 1e-15) and np.all(drag.power_tangential <= 1e-15)
    assert drag.total_perpendicular < 0 and drag.total_tangential < 0
    assert drag.dissipated_perpendicular == -drag.total_perpendicular
    work = drag.work_perpendicular + drag.work_tangential
    change = energy["total"] - energy["total"][0]
    assert abs(work[-1]) > 1e-5  # something happens
    assert np.max(np.abs(change - work)) < 5e-3 * abs(work[-1])
    assert drag.force_integral("perpendicular") > 0 and drag.force_integral("tangential") > 0


def test_shear_work_is_zero_for_the_paper_model() -> None:
    shear = shear_work(ci_reach())
    assert shear.force.shape == (len(ci_reach().t), 4 * ci_reach().n_segments)
    assert not np.any(shear.force) and shear.dissipated == 0.0


def test_muscle_lengths_of_the_relaxed_arm_are_its_relaxed_ratio() -> None:
    """l0 = relaxed length / 0.8, so every muscle of the straight relaxed arm sits at 0.8 l0."""
    params = straight_relaxed(5)
    traj = oc.simulate(params, oc.TravellingWave(ac_a=0.0), oc.SolverOptions(duration=0.02))
    lengths = muscle_lengths(traj)
    assert lengths.ratio.shape == (len(traj.t), 16)
    np.testing.assert_allclose(lengths.ratio[0], params.muscle.relaxed_length_ratio, rtol=1e-9)
    r = lengths.ranges()["transverse"]
    assert r["min"] == pytest.approx(0.8, abs=1e-3) and r["max"] == pytest.approx(0.8, abs=1e-3)


def test_psi_is_zero_against_itself_and_grows_with_the_difference() -> None:
    traj = ci_reach()
    assert psi(traj, traj) == 0.0

    def shifted(d: float) -> oc.Trajectory:
        return dataclasses.replace(traj, ventral=traj.ventral + d, dorsal=traj.dorsal - d)

    values = [psi(shifted(d), traj) for d in (1e-3, 3e-3, 1e-2)]
    assert values[0] < values[1] < values[2]
    count = len(traj.t) * 2 * (traj.n_segments + 1) * 2  # every mass, both coordinates
    assert values[2] == pytest.approx(np.log1p(count * 1e-4), rel=1e-12)
    with pytest.raises(AnalysisError, match="output grid"):
        psi(traj, dataclasses.replace(traj, t=traj.t * 1.01))


def test_model_measures_need_the_parameters() -> None:
    traj = dataclasses.replace(ci_reach(), metadata={})
    with pytest.raises(AnalysisError, match="params"):
        drag_work(traj)
    assert bend_point(traj).present.any()  # geometry alone needs none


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
