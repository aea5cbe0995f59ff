"""Water drag on the compartments (Y05 Eqs. 6-7): direction, magnitude, Reynolds option and sharing."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from tests.problems import as_array, energies, small_params, state_matrix

N = 5
RHO_W = 1022.0
NU = 1e-6


def straight_model(**drag_fields) -> oc.ArmModel:
    return oc.build_arm_model(small_params(N, curl_angle=0.0, drag=oc.DragParameters(**drag_fields)))


def drag_parts(model: oc.ArmModel, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    per, tan = model.function("drag")(q, v)
    return as_array(per).reshape(-1, 2), as_array(tan).reshape(-1, 2)


def radius_and_length(model: oc.ArmModel) -> tuple[np.ndarray, float]:
    """Relaxed compartment radius (half the mean width) and length of the straight arm."""
    w = model.geometry.width
    return 0.25 * (w[:-1] + w[1:]), 0.24 / model.n_segments


def per_pair_expected(k: np.ndarray, base_factor: float) -> np.ndarray:
    """Drag magnitude on each point of pairs 1..n when compartment j has drag k_j (a quarter per corner).

    ``base_factor`` is what the base compartment's free corners get relative to k_0 / 4: 1 if each
    corner moves at its own velocity, 1/4 if the compartment's mean velocity (half, with the
    clamped base) is used.
    """
    n = len(k)
    out = np.zeros(n)  # indexed by pair - 1
    for j in range(n):
        for pair in (j, j + 1):
            if pair == 0:
                continue
            factor = base_factor if j == 0 else 1.0
            out[pair - 1] += 0.25 * k[j] * factor
    return out


@pytest.mark.parametrize("sharing", ["corner", "compartment"])
def test_axial_translation_gives_only_tangential_drag(sharing):
    """A straight arm sliding along its axis feels 1/2 rho c_tan (2 pi r l) u^2 per compartment, along -x."""
    m = straight_model(sharing=sharing)
    u = 0.3
    v = np.tile([u, 0.0], 2 * N)
    per, tan = drag_parts(m, m.q0, v)
    assert np.abs(per).max() < 1e-15
    assert np.abs(tan[:, 1]).max() < 1e-15
    r, l = radius_and_length(m)
    k = 0.5 * RHO_W * 0.0256 * (2 * math.pi * r * l) * u**2
    expected = per_pair_expected(k, 1.0 if sharing == "corner" else 0.25)
    assert np.allclose(-tan[0::2, 0], expected, rtol=1e-12)  # ventral masses
    assert np.allclose(-tan[1::2, 0], expected, rtol=1e-12)  # dorsal masses
    # masses of pairs >= 2: compartments 2.. contribute fully, compartment 1 through two corners
    assert -tan[2:, 0].sum() == pytest.approx(k[2:].sum() + 0.5 * k[1], rel=1e-12)


@pytest.mark.parametrize("sharing", ["corner", "compartment"])
def test_normal_translation_gives_only_perpendicular_drag(sharing):
    """A straight arm moving sideways feels 1/2 rho c_per (2 r l) u^2 per compartment, opposing the motion."""
    m = straight_model(sharing=sharing)
    u = -0.2
    v = np.tile([0.0, u], 2 * N)
    per, tan = drag_parts(m, m.q0, v)
    assert np.abs(tan).max() < 1e-15
    assert np.abs(per[:, 0]).max() < 1e-15
    r, l = radius_and_length(m)
    k = 0.5 * RHO_W * 1.013 * (2 * r * l) * u**2
    expected = per_pair_expected(k, 1.0 if sharing == "corner" else 0.25)
    assert np.allclose(per[0::2, 1], expected, rtol=1e-12)  # u < 0: drag along +y
    assert np.allclose(per[1::2, 1], expected, rtol=1e-12)


def test_perpendicular_drag_is_about_50_times_tangential():
    """Same speed, same arm: the ratio of total drag is c_per 2 r l / (c_tan 2 pi r l) (Y05: ~50 x c_tan)."""
    m = straight_model()
    per, _ = drag_parts(m, m.q0, np.tile([0.0, 0.3], 2 * N))
    _, tan = drag_parts(m, m.q0, np.tile([0.3, 0.0], 2 * N))
    ratio = np.abs(per[:, 1]).sum() / np.abs(tan[:, 0]).sum()
    assert ratio == pytest.approx(1.013 / (0.0256 * math.pi), rel=1e-12)


@pytest.mark.parametrize("sharing", ["corner", "compartment"])
@pytest.mark.parametrize("model_kind", ["constant", "reynolds"])
def test_drag_power_is_never_positive(sharing, model_kind):
    """F_drag . v <= 0 for random states and velocities: drag only dissipates."""
    m = oc.build_arm_model(small_params(N, drag=oc.DragParameters(model=model_kind, sharing=sharing)))
    f = m.function("forces")
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = m.q0 + 2e-3 * rng.standard_normal(m.n_q)
        v = rng.standard_normal(m.n_q) * rng.uniform(0.01, 1.0)
        fd = as_array(f(q, v, np.zeros(N))[3])
        assert np.all(np.isfinite(fd))
        assert fd @ v < 0.0


@pytest.mark.parametrize("model_kind", ["constant", "reynolds"])
def test_drag_is_differentiable_at_rest(model_kind):
    """d f_drag / d v at v = 0 is finite (no NaN from |u| u or Re^-k) and zero (quadratic drag)."""
    m = oc.build_arm_model(small_params(N, drag=oc.DragParameters(model=model_kind)))
    J = ca.Function("J", [m.q, m.v], [ca.jacobian(m.drag_force, m.v)])
    val = np.asarray(J(m.q0, np.zeros(m.n_q)))
    assert np.all(np.isfinite(val))
    assert np.abs(val).max() < 1e-12
    # and near rest the derivative is small and finite too
    val = np.asarray(J(m.q0, 1e-9 * np.ones(m.n_q)))
    assert np.all(np.isfinite(val))


def test_reynolds_coefficients_follow_jordan_curves():
    """'reynolds': c_per = 1 + 10 Re^-2/3 with Re = 2 r u / nu, c_tan = 0.64 Re^-1/2 with Re = l u / nu."""
    m = straight_model(model="reynolds")
    floor = oc.DragParameters().reynolds_velocity_floor
    r, l = radius_and_length(m)
    u = 0.4
    speed = math.sqrt(u * u + floor * floor)
    # sideways
    per, _ = drag_parts(m, m.q0, np.tile([0.0, u], 2 * N))
    c_per = 1.0 + 10.0 * (2 * r * speed / NU) ** (-2.0 / 3.0)
    k = 0.5 * RHO_W * c_per * (2 * r * l) * u**2
    assert np.allclose(-per[2:, 1], np.repeat(per_pair_expected(k, 1.0)[1:], 2), rtol=1e-12)
    # along the axis
    _, tan = drag_parts(m, m.q0, np.tile([u, 0.0], 2 * N))
    c_tan = 0.64 * (l * speed / NU) ** -0.5
    k = 0.5 * RHO_W * c_tan * (2 * math.pi * r * l) * u**2
    assert np.allclose(-tan[2:, 0], np.repeat(per_pair_expected(k, 1.0)[1:], 2), rtol=1e-12)
    # at Re_per ~ 1e3-1e4 the cylinder curve is close to Y05's measured c_per = 1.013
    assert np.all((c_per > 1.0) & (c_per < 1.2))


def test_sharing_modes_agree_for_rigid_translation_away_from_base():
    """Rigid translation of the curled arm: 'compartment' and 'corner' give the same drag on every mass
    that belongs only to compartments whose four corners move (all but pair 1, next to the clamped base)."""
    corner = oc.build_arm_model(small_params(N, drag=oc.DragParameters(sharing="corner")))
    comp = oc.build_arm_model(small_params(N, drag=oc.DragParameters(sharing="compartment")))
    rng = np.random.default_rng(7)
    for _ in range(3):
        d = rng.standard_normal(2)
        v = np.tile(0.3 * d / np.linalg.norm(d), 2 * N)
        a = as_array(corner.function("forces")(corner.q0, v, np.zeros(N))[3])
        b = as_array(comp.function("forces")(comp.q0, v, np.zeros(N))[3])
        assert np.allclose(a[4:], b[4:], rtol=1e-12, atol=1e-18)
        assert not np.allclose(a[:4], b[:4])  # the base compartment's mean velocity is halved


def test_drag_off_gives_no_force():
    """DragParameters(model='off') removes the drag entirely."""
    m = oc.build_arm_model(small_params(N, drag=oc.DragParameters(model="off")))
    rng = np.random.default_rng(8)
    v = rng.standard_normal(m.n_q)
    assert np.all(as_array(m.function("forces")(m.q0, v, np.zeros(N))[3]) == 0.0)


def test_drag_is_quadratic_in_speed():
    """Doubling all velocities quadruples the constant-coefficient drag."""
    m = oc.build_arm_model(small_params(N))
    rng = np.random.default_rng(9)
    v = 0.2 * rng.standard_normal(m.n_q)
    f1 = as_array(m.function("forces")(m.q0, v, np.zeros(N))[3])
    f2 = as_array(m.function("forces")(m.q0, 2 * v, np.zeros(N))[3])
    assert np.allclose(f2, 4 * f1, rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("radius", ["current", "relaxed"])
def test_drag_radius_follows_the_current_or_the_relaxed_width(radius):
    """A straight arm moving sideways with every compartment widened by 10% (the pairs spread
    apart, the axis unchanged): with radius 'current' the perpendicular drag grows by 10% (P_a =
    2 r l, r half the current width), with 'relaxed' (Y05's constant depth) it does not change."""
    m = straight_model(radius=radius)
    q = m.q0.copy()
    y = q[1::2].reshape(-1, 2)  # y of (ventral, dorsal) of pairs 1..n
    mid = y.mean(axis=1, keepdims=True)
    q[1::2] = (mid + 1.1 * (y - mid)).ravel()
    v = np.tile([0.0, -0.2], 2 * N)
    per_rest, _ = drag_parts(m, m.q0, v)
    per_wide, _ = drag_parts(m, q, v)
    ratio = per_wide[2:, 1].sum() / per_rest[2:, 1].sum()
    assert ratio == pytest.approx(1.1 if radius == "current" else 1.0, rel=1e-12)


# ------------------------------------------------------------ added mass


def _sideways_push(added_mass: str, force: float = 2e-3):
    """A straight relaxed arm at rest, no gravity, pushed across its axis (+y) by a uniform pulse on every free
    mass; returns the model and the accelerations (4n,) at the pulse's start [m/s^2]."""
    n = 6
    params = oc.ArmParameters(
        geometry=oc.GeometryParameters(n_segments=n),
        environment=oc.EnvironmentParameters(gravity=0.0),
        initial_shape=oc.InitialShapeParameters(curl_angle=0.0),
        drag=oc.DragParameters(added_mass=added_mass),
        perturbation=oc.PerturbationParameters(
            kind="pulse", force_y=force, start=0.0, duration=0.1, ramp=0.0, region_start=0.0
        ),
    )
    model = oc.build_arm_model(params)
    activation = oc.PiecewiseConstantActivation([0.0], np.zeros((1, n)))
    ode = oc.build_ode(model, activation)
    x = np.concatenate([model.q0, np.zeros(model.n_q)])
    acc = np.asarray(ode.acceleration(0.0, x, activation.parameter_values(), np.zeros(n))).ravel()
    return model, acc, force / (2 * n)


def test_added_mass_of_a_rigid_sideways_translation():
    """Potential flow: a cylinder pushed sideways carries rho_w pi r^2 of water per unit length. The straight arm
    at rest, pushed uniformly across its axis, accelerates as a rigid sideways translation (the area constraint
    holds without pressure, the relaxed muscles pull nothing): each mass at f / (m + m_a), with m_a a quarter of
    rho_w pi r^2 l of each neighbouring compartment; without added mass at f / m."""
    model, acc, f = _sideways_push("lateral")
    geo = model.geometry
    r = 0.25 * (geo.width[:-1] + geo.width[1:])
    comp = 1022.0 * np.pi * r**2 * geo.segment_length
    pair = np.zeros(geo.n_pairs)
    pair[:-1] += 0.25 * comp
    pair[1:] += 0.25 * comp
    m_a = np.repeat(pair[1:], 2)
    m = model.mass[0::2]
    np.testing.assert_allclose(acc[1::2], f / (m + m_a), rtol=1e-9)
    np.testing.assert_allclose(acc[0::2], 0.0, atol=1e-9 * np.max(np.abs(acc)))
    assert np.sum(m_a) / np.sum(m) == pytest.approx(np.pi / 4 * 1022.0 / 1042.0, rel=0.03)  # 0.77 of the arm
    plain_model, plain, _ = _sideways_push("none")
    np.testing.assert_allclose(plain[1::2], f / plain_model.mass[0::2], rtol=1e-9)


def test_added_mass_acts_across_the_arm_only():
    """No added mass along the axis: M^-1 leaves an axial force at f / m and divides a lateral one by m + m_a."""
    model, _, _ = _sideways_push("lateral")
    fun = ca.Function("minv", [model.q, model.v], [model.inverse_mass(ca.DM.ones(model.n_q))])
    out = np.asarray(fun(model.q0, np.zeros(model.n_q))).ravel()
    m = model.mass[0::2]
    np.testing.assert_allclose(out[0::2], 1.0 / m, rtol=1e-12)  # x: along the straight arm
    np.testing.assert_allclose(out[1::2], 1.0 / (m + model.added_mass), rtol=1e-12)
    assert np.all(model.added_mass > 0)


def test_added_mass_conserves_the_energy_with_the_water_kinetic_energy():
    """T = 1/2 v^T (M + M_a(q)) v with M_a = m_a n n^T turning with the arm: Lagrange's equations conserve
    T + V without dissipation (no drag, no activation, undamped muscles) only if the velocity terms
    dT_a/dq - (dM_a/dt) v are right. Measured at rtol 1e-8: 1.2e-6 of the initial elastic energy, with the
    water's 1/2 m_a (n . v)^2 up to 21% of it; without the velocity terms the balance is off by 14%."""
    params = small_params(6, drag=oc.DragParameters(model="off", added_mass="lateral"), passive_damping=0.0)
    opts = oc.SolverOptions(duration=0.5, output_step=0.01, rtol=1e-8, atol=1e-10)
    sim = oc.Simulator(params, oc.TravellingWave(ac_a=0.0), opts)
    traj = sim.run()
    assert traj.success, traj.message
    model = sim.model
    K, G, E = energies(model, traj)
    own = 0.5 * ca.dot(ca.DM(model.mass) * model.v, model.v)
    water = ca.Function("water", [model.q, model.v], [model.kinetic_energy - own])
    total = K + G + E
    assert np.max(np.abs(total - total[0])) < 2e-5 * E[0]
    assert K.max() > 0.5 * E[0]  # large amounts are exchanged
    X = state_matrix(traj)
    nq = model.n_q
    T_a = as_array(water.map(len(traj.t))(X[:, :nq].T, X[:, nq:].T))
    assert T_a.max() > 0.1 * E[0]  # the water's share is in the balance, not negligible
