"""Index bookkeeping: state coordinates, muscles, compartments and the activation map (Y05 App. A)."""

from __future__ import annotations

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.model.constraints import compartment_areas
from tests.problems import as_array, small_params


@pytest.fixture(scope="module", params=[3, 6])
def model(request) -> oc.ArmModel:
    return oc.build_arm_model(small_params(request.param))


def test_q_index_picks_the_right_coordinate(model):
    """q_index(pair, side, c) addresses that mass's coordinate in q0 (compare with initial_points)."""
    pts = oc.initial_points(model.geometry, model.params.initial_shape)
    lay = model.layout
    seen = set()
    for pair in range(1, lay.n_pairs):
        for side in ("ventral", "dorsal"):
            point = lay.point(pair, side)
            for k, c in enumerate("xy"):
                i = lay.q_index(pair, side, c)
                seen.add(i)
                assert model.q0[i] == pts[point, k]
                assert lay.q_names()[i] == f"{c}_{side}_{pair}"
    assert seen == set(range(lay.n_q))  # a bijection onto the free coordinates
    assert np.array_equal(model.base_points, pts[:2])


def test_points_of_q_reassembles_all_masses(model):
    """ArmModel.points(q0) gives the initial posture with the clamped base pair first."""
    pts = oc.initial_points(model.geometry, model.params.initial_shape)
    x, y = model.points(model.q0)
    assert np.array_equal(x, pts[:, 0]) and np.array_equal(y, pts[:, 1])
    stacked = np.stack([model.q0, model.q0 + 1.0])
    xs, ys = model.points(stacked)
    assert xs.shape == (2, model.layout.n_points)
    assert np.allclose(xs[1, 2:], pts[2:, 0] + 1.0) and np.allclose(xs[1, :2], pts[:2, 0])


def test_base_pair_is_not_a_state(model):
    """The clamped base pair has no state coordinates."""
    with pytest.raises(ValueError, match="clamped"):
        model.layout.q_index(0, "dorsal", "x")
    with pytest.raises(ValueError):
        model.layout.point(model.layout.n_pairs, "ventral")
    with pytest.raises(ValueError):
        model.layout.point(1, "left")


def test_muscle_endpoints_connect_the_right_masses(model):
    """Dorsal/ventral longitudinal muscles join consecutive pairs on their side; transverse ones a pair."""
    lay = model.layout
    ends = lay.muscle_endpoints
    n = lay.n_segments
    assert ends.shape == (3 * n + 1, 2) and lay.n_muscles == 3 * n + 1
    for j in range(n):
        assert tuple(ends[lay.dorsal][j]) == (lay.point(j, "dorsal"), lay.point(j + 1, "dorsal"))
        assert tuple(ends[lay.ventral][j]) == (lay.point(j, "ventral"), lay.point(j + 1, "ventral"))
    for i in range(n + 1):
        assert tuple(ends[lay.transverse][i]) == (lay.point(i, "ventral"), lay.point(i, "dorsal"))
    assert lay.muscle_names()[lay.n_segments] == "longitudinal_ventral_0"


def test_model_muscle_lengths_are_endpoint_distances(model):
    """Model muscle lengths at q0 equal the distances between the layout's endpoints."""
    pts = oc.initial_points(model.geometry, model.params.initial_shape)
    ends = model.layout.muscle_endpoints
    n = model.n_segments
    length = as_array(model.function("muscles")(model.q0, np.zeros(model.n_q), np.zeros(n))[0])
    expected = np.linalg.norm(pts[ends[:, 1]] - pts[ends[:, 0]], axis=1)
    assert np.allclose(length, expected, rtol=1e-13)
    # the transverse muscles span the relaxed width in the initial posture
    assert np.allclose(length[model.layout.transverse], model.geometry.width, rtol=1e-12)


def test_activation_map_rows_sum_to_one(model):
    """Each muscle's activation is a convex combination of segment activations; neighbours share transverse."""
    m = model.layout.activation_map
    assert np.allclose(m.sum(axis=1), 1.0)
    assert np.all(m >= 0)
    n = model.n_segments
    a = np.arange(1, n + 1) / n
    mus = m @ a
    lay = model.layout
    assert np.allclose(mus[lay.dorsal], a) and np.allclose(mus[lay.ventral], a)
    t = mus[lay.transverse]
    assert t[0] == a[0] and t[-1] == a[-1]
    assert np.allclose(t[1:-1], 0.5 * (a[:-1] + a[1:]))
    # the model uses this map
    got = as_array(model.function("muscles")(model.q0, np.zeros(model.n_q), a)[3])
    assert np.allclose(got, mus)


def test_compartment_corners_are_counter_clockwise(model):
    """Corners (ventral j, ventral j+1, dorsal j+1, dorsal j) run counter-clockwise: positive areas."""
    lay = model.layout
    straight = oc.straight_points(model.geometry)
    c = lay.compartment_corners
    assert np.all(compartment_areas(straight[:, 0], straight[:, 1], c) > 0)
    for j in range(lay.n_segments):
        p = straight[c[j]]
        # the cross product of consecutive edges is positive at every corner of a convex CCW polygon
        for k in range(4):
            e1 = p[(k + 1) % 4] - p[k]
            e2 = p[(k + 2) % 4] - p[(k + 1) % 4]
            assert e1[0] * e2[1] - e1[1] * e2[0] > 0
    assert np.all(model.target_area > 0)


def test_diagonals_join_opposite_corners_of_each_compartment(model):
    """Each compartment has two diagonals (the shear viscosity's elements), ventral j - dorsal j+1 and
    ventral j+1 - dorsal j: opposite corners, crossing inside the convex relaxed compartment."""
    lay = model.layout
    diag = lay.diagonal_endpoints
    n = lay.n_segments
    assert diag.shape == (2 * n, 2)
    c = lay.compartment_corners
    straight = oc.straight_points(model.geometry)

    def side(p, q, r) -> float:
        return np.sign((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    for j in range(n):
        assert {tuple(diag[j]), tuple(diag[n + j])} == {(c[j, 0], c[j, 2]), (c[j, 1], c[j, 3])}
        (a, b), (e, f) = straight[diag[j]], straight[diag[n + j]]
        # the segments a-b and e-f cross: e and f lie on opposite sides of a-b, and a and b of e-f
        assert side(a, b, e) * side(a, b, f) < 0 and side(e, f, a) * side(e, f, b) < 0
