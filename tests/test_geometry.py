"""Rest geometry, masses, cross-sections and the initial posture (Y05 'Arm properties', Eq. 2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

import octo_casadi as oc
from octo_casadi.geometry import tangent_angle
from octo_casadi.model.constraints import compartment_areas
from octo_casadi.model.layout import ArmLayout
from tests.problems import small_params


@pytest.fixture(scope="module", params=[4, 7, 20])
def geom(request) -> tuple[oc.ArmParameters, oc.ArmGeometry]:
    params = small_params(request.param)
    return params, oc.build_geometry(params)


def width_at(params: oc.ArmParameters, s: float) -> float:
    g = params.geometry
    return g.base_width + (g.tip_width - g.base_width) * s / g.length


def test_width_tapers_linearly_from_15_to_1_mm(geom):
    """Width is 15 mm at the base, 1 mm at the tip and linear in arc length (Y05)."""
    params, g = geom
    assert g.width[0] == pytest.approx(0.015, abs=1e-15)
    assert g.width[-1] == pytest.approx(0.001, abs=1e-15)
    assert np.allclose(np.diff(g.width, 2), 0.0, atol=1e-15)
    assert np.all(np.diff(g.width) < 0)
    assert np.array_equal(g.depth, g.width)  # depth equals width (Y05)
    assert g.length == pytest.approx(0.24)
    assert np.allclose(g.segment_length, 0.24 / g.n_segments, rtol=1e-12)


def test_frustum_volume_equals_integral_of_square_cross_section(geom):
    """Compartment volume = integral of width x depth (= width^2) along the compartment."""
    params, g = geom
    for j in range(g.n_segments):
        s0, s1 = g.arc_length[j], g.arc_length[j + 1]
        expected, _ = quad(lambda s: width_at(params, s) ** 2, s0, s1, epsabs=1e-16, epsrel=1e-12)
        assert g.segment_volume[j] == pytest.approx(expected, rel=1e-10)


def test_point_masses_sum_to_density_times_volume(geom):
    """Sum of point masses = rho_arm * total arm volume; each compartment shares its mass equally by 4."""
    params, g = geom
    total_volume, _ = quad(lambda s: width_at(params, s) ** 2, 0.0, 0.24, epsabs=1e-16, epsrel=1e-12)
    assert g.point_mass.sum() == pytest.approx(params.geometry.arm_density * total_volume, rel=1e-10)
    # interior pairs carry a quarter of each of their two compartments, the ends one compartment
    rho = params.geometry.arm_density
    pair_mass = g.point_mass[0::2]
    assert np.allclose(g.point_mass[0::2], g.point_mass[1::2])
    assert pair_mass[0] == pytest.approx(0.25 * rho * g.segment_volume[0], rel=1e-12)
    assert pair_mass[-1] == pytest.approx(0.25 * rho * g.segment_volume[-1], rel=1e-12)
    assert np.allclose(pair_mass[1:-1], 0.25 * rho * (g.segment_volume[:-1] + g.segment_volume[1:]), rtol=1e-12)


def test_weight_in_water_is_buoyancy_corrected_and_shared_like_mass(geom):
    """w = (rho_arm - rho_water) V g (Y05 Eq. 2), shared among the masses like the mass itself."""
    params, g = geom
    rho_a, rho_w = params.geometry.arm_density, params.environment.water_density
    grav = params.environment.gravity
    assert g.point_weight.sum() == pytest.approx((rho_a - rho_w) * g.segment_volume.sum() * grav, rel=1e-12)
    assert np.allclose(g.point_weight / g.point_mass, (rho_a - rho_w) * grav / rho_a, rtol=1e-12)


def test_gravity_off_removes_weight():
    """EnvironmentParameters(gravity=0) leaves the masses but no weight."""
    g = oc.build_geometry(small_params(5, gravity=0.0))
    assert np.all(g.point_weight == 0.0)
    assert np.all(g.point_mass > 0.0)


def test_cross_sections_follow_y05(geom):
    """A_long = w_r d / 2 with the compartment's mean width; A_trans = l_r d inside, a fraction at the ends."""
    params, g = geom
    w_mean = 0.5 * (g.width[:-1] + g.width[1:])
    assert np.allclose(g.longitudinal_area, 0.5 * w_mean * w_mean, rtol=1e-12)
    l_r = 0.24 / g.n_segments
    frac = params.geometry.transverse_end_fraction
    assert np.allclose(g.transverse_area[1:-1], l_r * g.depth[1:-1], rtol=1e-12)
    assert g.transverse_area[0] == pytest.approx(frac * l_r * g.depth[0], rel=1e-12)
    assert g.transverse_area[-1] == pytest.approx(frac * l_r * g.depth[-1], rel=1e-12)


def test_transverse_end_fraction_one_is_y05_literal():
    """transverse_end_fraction = 1 gives the end muscles the full l_r d of Y05."""
    params = small_params(5)
    params = params.replace(geometry=params.geometry.replace(transverse_end_fraction=1.0))
    g = oc.build_geometry(params)
    l_r = 0.24 / 5
    assert np.allclose(g.transverse_area, l_r * g.depth, rtol=1e-12)


