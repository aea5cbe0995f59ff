"""The independent NumPy oracle (octo_casadi.baseline) against the CasADi model.

Every quantity is compared at random consistent states (the initial posture perturbed by
~1 mm and ~0.1 m/s, projected with ``formulation.consistent_state``) with random segment
activations, to 1e-9 relative, norm-wise and component-wise with a floor of 1e-6 of the
largest component. For each model option a second check makes sure the comparison is not
vacuous: the oracle with that option switched back to its default must disagree with the
CasADi model by far more than the tolerance.
"""

from __future__ import annotations

import functools
import zlib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import octo_casadi as oc
from octo_casadi.baseline import NumpyArm, segment_activation, wave_activation
from octo_casadi.parameters import (
    ArmParameters,
    DragParameters,
    EnvironmentParameters,
    GeometryParameters,
    LinearMuscleParameters,
    MuscleParameters,
    NonlinearMuscleParameters,
    SolverOptions,
    WaveParameters,
)

RTOL = 1e-9
FLOOR = 1e-6  # component-wise floor, as a fraction of the largest component
N_STATES = 3


def _params(
    n: int = 8,
    muscle: dict | None = None,
    nonlinear: dict | None = None,
    linear: dict | None = None,
    drag: dict | None = None,
    geometry: dict | None = None,
    environment: dict | None = None,
) -> ArmParameters:
    return ArmParameters(
        geometry=GeometryParameters(n_segments=n, **(geometry or {})),
        environment=EnvironmentParameters(**(environment or {})),
        muscle=MuscleParameters(
            nonlinear=NonlinearMuscleParameters(**(nonlinear or {})),
            linear=LinearMuscleParameters(**(linear or {})),
            **(muscle or {}),
        ),
        drag=DragParameters(**(drag or {})),
    )


