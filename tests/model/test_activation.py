"""Activation commands: the travelling wave of Y05 Eqs. 12-13, piecewise-constant and expression commands."""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.model.activation import minimum_jerk_position, termination_envelope
from tests.problems import as_array, max_dist, small_params


def evaluate(act: oc.Activation, t: float, n: int, theta=None) -> np.ndarray:
    """Segment activations of a command at time t [s] for an arm of n segments."""
    ts = ca.SX.sym("t")
    th = ca.SX.sym("theta", act.n_parameters)
    u = ca.SX.sym("u", act.n_controls)
    f = ca.Function("a", [ts, th, u], [act.expression(ts, th, u, n)])
    theta = act.parameter_values() if theta is None else theta
    return as_array(f(t, theta, np.zeros(act.n_controls)))


def y05_eq13(t: float, n: int, ac_a: float, ac_t: float, beta: float, i0: float) -> np.ndarray:
    """a(t, i) = ac_a / 2 [1 + tanh(beta (t / tau - i + i0))], tau = ac_t / n, i = 1..n (Y05 Eq. 13)."""
    i = np.arange(1, n + 1)
    tau = ac_t / n
    return 0.5 * ac_a * (1.0 + np.tanh(beta * (t / tau - i + i0)))


@pytest.mark.parametrize("n", [5, 20])
@pytest.mark.parametrize("t", [0.0, 0.13, 0.5, 0.97, 1.4])
def test_travelling_wave_is_eq13(n, t):
    """TravellingWave values equal Y05 Eq. 13 evaluated in NumPy."""
    wave = oc.TravellingWave(ac_a=0.7, ac_t=0.8, beta=1.3, i0=0.5)
    assert np.allclose(evaluate(wave, t, n), y05_eq13(t, n, 0.7, 0.8, 1.3, 0.5), rtol=1e-13, atol=1e-16)


def test_travelling_wave_theta_overrides_amplitude_and_time():
    """theta = (ac_a, ac_t) is what the expression uses (the integrator parameter)."""
    wave = oc.TravellingWave()
    assert np.allclose(evaluate(wave, 0.3, 8, theta=[0.2, 2.0]), y05_eq13(0.3, 8, 0.2, 2.0, 1.0, 1.0), rtol=1e-13)


def test_travelling_wave_front_and_limits():
    """The activation rises along the wave: proximal segments first, amplitude bounded by ac_a."""
    wave = oc.TravellingWave()
    n = 20
    a = evaluate(wave, 0.5, n)
    assert np.all(np.diff(a) < 0)  # activated proximally, relaxed distally
    assert np.all((a > 0) & (a < 0.625))
    # segment i is half-activated when t / tau = i - i0
    tau = 1.0 / n
    a10 = evaluate(wave, (10 - 1.0) * tau, n)[9]
    assert a10 == pytest.approx(0.625 / 2, rel=1e-12)
    late = evaluate(wave, 3.0, n)
    assert np.allclose(late, 0.625, rtol=1e-12)


def test_bell_profile_uses_minimum_jerk_position():
    """Bell profile: front at n (10 u^3 - 15 u^4 + 6 u^5), u = t / ac_t clamped to [0, 1] (Y05 footnote 7)."""
    n, ac_t, beta, i0 = 10, 1.2, 1.0, 1.0
    wave = oc.TravellingWave(profile="bell", ac_t=ac_t)
    i = np.arange(1, n + 1)
    for t in (0.0, 0.2, 0.6, 1.1, 1.5):
        u = min(t / ac_t, 1.0)
        xi = n * (10 * u**3 - 15 * u**4 + 6 * u**5)
        expected = 0.5 * 0.625 * (1 + np.tanh(beta * (xi - i + i0)))
        assert np.allclose(evaluate(wave, t, n), expected, rtol=1e-13, atol=1e-16)
    # same travel time as the constant profile, same front position at half time
    const = oc.TravellingWave(ac_t=ac_t)
    assert np.allclose(evaluate(wave, ac_t / 2, n), evaluate(const, ac_t / 2, n), rtol=1e-12)