def test_straight_arm_compartments_are_trapezoids(geom):
    """Straight relaxed arm: area of compartment j = l (w_j + w_{j+1}) / 2, pairs straddle the x axis."""
    params, g = geom
    pts = oc.straight_points(g)
    area = compartment_areas(pts[:, 0], pts[:, 1], ArmLayout(g.n_segments).compartment_corners)
    expected = g.segment_length * 0.5 * (g.width[:-1] + g.width[1:])
    assert np.allclose(area, expected, rtol=1e-12)
    assert np.allclose(pts[1::2, 1], 0.5 * g.width)  # dorsal at +y
    assert np.allclose(pts[0::2, 1], -0.5 * g.width)  # ventral at -y
    assert np.allclose(pts[0::2, 0], g.arc_length)


def test_straight_arm_rotated_by_base_angle_keeps_areas(geom):
    """Rotating the straight arm (base_angle) is a rigid motion: same compartment areas."""
    params, g = geom
    corners = ArmLayout(g.n_segments).compartment_corners
    p0 = oc.straight_points(g)
    p1 = oc.straight_points(g, base_angle=0.7)
    a0 = compartment_areas(p0[:, 0], p0[:, 1], corners)
    a1 = compartment_areas(p1[:, 0], p1[:, 1], corners)
    assert np.allclose(a0, a1, rtol=1e-12)
    r = np.array([[math.cos(0.7), -math.sin(0.7)], [math.sin(0.7), math.cos(0.7)]])
    assert np.allclose(p0 @ r.T, p1, atol=1e-15)


@pytest.mark.parametrize("curl", [math.pi, -math.pi, 1.0, 0.0])
def test_initial_shape_keeps_centreline_chords(geom, curl):
    """Initial posture: the chord between consecutive centre-line nodes equals the relaxed segment length."""
    params, g = geom
    shape = params.initial_shape.replace(curl_angle=curl)
    pts = oc.initial_points(g, shape)
    centre = 0.5 * (pts[0::2] + pts[1::2])
    chords = np.linalg.norm(np.diff(centre, axis=0), axis=1)
    assert np.allclose(chords, g.segment_length, rtol=1e-12)
    assert np.allclose(centre[0], 0.0, atol=1e-16)  # base node at the origin
    # each pair straddles its node at the relaxed width
    assert np.allclose(np.linalg.norm(pts[1::2] - pts[0::2], axis=1), g.width, rtol=1e-12)


@pytest.mark.parametrize("curl", [math.pi, -math.pi, 2.0])
def test_tangent_turns_by_curl_angle(curl):
    """The tangent turns by exactly curl_angle from base to tip, monotonically."""
    params = small_params(20)
    shape = params.initial_shape.replace(curl_angle=curl, base_angle=0.3)
    s = np.linspace(0.0, 0.24, 201)
    angle = tangent_angle(s, 0.24, shape)
    assert angle[0] == pytest.approx(0.3, abs=1e-14)
    assert angle[-1] - angle[0] == pytest.approx(curl, abs=1e-12)
    assert np.all(np.sign(np.diff(angle)) == np.sign(curl))
    # the dorsal-minus-ventral vector of the base pair is the normal at the base angle
    g = oc.build_geometry(params)
    pts = oc.initial_points(g, shape)
    normal = (pts[1] - pts[0]) / g.width[0]
    assert np.allclose(normal, [-math.sin(0.3), math.cos(0.3)], atol=1e-14)


def test_default_posture_is_curled_with_ventral_side_up():
    """Default posture (curl pi): the distal arm points back (-x) with its ventral side up (+y)."""
    g = oc.build_geometry(oc.ArmParameters())
    pts = oc.initial_points(g, oc.InitialShapeParameters())
    tip_v, tip_d = pts[-2], pts[-1]
    centre = 0.5 * (pts[0::2] + pts[1::2])
    assert centre[-1, 0] < centre[-2, 0]  # last chord points along -x
    assert tip_v[1] > tip_d[1]  # ventral above dorsal at the tip


def test_initial_compartments_are_not_inverted():
    """Every compartment of the curled posture has positive (counter-clockwise) area close to the straight one."""
    params = oc.ArmParameters()
    g = oc.build_geometry(params)
    corners = ArmLayout(g.n_segments).compartment_corners
    curled = oc.initial_points(g, params.initial_shape)
    straight = oc.straight_points(g)
    a_c = compartment_areas(curled[:, 0], curled[:, 1], corners)
    a_s = compartment_areas(straight[:, 0], straight[:, 1], corners)
    assert np.all(a_c > 0)
    # bending a segment by a small angle changes its area only at second order
    assert np.allclose(a_c, a_s, rtol=0.05)


def test_diagonal_length_is_the_relaxed_distance_between_opposite_corners(geom):
    _, g = geom
    pts = oc.straight_points(g)
    diag = ArmLayout(g.n_segments).diagonal_endpoints
    d = np.linalg.norm(pts[diag[:, 1]] - pts[diag[:, 0]], axis=1)
    np.testing.assert_allclose(d[: g.n_segments], g.diagonal_length, rtol=1e-13)
    np.testing.assert_allclose(d[g.n_segments :], g.diagonal_length, rtol=1e-13)
    assert np.all(g.diagonal_length > g.segment_length)


