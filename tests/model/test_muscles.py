"""Muscle force laws: the Hill-type model (Y05 Eq. 10) and the damped linear spring (Y05 Eq. 11)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.analysis.dynamics import mechanical_energy, shear_work, state_arrays
from octo_casadi.model import muscles as M
from tests.problems import as_array, random_state, small_params

NL = oc.NonlinearMuscleParameters()
LIN = oc.LinearMuscleParameters()


def fa(x):
    return as_array(M.active_force_length(ca.DM(np.atleast_1d(x)), NL))


def fp(x, p: oc.NonlinearMuscleParameters = NL):
    return as_array(M.passive_force_length(ca.DM(np.atleast_1d(x)), p))


def fv(v, p: oc.NonlinearMuscleParameters = NL):
    return as_array(M.force_velocity(ca.DM(np.atleast_1d(v)), p))


# --------------------------------------------------------------------- F_a


def test_active_force_peaks_at_optimal_length():
    """F_a(1) = 1 and no length gives more."""
    assert fa(1.0)[0] == pytest.approx(1.0, abs=1e-15)
    x = np.linspace(0.0, 2.0, 2001)
    assert fa(x).max() == pytest.approx(1.0, abs=1e-15)
    assert x[np.argmax(fa(x))] == pytest.approx(1.0, abs=1e-12)


def test_active_force_vanishes_smoothly_at_0_4_and_1_6():
    """F_a(0.4) = F_a(1.6) = 0 with zero slope, zero outside, positive inside."""
    for x0 in (0.4, 1.6):
        assert fa(x0)[0] == pytest.approx(0.0, abs=1e-15)
        for h in (1e-3, 1e-5):
            slope = (fa(x0 + h)[0] - fa(x0 - h)[0]) / (2 * h)
            assert abs(slope) < 10 * h  # F_a grows quadratically away from its zero: zero slope
    assert np.all(fa(np.array([0.0, 0.2, 0.39, 1.61, 2.5])) == 0.0)
    assert np.all(fa(np.linspace(0.41, 1.59, 50)) > 0.0)
    # symmetric bump around l0
    x = np.linspace(0.0, 0.6, 13)
    assert np.allclose(fa(1.0 - x), fa(1.0 + x), atol=1e-14)


# --------------------------------------------------------------------- F_p


def test_passive_force_is_zero_up_to_the_relaxed_length():
    """F_p = 0 for l/l0 <= 0.8 (Y05 footnote 6) and strictly increasing above."""
    assert np.all(fp(np.linspace(0.0, 0.8, 81)) == 0.0)
    x = np.linspace(0.8001, 2.0, 200)
    assert np.all(np.diff(fp(x)) > 0)
    assert fp(1.5)[0] == pytest.approx(1.0, rel=1e-12)  # reaches the peak active force at 1.5 l0
    assert fp(1.1)[0] == pytest.approx((0.3 / 0.7) ** 3, rel=1e-12)


def test_passive_force_is_c2_at_the_slack_length():
    """First and second derivatives of F_p are continuous (zero) at x = 0.8, estimated from both sides."""
    x0 = 0.8
    for h in (1e-3, 1e-4):
        right1 = (fp(x0 + 2 * h)[0] - fp(x0 + h)[0]) / h
        left1 = (fp(x0 - h)[0] - fp(x0 - 2 * h)[0]) / h
        right2 = (fp(x0 + 3 * h)[0] - 2 * fp(x0 + 2 * h)[0] + fp(x0 + h)[0]) / h**2
        left2 = (fp(x0 - h)[0] - 2 * fp(x0 - 2 * h)[0] + fp(x0 - 3 * h)[0]) / h**2
        assert left1 == 0.0 and left2 == 0.0
        # one-sided estimates of F_p'(0.8+) and F_p''(0.8+) vanish linearly with h
        assert abs(right1) < 10 * h and abs(right2) < 100 * h
    # a linear passive curve (exponent 2 is the allowed minimum) is still C1
    p2 = NL.replace(passive_exponent=2.0)
    h = 1e-5
    assert abs((fp(x0 + h, p2)[0] - fp(x0, p2)[0]) / h) < 1e-3


def test_passive_energy_derivative_is_passive_force():
    """d/dx of passive_energy (in units of l0) equals F_p."""
    x = np.linspace(0.5, 1.7, 25)
    h = 1e-6
    e = lambda z: as_array(M.passive_energy(ca.DM(z), NL))  # noqa: E731
    dE = (e(x + h) - e(x - h)) / (2 * h)
    assert np.allclose(dE, fp(x), rtol=1e-6, atol=1e-10)
    assert np.all(e(np.array([0.3, 0.8])) == 0.0)


# ------------------------------------------------------- the family of curves

ACTIVE_CURVES = ("quartic", "parabola", "gaussian")
PASSIVE_CURVES = ("cubic", "exponential", "toe_linear")


@pytest.mark.parametrize("curve", ACTIVE_CURVES)
def test_every_active_curve_peaks_at_l0_and_vanishes_at_0_4_and_1_6(curve):
    """Y05 Fig. 4A and text: F_a peaks (= 1) at l0 only and is zero at 0.4 l0 (the linear fit's zero); our
    symmetric choice, zero at 1.6 l0; zero outside, positive inside, rising on [0.4, 1], falling on [1, 1.6]."""
    p = NL.replace(active_curve=curve)
    f = lambda x: as_array(M.active_force_length(ca.DM(np.atleast_1d(x)), p))  # noqa: E731
    assert f(1.0)[0] == pytest.approx(1.0, abs=1e-14)
    x = np.linspace(0.0, 2.0, 4001)
    assert x[np.argmax(f(x))] == pytest.approx(1.0, abs=1e-12) and f(x).max() <= 1.0 + 1e-14
    assert np.all(f(np.array([0.4, 1.6, 0.0, 0.3, 1.7, 2.5])) == pytest.approx(0.0, abs=1e-14))
    inside = np.linspace(0.41, 1.59, 60)
    assert np.all(f(inside) > 0.0)
    rising, falling = np.linspace(0.401, 1.0, 50), np.linspace(1.0, 1.599, 50)
    assert np.all(np.diff(f(rising)) > 0) and np.all(np.diff(f(falling)) < 0)


def test_active_curves_differ():
    """The members are different shapes (the sensitivity study would otherwise compare a curve with itself)."""
    x = np.linspace(0.5, 0.9, 5)
    values = [as_array(M.active_force_length(ca.DM(x), NL.replace(active_curve=c))) for c in ACTIVE_CURVES]
    for i in range(3):
        for j in range(i):
            assert np.max(np.abs(values[i] - values[j])) > 0.05


@pytest.mark.parametrize("curve", PASSIVE_CURVES)
@pytest.mark.parametrize("scale", [1.0, 0.3])
def test_every_passive_curve_starts_at_the_relaxed_length_with_zero_slope(curve, scale):
    """Y05 footnote 6: F_p = 0 up to 0.8 l0, then increasing from zero slope (C1); F_p(1.5) = the scale;
    its energy's derivative is F_p."""
    p = NL.replace(passive_curve=curve, passive_scale=scale)
    f = lambda x: as_array(M.passive_force_length(ca.DM(np.atleast_1d(x)), p))  # noqa: E731
    assert np.all(f(np.linspace(0.0, 0.8, 81)) == 0.0)
    assert np.all(np.diff(f(np.linspace(0.8001, 2.0, 300))) > 0)
    assert f(1.5)[0] == pytest.approx(scale, rel=1e-12)
    for h in (1e-3, 1e-4):
        assert (f(0.8 + h)[0] - f(0.8)[0]) / h < 2 * h * scale * 50  # slope -> 0 linearly with h
    x = np.linspace(0.5, 1.8, 27)
    e = lambda z: as_array(M.passive_energy(ca.DM(z), p))  # noqa: E731
    dE = (e(x + 1e-6) - e(x - 1e-6)) / 2e-6
    assert np.allclose(dE, f(x), rtol=1e-6, atol=1e-10)


def test_passive_curves_differ_and_the_scale_multiplies():
    """Different shapes at the same anchor, and passive_scale scales F_p exactly."""
    x = np.array([1.0, 1.2, 1.8])
    values = [as_array(M.passive_force_length(ca.DM(x), NL.replace(passive_curve=c))) for c in PASSIVE_CURVES]
    for i in range(3):
        for j in range(i):
            assert np.max(np.abs(values[i] - values[j])) > 0.02
    half = as_array(M.passive_force_length(ca.DM(x), NL.replace(passive_scale=0.5)))
    assert np.allclose(half, 0.5 * values[0], rtol=1e-14)


@pytest.mark.parametrize("field", ["active_curve", "passive_curve"])
def test_unknown_curve_is_refused_by_name(field):
    with pytest.raises(oc.ParameterError, match=f"{field} = 'spline'.*one of"):
        NL.replace(**{field: "spline"})


# --------------------------------------------------------------------- F_v


def test_force_velocity_is_y05_piecewise_linear():
    """F_v = 0 for v* <= -1, 1 + v* between, 1.8 for v* >= 0.8 (Y05 after Zajac 1989)."""
    v = np.array([-3.0, -1.0, -0.999, -0.5, 0.0, 0.3, 0.79, 0.8, 1.0, 5.0])
    expected = np.clip(1.0 + v, 0.0, 1.8)
    assert np.allclose(fv(v), expected, atol=1e-15)
    assert fv(0.0)[0] == 1.0  # isometric


def test_smoothed_force_velocity_is_close_and_smooth():
    """The softplus-rounded F_v (width 0.02) stays within 0.02 of Y05's and has a continuous slope."""
    p = NL.replace(force_velocity_smoothing=0.02)
    v = np.linspace(-1.5, 1.3, 2801)
    exact = np.clip(1.0 + v, 0.0, 1.8)
    smooth = fv(v, p)
    assert np.max(np.abs(smooth - exact)) < 0.02
    assert np.max(np.abs(smooth - exact)) == pytest.approx(0.02 * np.log(2.0), rel=1e-3)  # at the corners
    vs = ca.SX.sym("v")
    dfun = ca.Function("d", [vs], [ca.jacobian(M.force_velocity(vs, p), vs)])
    slope = as_array(dfun(ca.DM(v).T))
    assert np.all(np.isfinite(slope))
    assert np.max(np.abs(np.diff(slope))) < 0.05  # no jump at the corners (the exact one jumps by 1)
    assert slope[np.argmin(np.abs(v))] == pytest.approx(1.0, abs=1e-6)
    assert np.all(smooth >= 0) and np.all(smooth <= 1.8)


# ------------------------------------------------------------ model tensions


@pytest.fixture(scope="module")
def nl_model() -> oc.ArmModel:
    return oc.build_arm_model(small_params(5))


def relaxed_quantities(model: oc.ArmModel):
    """Relaxed lengths, cross-sections and optimal lengths of all muscles from Y05's definitions."""
    g = model.geometry
    n = model.n_segments
    l_r = 0.24 / n
    w_mean = 0.5 * (g.width[:-1] + g.width[1:])
    a_long = 0.5 * w_mean**2  # A = w_r d / 2, d = w_r
    a_trans = l_r * g.width  # A = l_r d
    a_trans[[0, -1]] *= model.params.geometry.transverse_end_fraction
    edge = np.hypot(l_r, 0.5 * np.diff(g.width))  # relaxed longitudinal length: the straight arm's slanted edge
    relaxed = np.concatenate([edge, edge, g.width])
    area = np.concatenate([a_long, a_long, a_trans])
    return relaxed, area, relaxed / 0.8


def numpy_kinematics(model: oc.ArmModel, q: np.ndarray, v: np.ndarray):
    x, y = model.points(q)
    vx, vy = model.points(v)
    vx[:2] = vy[:2] = 0.0
    a, b = model.layout.muscle_endpoints.T
    d = np.stack([x[b] - x[a], y[b] - y[a]], axis=1)
    dv = np.stack([vx[b] - vx[a], vy[b] - vy[a]], axis=1)
    length = np.linalg.norm(d, axis=1)
    return length, np.sum(d * dv, axis=1) / length


def test_nonlinear_tension_matches_eq10(nl_model):
    """Model tensions = A sigma_max [a F_a F_v + F_p] + parallel damping, recomputed in NumPy (Y05 Eq. 10)."""
    m = nl_model
    rng = np.random.default_rng(1)
    q, v = random_state(m, rng, dq=2e-3, dv=0.05)
    act = rng.uniform(0, 1, m.n_segments)
    length, velocity, tension, mus_a = (as_array(o) for o in m.function("muscles")(q, v, act))
    L, V = numpy_kinematics(m, q, v)
    assert np.allclose(length, L, rtol=1e-13) and np.allclose(velocity, V, rtol=1e-10, atol=1e-14)
    relaxed, area, l0 = relaxed_quantities(m)
    x = L / l0
    vstar = V / (10.0 * l0)
    f_a = np.maximum(1 - ((x - 1) / 0.6) ** 2, 0) ** 2
    f_p = (np.maximum(x - 0.8, 0) / 0.7) ** 3
    f_v = np.clip(1 + vstar, 0, 1.8)
    expected = area * 8e4 * (mus_a * f_a * f_v + f_p) + 9.0 * area / relaxed * V
    assert np.allclose(tension, expected, rtol=1e-10)


def test_muscle_forces_pull_endpoints_together(nl_model):
    """The muscle force on the free masses is B^T (T e): an isolated tension pulls its two masses together."""
    m = nl_model
    q = m.q0
    F = as_array(m.function("forces")(q, np.zeros(m.n_q), np.ones(m.n_segments))[1])
    T = as_array(m.function("muscles")(q, np.zeros(m.n_q), np.ones(m.n_segments))[2])
    assert np.all(T > 0)
    x, y = m.points(q)
    f = np.zeros((m.layout.n_points, 2))
    for (a, b), t in zip(m.layout.muscle_endpoints, T, strict=True):
        e = np.array([x[b] - x[a], y[b] - y[a]])
        e /= np.linalg.norm(e)
        f[a] += t * e
        f[b] -= t * e
    assert np.allclose(F, f[2:].reshape(-1), rtol=1e-10, atol=1e-12)
    # internal forces: with the base reaction, they sum to zero
    assert np.allclose(f.sum(axis=0), 0.0, atol=1e-12)


def test_linear_tension_zero_at_rest_length():
    """Y05 Eq. 11: no force at l_rest = 0.4 l0 without velocity, for any activation."""
    for a in (0.0, 0.5, 1.0):
        t = float(M.linear_tension(0.4, 0.0, a, 1e-4, 0.8, 1.0, LIN))
        assert t == pytest.approx(0.0, abs=1e-18)
    # damping alone: alpha dl/dt
    t = float(M.linear_tension(0.4, 0.3, 0.7, 1e-4, 0.8, 1.0, LIN))
    assert t == pytest.approx(9.0 * 1e-4 / 0.8 * 0.3, rel=1e-12)


@pytest.fixture(scope="module")
def lin_model() -> oc.ArmModel:
    return oc.build_arm_model(small_params(5, muscle_model="linear"))


def y05_linear_coefficients(model: oc.ArmModel, stiffness: float, scale: float = 1.0) -> np.ndarray:
    """k = stiffness x A / l_r per muscle from Y05's formulas (longitudinal 0.5 T w_r^2 / l_r, transverse T l_r)."""
    g = model.geometry
    n = model.n_segments
    l_r = 0.24 / n
    w_r = 0.5 * (g.width[:-1] + g.width[1:])
    edge = np.hypot(l_r, 0.5 * np.diff(g.width))  # the longitudinal muscle's relaxed length
    k_long = 0.5 * stiffness * w_r**2 / edge
    k_trans = np.full(n + 1, stiffness * l_r)  # T l_r d / w_r with d = w_r
    k_trans[[0, -1]] *= model.params.geometry.transverse_end_fraction
    return scale * np.concatenate([k_long, k_long, k_trans])


def test_linear_coefficients_follow_y05(lin_model):
    """k0, kmax and alpha of every muscle equal Y05's formulas with T_passive, T_active and alpha0."""
    m = lin_model
    rng = np.random.default_rng(2)
    q, v = random_state(m, rng, dq=2e-3, dv=0.05)
    act = rng.uniform(0, 1, m.n_segments)
    length, velocity, tension, mus_a = (as_array(o) for o in m.function("muscles")(q, v, act))
    k0 = y05_linear_coefficients(m, 2000.0)
    kmax = y05_linear_coefficients(m, 1.32e5)
    alpha = y05_linear_coefficients(m, 9.0)
    edge = np.hypot(0.24 / m.n_segments, 0.5 * np.diff(m.geometry.width))
    relaxed = np.concatenate([edge, edge, m.geometry.width])
    rest = 0.4 * relaxed / 0.8
    expected = (k0 + kmax * mus_a) * (length - rest) + alpha * velocity
    assert np.allclose(tension, expected, rtol=1e-10)


def test_optimal_stiffness_length_is_0_8_times_softer():
    """stiffness_length='optimal' divides by l0 = l_r / 0.8: every coefficient is 0.8 x the 'relaxed' one."""
    area, l_r = 3e-5, 0.012
    rel = M.linear_coefficients(area, l_r, l_r / 0.8, LIN)
    opt = M.linear_coefficients(area, l_r, l_r / 0.8, LIN.replace(stiffness_length="optimal"))
    for a, b in zip(rel, opt, strict=True):
        assert float(b) == pytest.approx(0.8 * float(a), rel=1e-14)
    assert float(rel[1]) == pytest.approx(1.32e5 * area / l_r, rel=1e-14)


def test_linear_passive_energy_derivative_is_passive_tension():
    """d/dl of (k0/2)(l - l_rest)^2 is the unactivated, static linear tension."""
    area, l_r = 3e-5, 0.012
    l0 = l_r / 0.8
    h = 1e-7
    for length in (0.005, 0.012, 0.02):
        dE = (
            float(M.linear_passive_energy(length + h, area, l_r, l0, LIN))
            - float(M.linear_passive_energy(length - h, area, l_r, l0, LIN))
        ) / (2 * h)
        assert dE == pytest.approx(float(M.linear_tension(length, 0.0, 0.0, area, l_r, l0, LIN)), rel=1e-6)


def test_elastic_energy_gradient_is_passive_muscle_force(nl_model, lin_model):
    """-grad_q of the model's elastic energy equals the unactivated, static muscle force (both models)."""
    rng = np.random.default_rng(4)
    for m in (nl_model, lin_model):
        q = m.q0 + 2e-3 * rng.standard_normal(m.n_q)  # stretch some muscles beyond slack
        zero_v = np.zeros(m.n_q)
        f = as_array(m.function("forces")(q, zero_v, np.zeros(m.n_segments))[1])
        energy = m.function("energy")
        h = 1e-7
        grad = np.array(
            [
                (float(energy(q + h * e, zero_v)[2]) - float(energy(q - h * e, zero_v)[2])) / (2 * h)
                for e in np.eye(m.n_q)
            ]
        )
        assert np.allclose(-grad, f, rtol=1e-5, atol=1e-8 * np.abs(f).max())


@pytest.mark.parametrize("ratio", [0.5, 2.0])
def test_muscle_group_ratios_scale_cross_sections(ratio):
    """longitudinal_to_transverse and dorsal_to_ventral change tension ratios by the given factor."""
    base = oc.build_arm_model(small_params(4))
    lt = oc.build_arm_model(small_params(4, muscle=oc.MuscleParameters(longitudinal_to_transverse=ratio)))
    dv = oc.build_arm_model(small_params(4, muscle=oc.MuscleParameters(dorsal_to_ventral=ratio)))
    args = (base.q0, np.zeros(base.n_q), np.full(4, 0.5))
    t0 = as_array(base.function("muscles")(*args)[2])
    t_lt = as_array(lt.function("muscles")(*args)[2])
    t_dv = as_array(dv.function("muscles")(*args)[2])
    lay = base.layout
    r_long = t_lt[lay.longitudinal] / t0[lay.longitudinal]
    r_trans = t_lt[lay.transverse] / t0[lay.transverse]
    assert np.allclose(r_long / r_trans[0], ratio) and np.allclose(r_long * r_trans[0], 1.0)
    assert np.allclose(t_dv[lay.dorsal] / t_dv[lay.ventral], ratio * t0[lay.dorsal] / t0[lay.ventral])
    assert np.allclose(t_dv[lay.transverse], t0[lay.transverse])


# ------------------------------------------------------------ shear viscosity

SHEAR = 9.0
"""alpha_s of the tests [N s/m^2] (MuscleParameters.shear_viscosity)."""


@pytest.fixture(scope="module")
def shear_model() -> oc.ArmModel:
    return oc.build_arm_model(small_params(5, muscle=oc.MuscleParameters(shear_viscosity=SHEAR)))


def _shear_force(model: oc.ArmModel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    return as_array(model.function("forces")(q, v, np.full(model.n_segments, 0.5))[4])


def test_shear_viscosity_is_a_dashpot_on_both_diagonals(shear_model):
    """f_s: along each compartment diagonal, c dl/dt pulls the two ends together, c = alpha_s A_long / l_d."""
    m = shear_model
    rng = np.random.default_rng(4)
    q, v = random_state(m, rng, dq=2e-3, dv=0.05)
    x, y = m.points(q)
    vx, vy = m.points(v)
    vx[:2] = vy[:2] = 0.0
    n, g = m.n_segments, m.geometry
    l_r = 0.24 / n
    w_mean = 0.5 * (g.width[:-1] + g.width[1:])
    c = SHEAR * 0.5 * w_mean**2 / np.hypot(l_r, w_mean)  # relaxed diagonal of the straight trapezoid
    f = np.zeros((m.layout.n_points, 2))
    power = 0.0
    for j in range(n):
        for a, b in ((2 * j, 2 * j + 3), (2 * j + 2, 2 * j + 1)):  # ventral j - dorsal j+1, ventral j+1 - dorsal j
            d = np.array([x[b] - x[a], y[b] - y[a]])
            e = d / np.linalg.norm(d)
            rate = e @ np.array([vx[b] - vx[a], vy[b] - vy[a]])
            f[a] += c[j] * rate * e
            f[b] -= c[j] * rate * e
            power -= c[j] * rate**2
    fs = _shear_force(m, q, v)
    assert np.allclose(fs, f[2:].reshape(-1), rtol=1e-10, atol=1e-14)
    assert fs @ v == pytest.approx(power, rel=1e-10) and power < 0  # it only dissipates
    assert np.all(_shear_force(m, q, np.zeros(m.n_q)) == 0.0)


def test_shear_viscosity_is_off_by_default_and_leaves_other_forces_alone(nl_model, shear_model):
    rng = np.random.default_rng(5)
    q, v = random_state(nl_model, rng)
    a = np.full(nl_model.n_segments, 0.5)
    plain = [as_array(o) for o in nl_model.function("forces")(q, v, a)]
    shear = [as_array(o) for o in shear_model.function("forces")(q, v, a)]
    assert np.all(plain[4] == 0.0) and np.abs(shear[4]).max() > 1e-4
    for k in (1, 2, 3):  # muscle, gravity and drag forces do not change
        np.testing.assert_allclose(shear[k], plain[k], rtol=1e-14, atol=1e-18)
    np.testing.assert_allclose(shear[0], plain[0] + shear[4], rtol=1e-12, atol=1e-15)


def test_shear_viscosity_resists_shear_but_not_a_common_translation(shear_model):
    """Moving every free pair alike shears only the compartment at the clamped base; moving one pair
    sideways is resisted."""
    m = shear_model
    v = np.tile([0.0, 0.1], 2 * m.n_segments)  # all free points at 0.1 m/s along y
    fs = _shear_force(m, m.q0, v).reshape(m.n_segments, 4)  # rows: pairs 1..n
    assert np.abs(fs[0]).max() > 1e-4
    np.testing.assert_allclose(fs[1:], 0.0, atol=1e-15)
    one = np.zeros(m.n_q)
    one[m.layout.q_index(3, "ventral", "y")] = one[m.layout.q_index(3, "dorsal", "y")] = 0.1
    fs = _shear_force(m, m.q0, one).reshape(m.n_segments, 4)
    assert fs[2, 1] < 0 and fs[2, 3] < 0  # the moving pair is held back along y


def test_shear_viscosity_dissipation_closes_the_energy_balance():
    """Passive undamped muscles, no drag: the mechanical energy falls by exactly the shear viscosity's work."""
    params = small_params(
        5,
        passive_damping=0.0,
        muscle=oc.MuscleParameters(shear_viscosity=SHEAR),
        drag=oc.DragParameters(model="off"),
    )
    opts = oc.SolverOptions(duration=0.3, output_step=0.002, rtol=1e-8, atol=1e-10)
    traj = oc.simulate(params, oc.TravellingWave(ac_a=0.0), opts)
    model = oc.build_arm_model(params)
    shear = shear_work(traj, model)
    q, v = state_arrays(traj)
    forces = model.function("forces").map(len(traj.t))
    fs = np.asarray(forces(q.T, v.T, np.zeros((model.n_segments, len(traj.t))))[4]).T
    np.testing.assert_array_equal(shear.force, fs)  # the 'shear' function is the shear part of 'forces'
    assert np.all(shear.power <= 1e-15) and shear.dissipated > 1e-6
    energy = mechanical_energy(traj, model)["total"]
    assert np.max(np.abs(energy - energy[0] - shear.work)) < 5e-3 * shear.dissipated


# ------------------------------------------------------- passive calibration


def test_calibration_recovers_a_known_passive_scale():
    """Y05's T_passive procedure in reverse: fitted to a synthetic unactivated run made with passive_scale =
    0.3, the calibration finds 0.3 (to 2%), with a residual far below the default's and an interval around it."""
    from octo_casadi.calibration import calibrate_passive, passive_run, shape_distance, with_passive

    params = small_params(6)
    options = oc.SolverOptions(duration=0.2, output_step=0.02)
    synthetic = passive_run(with_passive(params, 0.3), options)
    assert shape_distance(synthetic, synthetic) == 0.0
    fit = calibrate_passive(synthetic, params, options, bounds=(0.01, 10.0))
    assert fit.scale == pytest.approx(0.3, rel=0.02)
    assert fit.distance < 0.05 * fit.distance_at_default
    assert fit.interval[0] <= fit.scale <= fit.interval[1]


def test_a_configuration_older_than_the_curve_family_means_todays_curves():
    """parameters.ADDED_LATER: a stored configuration without the curve fields (nested in muscle.nonlinear) is
    completed with the values that reproduce it, without touching the stored dict."""
    from octo_casadi.parameters import parameters_from_dict, with_added_later

    stored = {"muscle": {"model": "nonlinear", "nonlinear": {"max_stress": 8.0e4}}, "geometry": {"n_segments": 6}}
    filled = with_added_later(stored)
    assert "active_curve" not in stored["muscle"]["nonlinear"]  # a copy
    nl = filled["muscle"]["nonlinear"]
    assert (nl["active_curve"], nl["passive_curve"], nl["passive_scale"]) == ("quartic", "cubic", 1.0)
    assert filled["geometry"]["rest_shape"] == "straight" and filled["geometry"]["mass_area"] == "relaxed"
    assert parameters_from_dict(oc.ArmParameters, filled) == parameters_from_dict(oc.ArmParameters, stored)


class _FakeRun:
    """A stand-in for a passive run whose centre line depends on log(passive_scale) linearly (see below)."""

    status = "success"

    def __init__(self, centreline: np.ndarray) -> None:
        self.centreline = centreline


def test_calibration_on_a_linear_toy_reports_its_standard_error_as_the_curvature_of_d(monkeypatch):
    """With c(s) = c_ref + log(s / s*) P + R (R a fixed misfit), the fit finds the least-squares log(s), and the
    standard error is the least-squares one, s* sqrt(sigma^2 / |P|^2) with sigma^2 = |R|^2 / (m - 1):
    a number set by the misfit's size and m, not by any noise. A run that fails (here every s > 0.5, which takes
    the upper half of the profile and the default s = 1) is counted and left out, and the fit's other results
    are kept."""
    import octo_casadi.calibration as cal

    rng = np.random.default_rng(7)
    times, nodes = 6, 5
    base = np.zeros((times, nodes, 2))
    base[..., 0] = np.linspace(0.0, 1.0, nodes)  # a straight unit-length centre line: D in units of 1
    pattern = rng.standard_normal((times, nodes, 2)) * 0.01
    misfit = rng.standard_normal((times, nodes, 2)) * 0.002
    true = 0.3

    def centreline(scale: float) -> np.ndarray:
        return base + math.log(scale / true) * pattern + misfit

    def fake_run(params, options):
        scale = params.muscle.nonlinear.passive_scale
        if scale > 0.5:
            raise RuntimeError("the integrator gave up")
        return _FakeRun(centreline(scale))

    monkeypatch.setattr(cal, "passive_run", fake_run)
    reference = _FakeRun(base.copy())
    fit = cal.calibrate_passive(reference, small_params(3), oc.SolverOptions(), bounds=(0.01, 10.0))
    # the fit: sum over nodes of |R + u P|^2 is least at u = -R.P / P.P, u = log(s / s*)
    r, p = misfit.reshape(-1, 2), pattern.reshape(-1, 2)
    u_best = -float(np.sum(r * p) / np.sum(p * p))
    assert math.log(fit.scale / true) == pytest.approx(u_best, abs=2e-3)
    assert fit.failed_candidates > 0 and all(s <= 0.5 for s, _ in fit.profile) and len(fit.profile) >= 3
    assert fit.distance_at_default is None
    # the standard error: residuals are node distances |c - c_ref|, their derivative in log(s) at the fit
    m = times * nodes
    dist = np.linalg.norm(r + u_best * p, axis=1)
    jac = np.einsum("ij,ij->i", r + u_best * p, p) / dist
    sigma2 = float(dist @ dist) / (m - 1)
    expected = fit.scale * math.sqrt(sigma2 / float(jac @ jac))
    assert fit.standard_error == pytest.approx(expected, rel=0.05)
    assert fit.distance == pytest.approx(math.sqrt(np.mean(dist**2)), rel=1e-3)