def test_minimum_jerk_position_endpoints_and_smoothness():
    """s(0) = 0, s(1) = 1, s(1/2) = 1/2; velocity 30 u^2 (1 - u)^2 vanishes at both ends."""
    assert minimum_jerk_position(0.0) == 0.0
    assert minimum_jerk_position(1.0) == pytest.approx(1.0, abs=1e-15)
    assert minimum_jerk_position(0.5) == pytest.approx(0.5, abs=1e-15)
    u = np.linspace(0.05, 0.95, 19)
    h = 1e-6
    vel = (minimum_jerk_position(u + h) - minimum_jerk_position(u - h)) / (2 * h)
    assert np.allclose(vel, 30 * u**2 * (1 - u) ** 2, rtol=1e-7)


def test_termination_envelope():
    """Terminated wave: 1 up to (position - length), linear to 0 at position, 0 beyond (at segment centres)."""
    n = 10
    w = oc.WaveParameters(termination_position=0.7, termination_length=0.4)
    env = termination_envelope(n, w)
    centre = (np.arange(n) + 0.5) / n
    expected = np.where(centre <= 0.3, 1.0, np.where(centre >= 0.7, 0.0, (0.7 - centre) / 0.4))
    assert np.allclose(env, expected, atol=1e-15)
    assert np.all(termination_envelope(n, oc.WaveParameters()) == 1.0)
    wave = oc.TravellingWave(w)
    a = evaluate(wave, 3.0, n)
    assert np.allclose(a, 0.625 * expected, rtol=1e-12, atol=1e-16)


# ------------------------------------------------------------ piecewise constant


def test_piecewise_constant_control_values():
    """Values hold from their start time to the next one; the first also before it."""
    act = oc.PiecewiseConstantActivation([0.1, 0.3], [[0.2, 0.4], [0.9, 0.0]])
    starts = np.array([0.0, 0.1, 0.2, 0.3 - 1e-9, 0.3, 0.5])
    u = act.control_values(starts, 2)
    assert np.allclose(u[0], [0.2, 0.2, 0.2, 0.2, 0.9, 0.9])
    assert np.allclose(u[1], [0.4, 0.4, 0.4, 0.4, 0.0, 0.0])
    assert np.array_equal(act.switch_times(), [0.1, 0.3])


def test_piecewise_constant_validation():
    """Bad shapes, non-increasing times and values outside [0, 1] are rejected."""
    with pytest.raises(oc.ParameterError, match="one per"):
        oc.PiecewiseConstantActivation([0.0, 1.0], [[0.1, 0.2]])
    with pytest.raises(oc.ParameterError, match="increasing"):
        oc.PiecewiseConstantActivation([0.5, 0.5], [[0.1], [0.2]])
    with pytest.raises(oc.ParameterError, match=r"\[0, 1\]"):
        oc.PiecewiseConstantActivation([0.0], [[1.5]])
    with pytest.raises(oc.ParameterError, match="per segment"):
        oc.Simulator(small_params(4), oc.PiecewiseConstantActivation([0.0], [[0.1] * 3]))


@pytest.fixture(scope="module")
def piecewise_runs() -> dict[str, oc.Trajectory]:
    """A 4-segment curled arm under a piecewise-constant command switching at 0.125 s (off the output grid)."""
    params = small_params(4)
    values = [[0.0, 0.0, 0.0, 0.0], [0.6, 0.4, 0.2, 0.1]]
    runs = {}
    for name, switch, step in (("coarse", 0.125, 0.05), ("fine", 0.125, 0.025), ("late", 0.15, 0.05)):
        act = oc.PiecewiseConstantActivation([0.0, switch], values)
        runs[name] = oc.simulate(params, act, oc.SolverOptions(duration=0.4, output_step=step, rtol=1e-8, atol=1e-10))
    return runs


def test_piecewise_constant_values_in_trajectory(piecewise_runs):
    """trajectory.activation holds each piece's values on its own interval."""
    tr = piecewise_runs["coarse"]
    assert tr.success
    before = tr.t < 0.125
    assert np.all(tr.activation[before] == 0.0)
    assert np.allclose(tr.activation[~before], [0.6, 0.4, 0.2, 0.1])


def test_piecewise_constant_switch_time_is_honoured(piecewise_runs):
    """A switch between output times is applied at the switch, not at the next output time."""
    coarse, fine, late = piecewise_runs["coarse"], piecewise_runs["fine"], piecewise_runs["late"]
    common = fine.points[::2]
    assert np.allclose(fine.t[::2], coarse.t)
    agree = max_dist(coarse.points, common)
    differ = max_dist(late.points, coarse.points)
    assert agree < 1e-6
    assert differ > 1e-3  # switching 25 ms later is clearly visible (~65 mm here)
    # before the switch the arm does not know about it
    k = np.searchsorted(coarse.t, 0.1)
    assert max_dist(coarse.points[: k + 1], late.points[: k + 1]) < 1e-9