# case id -> (parameters, the same arm with the option under test at its default or None)
CASES = {
    "nonlinear-n8": (_params(8), None),
    "nonlinear-n3": (_params(3), None),
    "nonlinear-n20": (_params(20), None),
    "no-passive-damping": (_params(8, nonlinear={"passive_damping": 0.0}), _params(8)),
    "fv-smoothing": (_params(8, nonlinear={"force_velocity_smoothing": 0.05}), _params(8)),
    "passive-shape": (
        _params(8, nonlinear={"passive_exponent": 2.5, "passive_slack_length": 0.75, "passive_unit_length": 1.3}),
        _params(8),
    ),
    "active-parabola": (_params(8, nonlinear={"active_curve": "parabola"}), _params(8)),
    "active-gaussian": (_params(8, nonlinear={"active_curve": "gaussian", "active_gaussian_width": 0.35}), _params(8)),
    "passive-exponential": (
        _params(8, nonlinear={"passive_curve": "exponential", "passive_exponential_shape": 3.0}),
        _params(8),
    ),
    "passive-toe-linear": (
        _params(8, nonlinear={"passive_curve": "toe_linear", "passive_toe_fraction": 0.3}),
        _params(8),
    ),
    "passive-scale-gaussian-n3": (
        _params(3, nonlinear={"passive_scale": 0.2, "active_curve": "gaussian"}),
        _params(3, nonlinear={"active_curve": "gaussian"}),
    ),
    "linear-n8": (_params(8, muscle={"model": "linear"}), _params(8)),
    "linear-optimal-n3": (
        _params(3, muscle={"model": "linear"}, linear={"stiffness_length": "optimal"}),
        _params(3, muscle={"model": "linear"}),
    ),
    "linear-n20": (_params(20, muscle={"model": "linear"}), _params(20)),
    "drag-reynolds": (_params(8, drag={"model": "reynolds"}), _params(8)),
    "drag-off": (_params(8, drag={"model": "off"}), _params(8)),
    "drag-corner": (_params(8, drag={"sharing": "corner"}), _params(8)),
    "drag-relaxed-radius": (_params(8, drag={"radius": "relaxed"}), _params(8)),
    "drag-relaxed-radius-corner-reynolds": (
        _params(8, drag={"radius": "relaxed", "sharing": "corner", "model": "reynolds"}),
        _params(8, drag={"sharing": "corner", "model": "reynolds"}),
    ),
    "drag-corner-reynolds-n20": (
        _params(20, drag={"sharing": "corner", "model": "reynolds"}),
        _params(20, drag={"model": "reynolds"}),
    ),
    "shear-viscosity": (_params(8, muscle={"shear_viscosity": 9.0}), _params(8)),
    "shear-viscosity-linear-n3": (
        _params(3, muscle={"model": "linear", "shear_viscosity": 30.0}),
        _params(3, muscle={"model": "linear"}),
    ),
    "ratios": (_params(8, muscle={"longitudinal_to_transverse": 1.7, "dorsal_to_ventral": 0.6}), _params(8)),
    "ratios-linear-n3": (
        _params(3, muscle={"model": "linear", "longitudinal_to_transverse": 0.5, "dorsal_to_ventral": 2.0}),
        _params(3, muscle={"model": "linear"}),
    ),
    "transverse-end-1": (_params(8, geometry={"transverse_end_fraction": 1.0}), _params(8)),
    "rest-initial": (_params(8, geometry={"rest_shape": "initial"}), _params(8)),
    "rest-initial-linear-n3": (
        _params(3, muscle={"model": "linear"}, geometry={"rest_shape": "initial"}),
        _params(3, muscle={"model": "linear"}),
    ),
    "mass-area-target": (_params(8, geometry={"mass_area": "target"}), _params(8)),
    "added-mass": (_params(8, drag={"added_mass": "lateral"}), _params(8)),
    "added-mass-linear-n3": (
        _params(3, muscle={"model": "linear"}, drag={"added_mass": "lateral"}),
        _params(3, muscle={"model": "linear"}),
    ),
    "rest-initial-relaxed-radius": (
        _params(8, geometry={"rest_shape": "initial"}, drag={"radius": "relaxed"}),
        _params(8, drag={"radius": "relaxed"}),
    ),
    "no-gravity": (_params(8, environment={"gravity": 0.0}), _params(8)),
    "everything-n20": (
        _params(
            20,
            muscle={"longitudinal_to_transverse": 1.3, "dorsal_to_ventral": 0.8, "shear_viscosity": 5.0},
            nonlinear={"force_velocity_smoothing": 0.1},
            drag={"model": "reynolds", "sharing": "corner"},
            geometry={"transverse_end_fraction": 0.7},
        ),
        None,
    ),
}


@functools.cache
def _setup(case: str):
    params, _ = CASES[case]
    return oc.build_arm_model(params), NumpyArm(params)


@functools.cache
def _states(case: str):
    """Random consistent states and activations: list of (q, v, a)."""
    model, _ = _setup(case)
    n = model.n_segments
    rng = np.random.default_rng(zlib.crc32(case.encode()))  # a seed per case, whatever the other cases
    states = []
    for _ in range(N_STATES):
        q = model.q0 + 1e-3 * rng.standard_normal(4 * n)
        v = 0.1 * rng.standard_normal(4 * n)
        q, v = oc.consistent_state(model, q, v)
        states.append((q, v, rng.uniform(0.0, 1.0, n)))
    return states


def _casadi_dynamics(model, q, v, a):
    """Pressures and accelerations of the CasADi ODE with the segment activations a imposed."""
    activation = oc.PiecewiseConstantActivation([0.0], a[None, :])
    ode = oc.build_ode(model, activation)
    x = np.concatenate([q, v])
    theta = activation.parameter_values()
    p = np.asarray(ode.pressure(0.0, x, theta, a)).ravel()
    acc = np.asarray(ode.acceleration(0.0, x, theta, a)).ravel()
    return p, acc


def _rel(mine, ref) -> float:
    return float(np.linalg.norm(np.ravel(mine) - np.ravel(ref)) / np.linalg.norm(ref))