@pytest.mark.parametrize("position", [None, 0.35, 0.6])
def test_initial_bend_peaks_at_bend_position(position):
    """The curled posture's curvature peaks at bend_position L (our choice of initial shape,
    default 0.2: the bend starts near the base, Y05 Fig. 6), to half a segment."""
    from octo_casadi.analysis import curvature, curvature_arc_length

    params = oc.ArmParameters()
    shape = params.initial_shape if position is None else params.initial_shape.replace(bend_position=position)
    expected = 0.2 if position is None else position
    g = oc.build_geometry(params)
    pts = oc.initial_points(g, shape)
    centre = 0.5 * (pts[0::2] + pts[1::2])
    k, s = curvature(centre), curvature_arc_length(centre)
    peak = s[np.argmax(np.abs(k))]
    assert abs(peak - expected * params.geometry.length) <= 0.5 * g.segment_length.max()


# ------------------------------------------------------------ rest shape


def _passive_drift(rest_shape: str, model: str = "nonlinear", n: int = 6, duration: float = 1.0) -> float:
    """Largest displacement of any mass from its start over an unactivated run without gravity [L]."""
    params = small_params(n, gravity=0.0, muscle_model=model)
    params = params.replace(geometry=params.geometry.replace(rest_shape=rest_shape))
    traj = oc.simulate(params, oc.TravellingWave(ac_a=0.0), oc.SolverOptions(duration=duration))
    assert traj.status == "success", traj.message
    points = np.concatenate([traj.ventral, traj.dorsal], axis=1)
    return float(np.max(np.linalg.norm(points - points[0], axis=-1)) / params.geometry.length)


def test_initial_rest_shape_relaxes_every_muscle_at_the_start():
    """rest_shape = 'initial': every muscle's relaxed length is its length in the initial posture, so the
    passive nonlinear tension is zero there; 'straight' keeps the straight arm's lengths (Y05)."""
    params = small_params(6)
    straight = oc.build_arm_model(params)
    initial = oc.build_arm_model(params.replace(geometry=params.geometry.replace(rest_shape="initial")))
    muscles = initial.function("muscles")
    z = np.zeros(initial.n_q)
    length, _, tension, _ = (np.asarray(o).ravel() for o in muscles(initial.q0, z, np.zeros(6)))
    assert np.allclose(initial.muscle_relaxed_length, length, rtol=1e-14)
    assert np.max(np.abs(tension)) < 1e-30  # roundoff of l / l0 - 0.8, cubed
    ratio = length / straight.muscle_relaxed_length
    assert ratio.min() < 0.8 and ratio.max() > 1.2  # the curl squeezes the inner side and stretches the outer
    geo = straight.geometry
    expected = np.concatenate([geo.longitudinal_length, geo.longitudinal_length, geo.width])
    assert np.array_equal(straight.muscle_relaxed_length, expected)


def test_initial_rest_shape_keeps_the_unactivated_arm_still():
    """Issue 17: rest_shape = 'initial', gravity off, no activation: within 1e-6 L of its start over 1 s;
    with the paper's straight rest shape the same arm recoils by a sizeable fraction of its length."""
    assert _passive_drift("initial") < 1e-6
    assert _passive_drift("straight", duration=0.3) > 0.05


def test_target_mass_area_makes_masses_those_of_the_constrained_volumes():
    """mass_area = 'target': each compartment's mass and weight are scaled by its constant-area target over its
    relaxed area (up to 4.7% lighter at the bend of the paper's posture); 'relaxed' (default) keeps the relaxed
    volumes, so the two differ exactly there."""
    params = small_params(20)
    relaxed = oc.build_arm_model(params)
    target = oc.build_arm_model(params.replace(geometry=params.geometry.replace(mass_area="target")))
    g0, g1 = relaxed.geometry, target.geometry
    straight_area = g0.segment_length * 0.5 * (g0.width[:-1] + g0.width[1:])
    ratio = relaxed.target_area / straight_area
    assert ratio.min() == pytest.approx(0.9529, abs=2e-4) and ratio.max() <= 1.0 + 1e-12
    assert np.allclose(g1.segment_volume / g0.segment_volume, ratio, rtol=1e-12)
    # pair masses: a quarter of each neighbouring compartment's, so the point masses follow the ratio too
    pair = lambda g: np.asarray(g.point_mass[0::2])  # noqa: E731
    comp = params.geometry.arm_density
    expected = np.zeros(21)
    expected[:-1] += 0.25 * comp * g1.segment_volume
    expected[1:] += 0.25 * comp * g1.segment_volume
    assert np.allclose(pair(g1), expected, rtol=1e-12)
    assert np.allclose(g1.point_weight / g0.point_weight, g1.point_mass / g0.point_mass, rtol=1e-12)
    assert np.allclose(target.target_area, relaxed.target_area, rtol=1e-14)  # the targets themselves unchanged
