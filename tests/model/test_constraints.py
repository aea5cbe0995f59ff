"""Constant-area constraints: shoelace areas, Jacobian G, pressure forces and gamma (Y05 App. A-B)."""

from __future__ import annotations

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.model.constraints import compartment_areas
from tests.problems import as_array, random_state, small_params

ONE_QUAD = np.array([[0, 1, 2, 3]])


def cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def test_unit_square_has_unit_area():
    """Shoelace of the unit square (counter-clockwise) is 1."""
    x = np.array([0.0, 1.0, 1.0, 0.0])
    y = np.array([0.0, 0.0, 1.0, 1.0])
    assert compartment_areas(x, y, ONE_QUAD) == pytest.approx([1.0], abs=1e-15)


@pytest.mark.parametrize("seed", range(5))
def test_convex_quadrilateral_area_equals_two_triangles(seed):
    """Shoelace area of a random convex quadrilateral = sum of its two triangles (cross products)."""
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, 4))
    radii = rng.uniform(0.5, 2.0, 4)
    p = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1) + rng.normal(size=2)
    expected = 0.5 * cross(p[1] - p[0], p[2] - p[0]) + 0.5 * cross(p[2] - p[0], p[3] - p[0])
    assert compartment_areas(p[:, 0], p[:, 1], ONE_QUAD)[0] == pytest.approx(expected, rel=1e-12)
    # translation invariance
    q = p + np.array([3.0, -7.0])
    assert compartment_areas(q[:, 0], q[:, 1], ONE_QUAD)[0] == pytest.approx(expected, rel=1e-10)


def test_clockwise_order_gives_negative_area():
    """Reversing the corner order flips the sign."""
    x = np.array([0.0, 2.0, 2.5, 0.0])
    y = np.array([0.0, 0.0, 1.0, 1.5])
    ccw = compartment_areas(x, y, ONE_QUAD)[0]
    cw = compartment_areas(x, y, ONE_QUAD[:, ::-1])[0]
    assert ccw > 0 and cw == pytest.approx(-ccw, rel=1e-14)


def test_stacked_numpy_input_matches_per_row():
    """(T, n_points) input gives (T, n_compartments) areas equal to evaluating each row."""
    rng = np.random.default_rng(3)
    x, y = rng.normal(size=(5, 8)), rng.normal(size=(5, 8))
    corners = np.array([[0, 2, 3, 1], [2, 4, 5, 3], [4, 6, 7, 5]])
    both = compartment_areas(x, y, corners)
    assert both.shape == (5, 3)
    for t in range(5):
        assert np.allclose(both[t], compartment_areas(x[t], y[t], corners), rtol=1e-14)


@pytest.fixture(scope="module")
def model() -> oc.ArmModel:
    return oc.build_arm_model(small_params(5))


def areas_of(model: oc.ArmModel, q: np.ndarray) -> np.ndarray:
    return as_array(model.function("areas")(q))


def test_model_areas_match_numpy_shoelace(model):
    """The symbolic s(q) agrees with the NumPy shoelace on the same points."""
    rng = np.random.default_rng(0)
    q, _ = random_state(model, rng)
    x, y = model.points(q)
    assert np.allclose(areas_of(model, q), compartment_areas(x, y, model.layout.compartment_corners), rtol=1e-13)


@pytest.mark.parametrize("seed", range(3))
def test_jacobian_matches_central_differences(model, seed):
    """G = ds/dq equals central finite differences of s(q) (exact for the bilinear shoelace)."""
    rng = np.random.default_rng(seed)
    q, _ = random_state(model, rng)
    G = np.asarray(model.function("constraint_jacobian")(q))
    h = 1e-6
    fd = np.empty_like(G)
    for k in range(model.n_q):
        e = np.zeros(model.n_q)
        e[k] = h
        fd[:, k] = (areas_of(model, q + e) - areas_of(model, q - e)) / (2 * h)
    assert np.allclose(G, fd, rtol=1e-7, atol=1e-12)
    # tridiagonal structure of G M^-1 G^T (compartments couple only through shared pairs)
    A = G @ np.diag(1.0 / model.mass) @ G.T
    assert np.allclose(np.triu(A, 2), 0.0) and np.allclose(np.tril(A, -2), 0.0)


@pytest.mark.parametrize("seed", range(3))
def test_pressure_forces_are_gradient_of_pressure_work(model, seed):
    """f_c = G^T p equals the gradient of p . s(q) (virtual work of the pressures), by finite differences."""
    rng = np.random.default_rng(10 + seed)
    q, _ = random_state(model, rng)
    p = rng.uniform(-50, 50, model.n_segments)
    G = np.asarray(model.function("constraint_jacobian")(q))
    h = 1e-6
    grad = np.array(
        [(p @ areas_of(model, q + h * e) - p @ areas_of(model, q - h * e)) / (2 * h) for e in np.eye(model.n_q)]
    )
    assert np.allclose(G.T @ p, grad, rtol=1e-7, atol=1e-10)


def test_positive_pressure_pushes_corners_outwards(model):
    """A positive pressure in one compartment of the straight arm pushes its dorsal masses up, ventral down."""
    q = oc.straight_points(model.geometry)[2:].reshape(-1)
    G = np.asarray(model.function("constraint_jacobian")(q))
    lay = model.layout
    j = 2
    f = G.T @ np.eye(model.n_segments)[j]
    for pair in (j, j + 1):
        assert f[lay.q_index(pair, "dorsal", "y")] > 0
        assert f[lay.q_index(pair, "ventral", "y")] < 0
    assert f[lay.q_index(j + 1, "dorsal", "x")] > 0  # distal end pushed distally
    assert f[lay.q_index(j, "dorsal", "x")] < 0  # proximal end pushed proximally


@pytest.mark.parametrize("seed", range(3))
def test_constraint_forces_do_no_work_on_admissible_motion(model, seed):
    """(G^T p) . v = 0 for any v with G v = 0: the pressures are workless (Lagrange multipliers)."""
    rng = np.random.default_rng(20 + seed)
    q, v = random_state(model, rng)
    G = np.asarray(model.function("constraint_jacobian")(q))
    v_adm = v - G.T @ np.linalg.solve(G @ G.T, G @ v)
    p = rng.uniform(-50, 50, model.n_segments)
    assert np.linalg.norm(G @ v_adm) < 1e-12 * np.linalg.norm(G) * np.linalg.norm(v)
    assert abs((G.T @ p) @ v_adm) < 1e-12 * np.linalg.norm(G.T @ p) * np.linalg.norm(v_adm)


@pytest.mark.parametrize("seed", range(3))
def test_gamma_is_minus_second_derivative_along_straight_motion(model, seed):
    """gamma(q, v) = -d^2/dt^2 s(q + v t) at t = 0 (straight-line motion, q'' = 0)."""
    rng = np.random.default_rng(30 + seed)
    q, v = random_state(model, rng, dv=0.3)
    gamma = as_array(model.function("gamma")(q, v))
    h = 1e-3  # s is quadratic in q: the second difference is exact up to rounding
    second = (areas_of(model, q + h * v) - 2 * areas_of(model, q) + areas_of(model, q - h * v)) / h**2
    assert np.allclose(gamma, -second, rtol=1e-5, atol=1e-9 * np.abs(gamma).max())
    # gamma is quadratic in v
    assert np.allclose(as_array(model.function("gamma")(q, 2 * v)), 4 * gamma, rtol=1e-12)


def test_target_area_is_initial_area(model):
    """s_c = s(q0): the initial posture satisfies the constraints exactly."""
    assert np.array_equal(model.target_area, areas_of(model, model.q0))
