"""The integrator's state order: a permutation that only the integrator sees, and what it buys."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.codegen import compile_function, dynamics_function
from octo_casadi.integration.ordering import (
    factor_fill,
    nested_dissection,
    ordered_integrator,
    reorder,
    reorder_function,
    state_order,
)
from tests.problems import ARM_LENGTH, max_dist, small_params


def test_nested_dissection_orders_each_half_before_its_separator():
    assert nested_dissection(0) == [] and nested_dissection(1) == [0]
    assert nested_dissection(3) == [0, 2, 1]
    assert nested_dissection(7) == [0, 2, 1, 4, 6, 5, 3]
    for n in (2, 5, 20, 33):
        order = nested_dissection(n)
        assert sorted(order) == list(range(n))
        # the last node separates the chain: everything before it lies wholly on one side or the other
        sep = order[-1]
        left, right = order[:sep], order[sep:-1]
        assert all(i < sep for i in left) and all(i > sep for i in right)
    with pytest.raises(ValueError, match="n = -1"):
        nested_dissection(-1)


@pytest.mark.parametrize("n", [1, 4, 20])
def test_state_order_moves_whole_pairs_and_keeps_positions_before_velocities(n):
    order = state_order("nested_dissection", n)
    n_q = 4 * n
    assert sorted(order) == list(range(2 * n_q))
    assert np.array_equal(order[n_q:], order[:n_q] + n_q)  # velocities in the same order as positions
    pairs = order[:n_q].reshape(n, 4)
    assert np.array_equal(pairs, pairs[:, :1] + np.arange(4))  # each pair's four coordinates stay together
    assert list(pairs[:, 0] // 4) == nested_dissection(n)
    assert np.array_equal(state_order("model", n), np.arange(2 * n_q))
    with pytest.raises(ValueError, match="state_order = 'tip_first'"):
        state_order("tip_first", n)


def test_solver_options_refuse_an_unknown_state_order():
    with pytest.raises(oc.ParameterError, match="state_order"):
        oc.SolverOptions(state_order="reverse")


def test_nested_dissection_makes_the_newton_matrix_factors_sparser():
    """The reason for the default (docs/performance.md): fewer nonzeros in the sparse LU's factors,
    and more so the finer the arm (measured 15% fewer at 20 segments, 30% at 40)."""
    saving = {}
    for n in (10, 20, 40):
        dae = oc.build_dae(oc.build_arm_model(small_params(n)), oc.TravellingWave()).dae
        model = factor_fill(dae, state_order("model", n))
        nested = factor_fill(dae, state_order("nested_dissection", n))
        assert model >= dae["x"].numel() + dae["z"].numel()  # at least the matrix's own diagonal block
        saving[n] = 1.0 - nested / model
    assert saving[20] > 0.10 and saving[40] > 0.25
    assert saving[10] < saving[20] < saving[40]


def test_reordered_equations_are_the_same_equations():
    formulation = oc.build_dae(oc.build_arm_model(small_params(4)), oc.TravellingWave())
    dae = formulation.dae
    order = state_order("nested_dissection", 4)
    solver_dae = reorder(dae, order)
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.1, 0.1, dae["x"].numel())
    z, theta = rng.uniform(0, 100, dae["z"].numel()), np.array([0.625, 1.0])
    args = [0.3, x, z, theta, ca.DM(0, 1)]
    f = dynamics_function(dae, "f")
    g = dynamics_function(solver_dae, "g")
    ode, alg = (np.asarray(v).ravel() for v in f(*args)[:2])
    args[1] = x[order]
    ode_s, alg_s = (np.asarray(v).ravel() for v in g(*args)[:2])
    assert np.array_equal(ode_s, ode[order]) and np.array_equal(alg_s, alg)
    # the same through reorder_function, from SX and from compiled C (wrapped in MX)
    for fn in (f, compile_function(f).function):
        h = reorder_function(fn, order)
        ode_h, alg_h = (np.asarray(v).ravel() for v in h(*args)[:2])
        assert np.allclose(ode_h, ode[order], rtol=1e-13, atol=1e-10) and np.allclose(alg_h, alg, rtol=1e-13)
    assert reorder(dae, np.arange(dae["x"].numel())) is dae
    with pytest.raises(ValueError, match="not a permutation"):
        reorder(dae, np.zeros(dae["x"].numel(), dtype=int))


@pytest.mark.parametrize("solver", ["idas", "cvodes"])
def test_both_state_orders_integrate_the_same_trajectory(solver):
    """Only roundoff differs: at a tight tolerance the two orders agree to the integration error."""
    params = small_params(6)
    runs = {}
    for kind in ("model", "nested_dissection"):
        opts = oc.SolverOptions(solver=solver, duration=0.6, output_step=0.02, rtol=1e-10, atol=1e-12, state_order=kind)
        runs[kind] = oc.simulate(params, oc.TravellingWave(ac_t=0.4), opts)
        assert runs[kind].success
    assert max_dist(runs["model"].points, runs["model"].points[0]) > 0.05 * ARM_LENGTH  # it moves
    assert max_dist(runs["model"].points, runs["nested_dissection"].points) < 1e-8 * ARM_LENGTH


def test_ordered_integrator_is_called_and_differentiated_in_the_models_order():
    opts = oc.SolverOptions(duration=0.2, output_step=0.05, rtol=1e-10, atol=1e-12)
    sim = oc.Simulator(small_params(4), oc.TravellingWave(ac_t=0.3), opts)
    assert not np.array_equal(sim.state_order, np.arange(sim.state_order.size))
    x0 = sim.initial_state()
    theta = np.array([0.625, 0.3])
    z0 = sim.engine.pressure_at(0.0, x0, theta, np.zeros((0, 1)), 0)
    numeric = sim.integrator(x0=x0, z0=z0, p=theta)["xf"]
    symbolic = np.asarray(sim.integrator.function()(x0=x0, z0=z0, p=theta)["xf"])
    assert np.allclose(numeric, symbolic, rtol=1e-12, atol=1e-14)
    assert sim.integrator.stats()["nsteps"] > 0
    # the same states as an integrator built in the model's order (to the tolerance)
    plain = ordered_integrator(
        "plain", "idas", sim.formulation.dae, 0.0, sim.grid[1:], sim.integrator_options, np.arange(x0.size)
    )
    assert plain.function().name_out() == sim.integrator.function().name_out() == ["xf", "zf"]
    n_q = x0.size // 2
    difference = np.abs(plain(x0=x0, z0=z0, p=theta)["xf"] - numeric)
    # m and m/s (velocities reach 2 m/s); measured 1.0e-11 and 1.1e-8
    assert difference[:n_q].max() < 1e-10 and difference[n_q:].max() < 1e-7
    # derivatives through the wrapper: d xf(T) / d ac_a against a central difference (the options of
    # the optimal-control module's sensitivities: CasADi's forward sensitivities take no abstolv)
    from octo_casadi.optimal_control import sensitivity_options

    opts = sensitivity_options(sim.options, sim.formulation, "forward")
    ordered = ordered_integrator("d", "idas", sim.dynamics, 0.0, sim.grid[1:], opts, sim.state_order)
    f = ordered.function()
    p = ca.MX.sym("p", 2)
    xf = f(x0=x0, z0=z0, p=p)["xf"][:, -1]
    jac = ca.Function("dxf_dp", [p], [ca.jacobian(xf, p)[:, 0]])
    exact = np.asarray(jac(theta)).ravel()
    h = 1e-4
    up = ordered(x0=x0, z0=z0, p=theta + [h, 0])["xf"][:, -1]
    down = ordered(x0=x0, z0=z0, p=theta - [h, 0])["xf"][:, -1]
    assert np.allclose(exact, (up - down) / (2 * h), rtol=1e-4, atol=1e-5 * np.abs(exact).max())


def test_forward_sensitivities_agree_in_both_orders():
    from octo_casadi.optimal_control import ForwardReach

    model = oc.build_arm_model(small_params(4))
    formulation = oc.build_dae(model, oc.TravellingWave())
    x0 = oc.Simulator(model=model).initial_state()
    theta = [0.625, 0.3]
    results = {}
    for kind in ("model", "nested_dissection"):
        opts = oc.SolverOptions(rtol=1e-9, atol=1e-11, state_order=kind)
        results[kind] = ForwardReach(formulation, x0, 0.3, opts, [0, 1], "vm")(theta)
    (s_m, g_m), (s_n, g_n) = results["model"], results["nested_dissection"]
    assert abs(s_m - s_n) < 1e-8
    assert np.allclose(g_m, g_n, rtol=1e-5, atol=1e-7)


def test_auto_linear_solver_follows_the_state_order():
    """The sparse LU in nested-dissection order at every resolution; in the model's order, whose LU
    factors fill in, the sparse QR from QR_FROM_SEGMENTS on (docs/performance.md, instructions per step)."""
    from octo_casadi.integration.options import QR_FROM_SEGMENTS, resolved_linear_solver

    nested, model = oc.SolverOptions(), oc.SolverOptions(state_order="model")
    assert {resolved_linear_solver(nested, n) for n in (4, 20, QR_FROM_SEGMENTS, 200)} == {"csparse"}
    assert resolved_linear_solver(model, QR_FROM_SEGMENTS - 1) == "csparse"
    assert resolved_linear_solver(model, QR_FROM_SEGMENTS) == "qr"
    assert resolved_linear_solver(nested.replace(linear_solver="qr"), 4) == "qr"