def _assert_agree(mine, ref, what: str, rtol: float = RTOL) -> None:
    mine, ref = np.ravel(np.asarray(mine, dtype=float)), np.ravel(np.asarray(ref, dtype=float))
    assert mine.shape == ref.shape, what
    if not np.any(ref):
        assert not np.any(mine), f"{what}: expected zero, got max {np.abs(mine).max():g}"
        return
    rel = _rel(mine, ref)
    assert rel < rtol, f"{what}: norm-wise relative error {rel:.3g}"
    err = np.abs(mine - ref)
    bound = rtol * (np.abs(ref) + FLOOR * np.abs(ref).max())
    worst = int(np.argmax(err / bound))
    assert np.all(err <= bound), (
        f"{what}: component {worst}: {mine[worst]!r} vs {ref[worst]!r} "
        f"(error {err[worst]:.3g}, bound {bound[worst]:.3g})"
    )


@pytest.mark.parametrize("case", list(CASES))
def test_target_areas_agree(case):
    """The oracle's own shoelace areas of the initial posture are the model's target areas.

    (Geometry and posture, q0, masses and base points, are the oracle's inputs, taken from
    octo_casadi.geometry like the model's; tests/test_geometry checks them independently.)
    """
    model, arm = _setup(case)
    _assert_agree(arm.target_area, model.target_area, "target areas")


@pytest.mark.parametrize("case", list(CASES))
def test_forces_and_constraints_agree(case):
    model, arm = _setup(case)
    forces = model.function("forces")
    muscles = model.function("muscles")
    areas = model.function("areas")
    jacobian = model.function("constraint_jacobian")
    gamma = model.function("gamma")
    for q, v, a in _states(case):
        f, fm, fg, fd, fs = (np.asarray(x).ravel() for x in forces(q, v, a))
        _assert_agree(arm.forces(q, v, a), f, "force")
        for mine, ref, what in zip(
            arm.force_components(q, v, a), (fm, fg, fd, fs), ("muscle", "gravity", "drag", "shear"), strict=True
        ):
            _assert_agree(mine, ref, f"{what} force")
        names = ("length", "velocity", "tension", "activation")
        for mine, ref, what in zip(arm.muscles(q, v, a), muscles(q, v, a), names, strict=True):
            _assert_agree(mine, ref, f"muscle {what}")
        _assert_agree(arm.areas(q), areas(q), "areas")
        _assert_agree(arm.jacobian(q), jacobian(q), "constraint Jacobian")
        _assert_agree(arm.gamma(q, v), gamma(q, v), "gamma")


@pytest.mark.parametrize("case", list(CASES))
def test_pressure_and_acceleration_agree(case):
    model, arm = _setup(case)
    for q, v, a in _states(case):
        p, acc = _casadi_dynamics(model, q, v, a)
        _assert_agree(arm.pressure(q, v, a), p, "pressure")
        _assert_agree(arm.acceleration(q, v, a), acc, "acceleration")


@pytest.mark.parametrize("case", [c for c, (_, alt) in CASES.items() if alt is not None])
def test_comparison_is_discriminating(case):
    """The option under test changes the accelerations far beyond the tolerance."""
    model, _ = _setup(case)
    other = NumpyArm(CASES[case][1])
    gaps = []
    for q, v, a in _states(case):
        _, acc = _casadi_dynamics(model, q, v, a)
        gaps.append(_rel(other.acceleration(q, v, a), acc))
    assert max(gaps) > 1e3 * RTOL


def test_states_are_consistent_and_exercise_the_muscle_curves():
    model, arm = _setup("fv-smoothing")
    vstar = []
    for q, v, a in _states("fv-smoothing"):
        np.testing.assert_allclose(arm.areas(q), arm.target_area, rtol=1e-10)
        assert np.abs(arm.jacobian(q) @ v).max() < 1e-10 * np.abs(arm.jacobian(q)).max() * np.abs(v).max()
        _, rate, _, _ = arm.muscles(q, v, a)
        vstar.append(rate / (model.params.muscle.nonlinear.max_shortening_velocity * arm.optimal_length))
    # the random velocities come near both corners of the force-velocity curve (v/vmax = -1 and 0.8)
    vstar = np.concatenate(vstar)
    assert np.abs(vstar + 1.0).min() < 0.2 and np.abs(vstar - 0.8).min() < 0.2