# ------------------------------------------------------------ expressions


def test_expression_activation_from_callable():
    """A Python callable of t is traced into a Function; values and size check."""
    act = oc.ExpressionActivation(lambda t: ca.vertcat(0.5 * ca.sin(t) ** 2, t / (1 + t), 0.1))
    for t in (0.0, 0.4, 2.0):
        assert np.allclose(evaluate(act, t, 3), [0.5 * math.sin(t) ** 2, t / (1 + t), 0.1], rtol=1e-14)
    act.check(3)
    with pytest.raises(oc.ParameterError, match="returns 3"):
        act.check(4)
    with pytest.raises(oc.ParameterError, match="one scalar input"):
        x = ca.SX.sym("x", 2)
        oc.ExpressionActivation(ca.Function("f", [x], [x]))


def test_expression_reproducing_eq13_gives_the_wave_trajectory():
    """An ExpressionActivation written from Eq. 13 drives the arm exactly like TravellingWave."""
    n = 4
    i = ca.DM(np.arange(1, n + 1))
    expr = oc.ExpressionActivation(lambda t: 0.5 * 0.625 * (1 + ca.tanh(t / (1.0 / n) - i + 1.0)))
    opts = oc.SolverOptions(duration=0.3, output_step=0.05)
    a = oc.simulate(small_params(n), expr, opts)
    b = oc.simulate(small_params(n), oc.TravellingWave(), opts)
    assert np.allclose(a.activation, b.activation, rtol=1e-12, atol=1e-15)
    assert max_dist(a.points, b.points) < 1e-9


@pytest.mark.parametrize(
    "act",
    [
        oc.TravellingWave(profile="bell", ac_a=0.4, termination_position=0.8, beta=2.0),
        oc.PiecewiseConstantActivation([0.0, 0.2], [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]]),
        oc.ExpressionActivation(lambda t: ca.vertcat(ca.exp(-t), 0.2 * t, ca.cos(t) ** 2)),
    ],
    ids=["wave", "piecewise", "expression"],
)
def test_metadata_round_trip_reproduces_values(act):
    """activation_from_metadata(act.metadata()) after a JSON round trip gives the same activations."""
    data = json.loads(json.dumps(act.metadata()))
    back = oc.activation_from_metadata(data)
    assert type(back) is type(act)
    n = 3
    starts = np.array([0.0, 0.1, 0.25])
    assert np.array_equal(back.control_values(starts, n), act.control_values(starts, n))
    for k, t in enumerate(starts):
        theta = act.parameter_values()
        u = act.control_values(starts, n)[:, k] if act.n_controls else np.zeros(0)
        ts = ca.SX.sym("t")
        th = ca.SX.sym("th", act.n_parameters)
        us = ca.SX.sym("u", act.n_controls)
        f1 = ca.Function("f1", [ts, th, us], [act.expression(ts, th, us, n)])
        f2 = ca.Function("f2", [ts, th, us], [back.expression(ts, th, us, n)])
        assert np.array_equal(as_array(f1(t, theta, u)), as_array(f2(t, theta, u)))


def test_unknown_activation_kind_is_rejected():
    """activation_from_metadata names the allowed kinds."""
    with pytest.raises(oc.ParameterError, match="travelling_wave"):
        oc.activation_from_metadata({"kind": "sawtooth"})


def test_expression_values_outside_0_1_are_refused_and_lists_are_accepted() -> None:
    """Activations of an expression are checked on the integration grid (muscles cannot push)."""
    arm = small_params(4)
    opts = oc.SolverOptions(duration=0.1, backend="vm")
    ramp = oc.simulate(arm, oc.ExpressionActivation(lambda t: [0.5 * t] * 4), opts)  # a plain list of 4
    assert ramp.success and ramp.activation.max() == pytest.approx(0.05)
    for f, value in ((lambda t: [0.2 + 0 * t, 0.2, 0.2, 2.0 * (t > 0.05)], "2"), (lambda t: [0.1 - 2 * t] * 4, "-")):
        with pytest.raises(oc.ParameterError, match=f"is {value}.*out of range"):
            oc.Simulator(arm, oc.ExpressionActivation(f), opts)
    with pytest.raises(oc.ParameterError, match="ExpressionActivation.function = 3"):
        oc.ExpressionActivation(3)
