"""DAE and ODE formulations: pressures of Y05 Eq. 4 with Baumgarte drift control, and state projection."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.formulation import tridiagonal_solve
from tests.problems import as_array, random_state, small_params


@pytest.mark.parametrize("n", [1, 2, 7, 30])
def test_tridiagonal_solve_matches_numpy(n):
    """The symbolic Thomas recursion solves a random SPD tridiagonal system like numpy.linalg.solve."""
    rng = np.random.default_rng(n)
    off = rng.uniform(-1, 1, n - 1)
    diag = np.abs(np.concatenate([[0], off])) + np.abs(np.concatenate([off, [0]])) + rng.uniform(0.1, 2, n)
    A = np.diag(diag) + np.diag(off, 1) + np.diag(off, -1)
    assert np.all(np.linalg.eigvalsh(A) > 0)
    b = rng.standard_normal(n)
    As = ca.SX.sym("A", ca.Sparsity.banded(n, 1)) if n > 1 else ca.SX.sym("A", 1, 1)
    bs = ca.SX.sym("b", n)
    f = ca.Function("solve", [As, bs], [tridiagonal_solve(As, bs)])
    x = as_array(f(ca.DM(A), b))
    assert np.allclose(x, np.linalg.solve(A, b), rtol=1e-12, atol=1e-14)


@pytest.fixture(scope="module")
def setup():
    model = oc.build_arm_model(small_params(5))
    act = oc.TravellingWave()
    return model, act, oc.build_dae(model, act), oc.build_ode(model, act)


def dae_function(form: oc.Formulation) -> ca.Function:
    d = form.dae
    ins = [d["x"], d.get("z", ca.SX(0, 1)), d["p"], d["u"], d["t"]]
    outs = [d["ode"], d.get("alg", ca.SX(0, 1))]
    return ca.Function("dae", ins, outs)


def numpy_pressure(model: oc.ArmModel, act: oc.Activation, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Y05 Eq. 4 with the drift terms, from model functions and NumPy linear algebra."""
    a = evaluate_activation(act, t, model.n_segments)
    f = as_array(model.function("forces")(q, v, a)[0])
    G = np.asarray(model.function("constraint_jacobian")(q))
    gamma = as_array(model.function("gamma")(q, v))
    s = as_array(model.function("areas")(q))
    k = model.params.constraint
    rhs = gamma - k.velocity_gain * G @ v - k.position_gain * (s - model.target_area)
    Minv = 1.0 / model.mass
    return np.linalg.solve((G * Minv) @ G.T, rhs - G @ (Minv * f))


def evaluate_activation(act: oc.Activation, t: float, n: int) -> np.ndarray:
    ts = ca.SX.sym("t")
    th = ca.SX.sym("th", act.n_parameters)
    u = ca.SX.sym("u", act.n_controls)
    return as_array(ca.Function("a", [ts, th, u], [act.expression(ts, th, u, n)])(t, act.parameter_values(), []))


@pytest.mark.parametrize("seed", range(4))
def test_pressure_is_eq4_and_zeroes_the_algebraic_residual(setup, seed):
    """At random states, formulation.pressure solves Eq. 4 and makes the DAE's algebraic residual vanish."""
    model, act, dae, ode = setup
    rng = np.random.default_rng(seed)
    q, v = random_state(model, rng, dq=1e-3, dv=0.2)
    t = rng.uniform(0, 1.5)
    x = np.concatenate([q, v])
    theta = act.parameter_values()
    p = as_array(dae.pressure(t, x, theta, []))
    expected = numpy_pressure(model, act, t, q, v)
    assert np.allclose(p, expected, rtol=1e-8, atol=1e-10 * np.abs(expected).max())
    ode_rhs, alg = dae_function(dae)(x, p, theta, [], t)
    scale = np.abs(np.asarray(model.function("constraint_jacobian")(q))).max() * np.abs(as_array(ode_rhs)).max()
    assert np.abs(as_array(alg)).max() < 1e-10 * scale
    # a different pressure leaves a residual
    _, alg_bad = dae_function(dae)(x, p * 1.01 + 1.0, theta, [], t)
    assert np.abs(as_array(alg_bad)).max() > 1e-6 * scale


@pytest.mark.parametrize("seed", range(3))
def test_ode_and_dae_accelerations_agree(setup, seed):
    """The eliminated ODE and the DAE at z = p give the same q'' and the same pressures."""
    model, act, dae, ode = setup
    rng = np.random.default_rng(100 + seed)
    q, v = random_state(model, rng, dq=1e-3, dv=0.2)
    q, v = oc.consistent_state(model, q, v)
    x = np.concatenate([q, v])
    t = 0.4
    theta = act.parameter_values()
    p = as_array(dae.pressure(t, x, theta, []))
    dae_rhs = as_array(dae_function(dae)(x, p, theta, [], t)[0])
    ode_rhs = as_array(dae_function(ode)(x, ca.DM(0, 1), theta, [], t)[0])
    assert np.allclose(dae_rhs, ode_rhs, rtol=1e-9, atol=1e-12 * np.abs(ode_rhs).max())
    assert np.allclose(ode_rhs[: model.n_q], v)  # q' = v
    assert np.allclose(as_array(ode.acceleration(t, x, theta, [])), ode_rhs[model.n_q :], rtol=1e-12)
    assert np.allclose(as_array(ode.pressure(t, x, theta, [])), p, rtol=1e-12)