WAVES = [
    WaveParameters(),
    WaveParameters(ac_a=0.9, ac_t=0.6, beta=1.7, i0=2.5),
    WaveParameters(profile="bell", ac_a=0.4, ac_t=0.8),
    WaveParameters(termination_position=0.6, termination_length=0.3),
    WaveParameters(profile="bell", termination_position=0.95, beta=0.5, i0=0.0),
]


@pytest.mark.parametrize("n", [3, 8, 20])
@pytest.mark.parametrize("wave", WAVES, ids=lambda w: f"{w.profile}-{w.termination_position}-{w.ac_t}")
def test_wave_activation_agrees(n, wave):
    model, _ = _setup({3: "nonlinear-n3", 8: "nonlinear-n8", 20: "nonlinear-n20"}[n])
    activation = oc.TravellingWave(wave)
    ode = oc.build_ode(model, activation)
    theta = activation.parameter_values()
    times = np.linspace(-0.1, 1.5 * wave.ac_t, 37)
    mine = wave_activation(times, n, wave)
    assert mine.shape == (times.size, n)
    for t, row in zip(times, mine, strict=True):
        ref = np.asarray(ode.segment_activation(t, theta, [])).ravel()
        np.testing.assert_allclose(row, ref, rtol=1e-13, atol=1e-15)


def test_segment_activation_properties():
    a = segment_activation(np.array([0.0, 2.0]), 10, ac_a=0.5, termination_position=0.55, termination_length=0.2)
    assert a.shape == (2, 10)
    np.testing.assert_allclose(a[1, :3], 0.25 * (1.0 + np.tanh(20.0 - np.arange(1, 4) + 1.0)), rtol=1e-15)
    assert np.all(a[:, 5:] == 0.0)  # segment centres at and beyond the termination position 0.55
    with pytest.raises(ValueError, match="profile"):
        segment_activation(0.0, 4, profile="square")


def test_rhs_counts_and_matches_acceleration():
    _, arm = _setup("nonlinear-n8")
    q, v, _ = _states("nonlinear-n8")[0]
    arm.n_rhs = 0
    xdot = arm.rhs(0.37, np.concatenate([q, v]))
    assert arm.n_rhs == 1
    np.testing.assert_array_equal(xdot[: arm.n_q], v)
    np.testing.assert_allclose(xdot[arm.n_q :], arm.acceleration(q, v, arm.activation(0.37)), rtol=1e-15)


def test_integration_agrees_with_simulate():
    """solve_ivp of the oracle's rhs against octo_casadi.simulate: 6 segments, 0.2 s of the standard reach."""
    params = _params(6)
    duration, step = 0.2, 0.02
    traj = oc.simulate(
        params,
        oc.TravellingWave(),
        SolverOptions(duration=duration, output_step=step, rtol=1e-9, atol=1e-11),
        raise_on_failure=True,
    )
    arm = NumpyArm(params)
    sol = solve_ivp(arm.rhs, (0.0, duration), arm.initial_state(), method="LSODA", rtol=1e-8, atol=1e-10, t_eval=traj.t)
    assert sol.success, sol.message
    mine = sol.y[: arm.n_q].T.reshape(traj.t.size, -1, 2)  # (time, points 2..2n+1, xy)
    ref = traj.points[:, 2:, :]
    err = np.abs(mine - ref).max() / params.geometry.length
    assert err < 1e-6, f"largest position difference {err:.3g} of the arm length"
    # the arm really moved
    assert np.abs(ref[-1] - ref[0]).max() > 1e-3