def test_acceleration_keeps_areas_constant_to_second_order(setup):
    """On a consistent state, G q'' = gamma: d^2 s / dt^2 = 0 (no Baumgarte correction needed)."""
    model, act, dae, _ = setup
    rng = np.random.default_rng(7)
    q, v = oc.consistent_state(model, *random_state(model, rng, dq=1e-3, dv=0.2))
    x = np.concatenate([q, v])
    qdd = as_array(dae.acceleration(0.3, x, act.parameter_values(), []))
    G = np.asarray(model.function("constraint_jacobian")(q))
    gamma = as_array(model.function("gamma")(q, v))
    assert np.allclose(G @ qdd, gamma, rtol=1e-8, atol=1e-10 * np.abs(G @ qdd).max())


def test_baumgarte_terms_pull_back_a_drifted_state(setup):
    """With area error c and rate c', the formulation imposes c'' = -k_v c' - k_p c."""
    model, act, dae, _ = setup
    rng = np.random.default_rng(8)
    q, v = random_state(model, rng, dq=1e-3, dv=0.2)  # not consistent
    x = np.concatenate([q, v])
    qdd = as_array(dae.acceleration(0.3, x, act.parameter_values(), []))
    G = np.asarray(model.function("constraint_jacobian")(q))
    gamma = as_array(model.function("gamma")(q, v))
    c = as_array(model.function("areas")(q)) - model.target_area
    c_dot = G @ v
    c_ddot = G @ qdd - gamma  # s'' = G q'' + (dG/dt) v
    k = model.params.constraint
    assert np.allclose(c_ddot, -k.velocity_gain * c_dot - k.position_gain * c, rtol=1e-7, atol=1e-12)


def test_consistent_state_projects_onto_constraints(setup):
    """consistent_state: s(q) = s_c to rounding and G(q) v = 0; a consistent state is left unchanged."""
    model, _, _, _ = setup
    rng = np.random.default_rng(9)
    q, v = random_state(model, rng, dq=5e-4, dv=0.3)
    qc, vc = oc.consistent_state(model, q, v)
    s = as_array(model.function("areas")(qc))
    assert np.max(np.abs(s / model.target_area - 1.0)) < 1e-13
    G = np.asarray(model.function("constraint_jacobian")(qc))
    assert np.abs(G @ vc).max() < 1e-12 * np.abs(G).max() * np.abs(vc).max()
    assert np.max(np.abs(qc - q)) < 1e-2  # a small correction
    q2, v2 = oc.consistent_state(model, qc, vc)
    assert np.allclose(q2, qc, atol=1e-15) and np.allclose(v2, vc, atol=1e-13)
    # inputs are not modified
    q_copy = q.copy()
    oc.consistent_state(model, q, v)
    assert np.array_equal(q, q_copy)


def test_build_formulation_dispatch():
    """IDAS gets the DAE, CVODES the ODE; anything else is refused."""
    model = oc.build_arm_model(small_params(3))
    act = oc.TravellingWave()
    assert oc.build_formulation(model, act, "idas").kind == "dae"
    assert oc.build_formulation(model, act, "cvodes").kind == "ode"
    assert "z" in oc.build_formulation(model, act, "idas").dae
    with pytest.raises(ValueError, match="idas"):
        oc.build_formulation(model, act, "rk4")


def test_segment_activation_function_uses_controls():
    """With a piecewise-constant command the segment activation is the control vector u."""
    model = oc.build_arm_model(small_params(3))
    act = oc.PiecewiseConstantActivation([0.0], [[0.1, 0.2, 0.3]])
    form = oc.build_ode(model, act)
    assert np.allclose(as_array(form.segment_activation(0.5, [], [0.3, 0.2, 0.1])), [0.3, 0.2, 0.1])


def test_consistent_state_moves_the_arm_like_impulsive_pressures(setup):
    """The corrections are mass-weighted projections (Y05 App. B: the pressures act through G^T):
    M (v_c - v) and, to first order, M (q_c - q) lie in the range of G^T, i.e. they are
    orthogonal to every motion that keeps the areas (G n = 0). An unweighted projection would
    not be: the masses differ by two orders of magnitude from base to tip."""
    from scipy.linalg import null_space

    model, _, _, _ = setup
    rng = np.random.default_rng(21)
    q, v = random_state(model, rng, dq=1e-7, dv=0.3)
    qc, vc = oc.consistent_state(model, q, v)
    jac = model.function("constraint_jacobian")
    M = model.mass
    N = null_space(np.asarray(jac(qc)))
    dv = M * (vc - v)
    assert np.abs(N.T @ dv).max() < 1e-10 * np.abs(dv).max()
    dq = M * (qc - q)
    assert np.abs(null_space(np.asarray(jac(q))).T @ dq).max() < 1e-5 * np.abs(dq).max()
