"""Physics acceptance tests of the simulated arm: constraints, solver agreement, statics, symmetry, energy.

The standard reach (20 segments, 1.5 s) is integrated once per solver and tolerance and shared
through :func:`problems.standard_reach`; everything else runs on small arms.
"""

from __future__ import annotations

import contextlib
import copy
import itertools
import math
import os
import signal
import threading

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.parameters import ADDED_LATER
from tests.problems import (
    ARM_LENGTH,
    F_A_AT_RELAXED,
    as_array,
    energies,
    max_dist,
    mirror_y,
    small_params,
    small_reach,
    standard_reach,
    state_matrix,
    straight_relaxed,
)

SOLVERS = ["idas", "cvodes"]


# ------------------------------------------------------------------ constant areas


@pytest.mark.parametrize("solver", SOLVERS)
def test_standard_reach_keeps_compartment_areas(solver):
    """Over the whole standard reach every compartment keeps its area: to 1e-5 with IDAS (measured
    4.0e-6 in the virtual machine, 2.8e-6 compiled), to 1e-6 with CVODES (measured 1.6e-7)."""
    tr = standard_reach(solver)
    assert tr.success, tr.message
    assert tr.t[-1] == pytest.approx(1.5)
    assert tr.n_segments == 20
    assert tr.area_drift() < {"idas": 1e-5, "cvodes": 1e-6}[solver]
    # area_drift is measured against t = 0, which is the model's target area
    model = oc.build_arm_model(oc.ArmParameters())
    assert np.allclose(tr.areas()[0], model.target_area, rtol=1e-14)


@pytest.mark.parametrize("solver", SOLVERS)
def test_area_drift_falls_as_tolerances_tighten(solver):
    """rtol 1e-8 / atol 1e-10 keeps the areas 100 times better than the default: to 1e-7 with IDAS
    (measured 3.7e-8), to 1e-8 with CVODES (measured 1.7e-9)."""
    loose = standard_reach(solver).area_drift()
    tight = standard_reach(solver, 1e-8, 1e-10).area_drift()
    assert tight < {"idas": 1e-7, "cvodes": 1e-8}[solver]
    assert tight < loose / 30  # measured 119 and 94 times


def test_idas_and_cvodes_agree_on_standard_reach():
    """The DAE (IDAS) and the eliminated ODE (CVODES) give the same reach to 2e-5 L (measured 3.9e-6 L)."""
    a, b = standard_reach("idas"), standard_reach("cvodes")
    assert np.array_equal(a.t, b.t)
    assert max_dist(a.points, b.points) < 2e-5 * ARM_LENGTH
    # the trajectories' pressures (both from the eliminated formula at their own states; measured 2.8e-6)
    scale = np.abs(a.pressure).max()
    assert np.max(np.abs(a.pressure - b.pressure)) < 1e-4 * scale


def test_idas_pressure_states_are_the_lagrange_multipliers():
    """IDAS's algebraic states, integrated as unknowns of the DAE, equal the multipliers that the
    eliminated formula gives at the same states (the trajectory's pressures)."""
    sim = oc.Simulator(small_params(6), oc.TravellingWave(ac_t=0.4), oc.SolverOptions(duration=0.5, backend="vm"))
    x0 = sim.initial_state()
    theta = sim.activation.parameter_values()
    out = sim.integrator(x0=x0, z0=sim.engine.pressure_at(0.0, x0, theta, np.zeros((0, 1)), 0), p=theta)
    traj = sim.run()
    z = np.asarray(out["zf"])[:, sim.output_index[1:] - 1].T  # at the output times after t = 0
    scale = np.abs(traj.pressure).max()
    # measured 1.0e-6 (rtol 1e-6; the pressures are outside IDAS's error test); one frame off: 0.18
    assert np.max(np.abs(z - traj.pressure[1:])) < 1e-5 * scale


def test_standard_reach_extends_the_arm():
    """The standard wave unrolls the curled arm into a straight one (Y05 Fig. 7)."""
    tr = standard_reach("idas")
    s = oc.straightness(tr)
    assert s[0] < 0.7  # curled by half a turn (measured 0.63)
    t_ext = oc.extension_time(tr)
    assert t_ext is not None and 0.5 < t_ext < 1.5
    assert s[-1] > 0.99
    tip = tr.centreline[:, -1]
    assert tip[0, 0] < 0 and tip[-1, 0] > 0.95 * oc.centreline_length(tr)[-1]  # from behind to ahead
    # the activation reached ac_a everywhere by the end
    assert np.allclose(tr.activation[-1], 0.625, rtol=1e-3)


# ------------------------------------------------------------------ convergence


def test_convergence_under_refinement():
    """Errors against a tight reference fall as rtol tightens; IDAS and CVODES references agree."""
    ref = small_reach("idas", 1e-9, 1e-11)
    ref_cv = small_reach("cvodes", 1e-9, 1e-11)
    assert max_dist(ref.points, ref_cv.points) < 1e-8 * ARM_LENGTH  # measured ~7e-10 L
    errors = {}
    for solver in SOLVERS:
        for rtol in (1e-5, 1e-6, 1e-7):
            errors[solver, rtol] = max_dist(small_reach(solver, rtol, rtol * 1e-2).points, ref.points)
    for solver in SOLVERS:
        assert errors[solver, 1e-5] < 1e-4 * ARM_LENGTH
        assert errors[solver, 1e-7] < errors[solver, 1e-6] < errors[solver, 1e-5]
        # Over two decades the error falls 26-156 times (measured; within one decade it fell only
        # 1.9-16 times, as the step sequence, and with it the roundoff, changed with the state order).
        assert errors[solver, 1e-7] < errors[solver, 1e-5] / 10
        # velocities are held to atol / SolverOptions.velocity_time_scale: IDAS measured 0.7-1.2e-6 L
        assert errors[solver, 1e-6] < 3e-6 * ARM_LENGTH


def test_standard_reach_converges_to_a_tight_reference():
    """Standard reach: both solvers approach the same rtol 1e-9 solution as the tolerance tightens."""
    ref = standard_reach("idas", 1e-9, 1e-11)
    ref_cv = standard_reach("cvodes", 1e-9, 1e-11)
    assert max_dist(ref.points, ref_cv.points) < 5e-8 * ARM_LENGTH  # measured ~5e-9 L
    for solver in SOLVERS:
        default = max_dist(standard_reach(solver).points, ref.points)
        tight = max_dist(standard_reach(solver, 1e-8, 1e-10).points, ref.points)
        assert default < 1e-5 * ARM_LENGTH  # measured 5e-7 L (IDAS), 2e-6 L (CVODES)
        assert tight < default / 5  # measured factors 44 and 30


# ------------------------------------------------------------------ statics


def test_straight_relaxed_nonlinear_arm_stays_at_rest():
    """20-segment straight relaxed (tapered) arm, no gravity, no activation: every muscle sits at its relaxed
    length, where F_p vanishes, so there is no force at all and the arm stays exactly where it is."""
    params = straight_relaxed(20)
    tr = oc.simulate(params, oc.TravellingWave(ac_a=0.0), oc.SolverOptions(duration=0.5, output_step=0.05))
    assert tr.success
    assert max_dist(tr.points, tr.points[0]) < 1e-12
    assert np.abs(tr.pressure).max() < 1e-9  # nothing to balance


def test_straight_relaxed_cylinder_is_an_exact_equilibrium():
    """Without taper the relaxed straight arm is exactly force free: motion stays at rounding level."""
    params = straight_relaxed(6, cylinder=True)
    tr = oc.simulate(params, oc.TravellingWave(ac_a=0.0), oc.SolverOptions(duration=1.0, output_step=0.1))
    assert max_dist(tr.points, tr.points[0]) < 1e-12


@pytest.mark.parametrize("n", [6, 20])
def test_edge_muscles_rest_at_the_slanted_edge_length(n):
    """In a tapered straight arm the edge muscles run along slanted sides of length sqrt(l^2 + (dw/2)^2).

    Their relaxed length is that edge, (sqrt(1 + ((w_base - w_tip) / 2L)^2) - 1) = 4.25e-4 longer than L / n
    whatever n, so in the straight relaxed posture every muscle is exactly at its relaxed length.
    """
    params = straight_relaxed(n)
    model = oc.build_arm_model(params)
    length = as_array(model.function("muscles")(model.q0, np.zeros(model.n_q), np.zeros(n))[0])
    l_r = ARM_LENGTH / n
    dw = np.diff(model.geometry.width)
    expected = np.sqrt(l_r**2 + (0.5 * dw) ** 2)
    assert np.allclose(length[model.layout.dorsal], expected, rtol=1e-13)
    assert np.allclose(model.geometry.longitudinal_length, expected, rtol=1e-13)
    assert np.allclose(length[model.layout.longitudinal] / l_r - 1, math.sqrt(1 + (0.014 / 0.48) ** 2) - 1, rtol=1e-6)
    tension = as_array(model.function("muscles")(model.q0, np.zeros(model.n_q), np.zeros(n))[2])
    assert np.abs(tension).max() < 1e-30  # (rounding)^3 of F_p at its slack point
    tr = oc.simulate(params, oc.TravellingWave(ac_a=0.0), oc.SolverOptions(duration=1.0, output_step=0.1))
    assert max_dist(tr.points, tr.points[0]) < 1e-12


def test_linear_cylinder_rests_with_uniform_pressure():
    """Linear model, untapered straight arm: passive tension at the relaxed length (l - 0.4 l0 = l_r / 2)
    is balanced exactly by a pressure p = T_passive d / 2 in every compartment."""
    params = straight_relaxed(6, cylinder=True, muscle_model="linear")
    tr = oc.simulate(params, oc.TravellingWave(ac_a=0.0), oc.SolverOptions(duration=1.0, output_step=0.1))
    assert max_dist(tr.points, tr.points[0]) < 1e-12
    assert np.allclose(tr.pressure, 0.5 * 2000.0 * 0.015, rtol=1e-10)


def test_linear_tapered_arm_settles_near_its_relaxed_shape():
    """Linear model, tapered straight arm: the taper unbalances the uniform-stress state a little; the arm
    settles within 0.5% of its length (measured 0.16%) and its speed decays."""
    params = straight_relaxed(20, muscle_model="linear")
    tr = oc.simulate(params, oc.TravellingWave(ac_a=0.0), oc.SolverOptions(duration=3.0, output_step=0.05))
    disp = np.linalg.norm(tr.points - tr.points[0], axis=-1).max(axis=1)
    assert disp.max() < 5e-3 * ARM_LENGTH
    speed = np.linalg.norm(np.concatenate([tr.ventral_velocity, tr.dorsal_velocity], axis=1), axis=-1).max(axis=1)
    assert speed[tr.t > 2.5].max() < 0.2 * speed.max()
    # the pressures approach the local uniform-stress value T_passive d / 2 (d: mean depth of the compartment)
    g = oc.build_geometry(params)
    p_uniform = 0.5 * 2000.0 * 0.5 * (g.depth[:-1] + g.depth[1:])
    ratio = tr.pressure[-1] / p_uniform
    assert np.allclose(ratio[:15], 1.0, atol=0.01)
    assert np.allclose(ratio, 1.0, atol=0.15)


ISOMETRIC_VALUES = [[0.3, 1.0, 0.5, 0.0], [0.0, 0.2, 0.9, 0.6]]


@pytest.mark.parametrize(
    "solver",
    [
        "idas",  # pressures are recomputed from the state: no stale value after a control switch
        "cvodes",
    ],
)
def test_isometric_activation_of_straight_cylinder(solver):
    """Any segment-wise activation of a straight untapered arm is an isometric equilibrium: the arm stays put
    and each compartment's pressure is d sigma_max a_j F_a(0.8) (longitudinal and transverse balance alike)."""
    params = straight_relaxed(4, cylinder=True)
    act = oc.PiecewiseConstantActivation([0.0, 0.105], ISOMETRIC_VALUES)
    tr = oc.simulate(params, act, oc.SolverOptions(solver=solver, duration=0.2, output_step=0.01))
    assert max_dist(tr.points, tr.points[0]) < 1e-12
    expected = 0.015 * 8.0e4 * F_A_AT_RELAXED * tr.activation
    assert np.allclose(tr.pressure, expected, rtol=1e-8, atol=1e-8 * expected.max())


def test_isometric_activation_linear_model():
    """Linear model, activated straight cylinder: p = d (T_passive + T_active a) / 2 and no motion."""
    params = straight_relaxed(4, cylinder=True, muscle_model="linear")
    act = oc.PiecewiseConstantActivation([0.0], ISOMETRIC_VALUES[:1])
    tr = oc.simulate(params, act, oc.SolverOptions(solver="cvodes", duration=0.2, output_step=0.05))
    assert max_dist(tr.points, tr.points[0]) < 1e-12
    assert np.allclose(tr.pressure, 0.5 * 0.015 * (2000.0 + 1.32e5 * np.array(ISOMETRIC_VALUES[0])), rtol=1e-10)


@pytest.mark.parametrize("water_density", [1022.0, 1042.0])
def test_weight_in_water_makes_a_horizontal_arm_sag(water_density):
    """A horizontal unactivated arm denser than water sinks under gravity; a neutrally buoyant one does not."""
    params = small_params(6, curl_angle=0.0, environment=oc.EnvironmentParameters(water_density=water_density))
    tr = oc.simulate(params, oc.TravellingWave(ac_a=0.0), oc.SolverOptions(duration=0.3, output_step=0.05))
    tip_y = tr.centreline[:, -1, 1]
    if water_density < 1042.0:
        assert np.all(np.diff(tip_y) < 0) and tip_y[-1] < -1e-3
        # At first every mass falls freely with the weight in water, g (rho_arm - rho_w) / rho_arm
        # (Y05 Eq. 2): nothing is stretched yet and drag ~ v^2 is negligible (measured ratio 0.9993).
        g = params.environment.gravity * (1.0 - water_density / params.geometry.arm_density)
        early = oc.simulate(params, oc.TravellingWave(ac_a=0.0), oc.SolverOptions(duration=0.01, rtol=1e-8, atol=1e-10))
        fall = early.points[0, 2:, 1] - early.points[-1, 2:, 1]  # every free mass (the base pair is clamped)
        assert np.allclose(fall, 0.5 * g * 0.01**2, rtol=1e-2)
    else:
        assert np.abs(tip_y).max() < 1e-12


# ------------------------------------------------------------------ symmetry


def test_straight_arm_stays_symmetric_under_the_wave():
    """Straight arm, no gravity, travelling wave: ventral and dorsal masses stay mirror images about x."""
    params = straight_relaxed(6)
    tr = oc.simulate(params, oc.TravellingWave(), oc.SolverOptions(duration=1.0, output_step=0.02))
    assert tr.success
    assert max_dist(tr.points, tr.points[0]) > 1e-3  # it does move (shortens)
    assert max_dist(tr.ventral, mirror_y(tr.dorsal)) < 1e-9  # measured ~6e-12 m
    assert np.abs(tr.centreline[..., 1]).max() < 1e-9


@pytest.fixture(scope="module")
def mirror_pair() -> tuple[oc.Trajectory, oc.Trajectory]:
    opts = oc.SolverOptions(duration=1.0, output_step=0.02, rtol=1e-8, atol=1e-10)
    runs = tuple(
        oc.simulate(small_params(6, gravity=0.0, curl_angle=c), oc.TravellingWave(), opts) for c in (math.pi, -math.pi)
    )
    return runs  # type: ignore[return-value]


def test_ventral_curl_is_the_mirror_image(mirror_pair):
    """Without gravity, curling ventrally (curl -pi) gives the mirror image y -> -y with ventral <-> dorsal."""
    dorsal_curl, ventral_curl = mirror_pair
    assert max_dist(dorsal_curl.points, dorsal_curl.points[0]) > 0.05  # a real reach
    assert max_dist(dorsal_curl.ventral, mirror_y(ventral_curl.dorsal)) < 1e-7  # measured ~3e-9 m
    assert max_dist(dorsal_curl.dorsal, mirror_y(ventral_curl.ventral)) < 1e-7
    assert max_dist(dorsal_curl.ventral_velocity, mirror_y(ventral_curl.dorsal_velocity)) < 1e-5
    # the pressures, to 1e-6 of their largest value (measured 1.3e-8 and 4.7e-8 in the model's and the
    # nested-dissection state order: roundoff is not mirror-symmetric)
    scale = np.abs(dorsal_curl.pressure).max()
    assert np.abs(dorsal_curl.pressure - ventral_curl.pressure).max() < 1e-6 * scale


# ------------------------------------------------------------------ energy


def energy_run(drag: str, passive_damping: float, rtol: float = 1e-6, atol: float = 1e-8, step: float = 0.01):
    params = small_params(6, drag=oc.DragParameters(model=drag), passive_damping=passive_damping)
    opts = oc.SolverOptions(duration=0.5, output_step=step, rtol=rtol, atol=atol)
    sim = oc.Simulator(params, oc.TravellingWave(ac_a=0.0), opts)
    tr = sim.run()
    assert tr.success, tr.message
    return sim.model, tr


@pytest.fixture(scope="module")
def conservative_runs():
    return {rtol: energy_run("off", 0.0, rtol, rtol * 1e-2) for rtol in (1e-6, 1e-8)}


def test_energy_is_conserved_without_dissipation(conservative_runs):
    """No drag, no activation, no passive damping: kinetic + gravity + elastic energy is conserved to solver
    tolerance (relative to the initial elastic energy) while large amounts are exchanged."""
    errors = {}
    for rtol, (model, tr) in conservative_runs.items():
        K, G, E = energies(model, tr)
        total = K + G + E
        errors[rtol] = np.max(np.abs(total - total[0])) / E[0]
        assert K[0] == 0.0 and K.max() > 0.5 * E[0]  # the curled arm uncoils and swings
    assert errors[1e-6] < 1e-3  # measured ~6e-5
    assert errors[1e-8] < 2e-5  # measured ~2e-6
    assert errors[1e-8] < errors[1e-6] / 5


@pytest.mark.slow
@pytest.mark.parametrize("solver", SOLVERS)
def test_energy_is_conserved_on_the_paper_arm(solver):
    """Paper scale (20 segments, 1.5 s, rtol 1e-9): without dissipation the energy is conserved to 2e-5 of the
    initial elastic energy (measured 5e-7 IDAS in ~15 s, 4e-6 CVODES in ~35 s)."""
    params = oc.ArmParameters(
        drag=oc.DragParameters(model="off"),
        muscle=oc.MuscleParameters(nonlinear=oc.NonlinearMuscleParameters(passive_damping=0.0)),
    )
    sim = oc.Simulator(params, oc.TravellingWave(ac_a=0.0), oc.SolverOptions(solver=solver, rtol=1e-9, atol=1e-11))
    tr = sim.run()
    assert tr.success, tr.message
    K, G, E = energies(sim.model, tr)
    total = K + G + E
    assert K.max() > E[0]
    assert np.max(np.abs(total - total[0])) < 2e-5 * E[0]


def test_drag_dissipates_exactly_its_power():
    """With drag on (and no other dissipation) the energy never rises, and E(t) - E(0) = integral of f_drag . v."""
    model, tr = energy_run("constant", 0.0, 1e-8, 1e-10, step=0.002)
    K, G, E = energies(model, tr)
    total = K + G + E
    assert np.max(np.diff(total)) < 1e-6 * E[0]
    assert total[-1] < total[0] - 0.2 * E[0]  # measured: 40% of the initial elastic energy gone by 0.5 s
    X = state_matrix(tr)
    nq = model.n_q
    f = model.function("forces").map(len(tr.t))(X[:, :nq].T, X[:, nq:].T, np.zeros((model.n_segments, len(tr.t))))
    power = np.sum(np.asarray(f[3]).T * X[:, nq:], axis=1)
    assert np.all(power <= 0.0)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(tr.t))])
    # measured 3.7e-4 E0, 1e-3 of the energy dissipated
    assert np.max(np.abs((total - total[0]) - work)) < 5e-3 * abs(work[-1])


def test_passive_damping_dissipates_exactly_its_power():
    """No drag, no activation, the parallel viscous element on: the energy falls, and by exactly
    the work of the viscous tensions, -integral of sum (T(q, v) - T(q, 0)) V dt (measured 6e-4)."""
    model, tr = energy_run("off", 9.0, 1e-8, 1e-10, step=0.002)
    K, G, E = energies(model, tr)
    total = K + G + E
    assert np.max(np.diff(total)) < 1e-6 * E[0]
    X = state_matrix(tr)
    nq, n_t = model.n_q, len(tr.t)
    muscles = model.function("muscles").map(n_t)
    zero_a = np.zeros((model.n_segments, n_t))
    _, V, T, _ = muscles(X[:, :nq].T, X[:, nq:].T, zero_a)
    T_still = muscles(X[:, :nq].T, np.zeros((nq, n_t)), zero_a)[2]  # the same lengths at rest: elastic part only
    viscous, V = np.asarray(T) - np.asarray(T_still), np.asarray(V)
    # the element is alpha0 A / l_r dl/dt (docs/model.md), A and l_r from the geometry
    g = model.geometry
    coefficient = 9.0 * np.concatenate([g.longitudinal_area] * 2 + [g.transverse_area])
    coefficient /= np.concatenate([g.longitudinal_length] * 2 + [g.width])
    moving = np.abs(V) > 1e-6
    assert np.allclose(viscous[moving], (coefficient[:, None] * V)[moving], rtol=1e-9)
    power = -np.sum(viscous * V, axis=0)
    assert np.all(power <= 1e-15)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(tr.t))])
    assert -work[-1] > 0.2 * E[0]  # a real loss, not a rounding error
    assert np.max(np.abs((total - total[0]) - work)) < 5e-3 * abs(work[-1])


# ------------------------------------------------------------------ muscle models


def test_linear_and_nonlinear_models_both_reach():
    """Both muscle models straighten the arm under the standard wave, with similar timing and final shape."""
    nl, lin = standard_reach("idas"), standard_reach("idas", muscle_model="linear")
    for tr in (nl, lin):
        assert tr.success
        assert oc.extension_time(tr) is not None
        assert oc.straightness(tr)[-1] > 0.95
        # largest over the reach, a brief peak in the tip compartment: measured 3.2e-6 to 1.1e-5 for the
        # linear model by state order and backend (its 99th percentile over time: 2.3-3.1e-6)
        assert tr.area_drift() < 2e-5
    assert abs(oc.extension_time(nl) - oc.extension_time(lin)) < 0.15  # measured 0.83 vs 0.77 s
    assert max_dist(nl.centreline[-1], lin.centreline[-1]) < 5e-3 * ARM_LENGTH  # measured ~7e-4 L


# ------------------------------------------------------------------ save / load / rerun


def test_save_load_round_trip_and_rerun(tmp_path):
    """save/load keeps every array bit for bit and the metadata; rerun(loaded) reproduces the run."""
    tr = small_reach("idas", 1e-6, 1e-8)
    path = tr.save(tmp_path / "reach.npz")
    back = oc.Trajectory.load(path)
    for name in ("t", "ventral", "dorsal", "ventral_velocity", "dorsal_velocity", "pressure", "activation"):
        assert np.array_equal(getattr(back, name), getattr(tr, name)), name
    for key, value in tr.metadata.items():
        assert back.metadata[key] == value, key
    assert back.status == "success" and back.stats["steps"] == tr.stats["steps"]
    again = oc.rerun(back)
    assert again.success
    assert max_dist(again.points, tr.points) < 1e-12
    assert np.allclose(again.pressure, tr.pressure, rtol=1e-12, atol=1e-12)
    # rerun with changed options uses them
    cv = oc.rerun(back, solver="cvodes")
    assert cv.metadata["solver"]["solver"] == "cvodes"
    assert max_dist(cv.points, tr.points) < 1e-4 * ARM_LENGTH


def test_metadata_records_everything_needed():
    """The metadata holds parameters, command, solver options, versions and target areas."""
    tr = small_reach("idas", 1e-6, 1e-8)
    meta = tr.metadata
    assert meta["params"]["geometry"]["n_segments"] == 8
    assert meta["activation"]["kind"] == "travelling_wave"
    assert meta["solver"]["rtol"] == 1e-6
    assert meta["initial_state"] is None
    assert set(meta["versions"]) >= {"octo_casadi", "casadi", "numpy"}
    assert np.allclose(meta["target_area"], tr.areas()[0], rtol=1e-14)
    assert tr.stats["steps"] > 0 and tr.stats["wall_time"] > 0


@pytest.fixture(scope="module")
def failed_run() -> oc.Trajectory:
    return oc.simulate(small_params(6), options=oc.SolverOptions(duration=0.5, output_step=0.05, max_num_steps=50))


def test_failed_simulation_reports_when_why_and_what_to_try(failed_run, tmp_path):
    """max_num_steps too small: status 'failed', the message names the time, the SUNDIALS flag and advice."""
    tr = failed_run
    assert tr.status == "failed" and not tr.success
    assert "t = 0 s" in tr.message
    assert "IDA_TOO_MUCH_WORK" in tr.message
    assert "max_num_steps" in tr.message
    assert tr.stats["sundials_flag"] == "IDA_TOO_MUCH_WORK"
    assert len(tr.t) == 1 and tr.t[0] == 0.0
    back = oc.Trajectory.load(tr.save(tmp_path / "failed.npz"))
    assert back.status == "failed" and back.message == tr.message
    assert np.array_equal(back.points, tr.points)


def test_failure_can_raise_with_partial_trajectory():
    """raise_on_failure=True raises SimulationError carrying the partial trajectory (CVODES here)."""
    opts = oc.SolverOptions(solver="cvodes", duration=0.5, output_step=0.05, max_num_steps=50)
    with pytest.raises(oc.SimulationError, match="CV_TOO_MUCH_WORK") as info:
        oc.simulate(small_params(6), options=opts, raise_on_failure=True)
    partial = info.value.trajectory
    assert partial.status == "failed"
    assert np.allclose(partial.points[0], oc.simulate(small_params(6), options=opts).points[0])


def bend_command(a0: float) -> tuple[oc.ArmParameters, oc.PiecewiseConstantActivation]:
    """A straight cylinder with stronger dorsal muscles: gentle activation a0, then full activation at 0.2 s."""
    params = straight_relaxed(4, cylinder=True, muscle=oc.MuscleParameters(dorsal_to_ventral=2.0))
    return params, oc.PiecewiseConstantActivation([0.0, 0.2], [[a0] * 4, [1.0] * 4])


def test_partial_trajectory_matches_the_successful_run():
    """A failure after 0.2 s keeps the samples before it, equal to those of a successful run."""
    params, act = bend_command(0.02)
    ok = oc.simulate(params, act, oc.SolverOptions(duration=0.4, output_step=0.05))
    tr = oc.simulate(params, act, oc.SolverOptions(duration=0.4, output_step=0.05, max_num_steps=200))
    assert ok.success and tr.status == "failed"
    assert "t = 0.2 s" in tr.message
    assert tr.t[-1] == pytest.approx(0.2) and len(tr.t) == 5
    assert max_dist(ok.points[:5], ok.points[0]) > 1e-2  # the arm bent before the failure
    assert max_dist(tr.points, ok.points[:5]) < 1e-7


def test_failure_report_names_a_time_inside_the_run():
    """A 'failed' trajectory stops before the end and names a failure time inside the run."""
    params, act = bend_command(0.02)
    tr = oc.simulate(params, act, oc.SolverOptions(duration=0.4, output_step=0.05, max_num_steps=200))
    assert not tr.success  # 200 steps per interval are too few once full activation starts at 0.2 s
    assert 0.0 <= tr.stats["failure_time"] < 0.4
    assert tr.t[-1] == pytest.approx(tr.stats["failure_time"])  # kept up to where the failing interval starts
    assert f"t = {tr.stats['failure_time']:.6g} s" in tr.message


# ------------------------------------------------------------------ initial states and run()


def test_user_initial_state_is_projected_and_used():
    """A perturbed user posture is projected onto s(q) = s_c, G v = 0, and the run starts from it."""
    params = small_params(5)
    sim = oc.Simulator(params, options=oc.SolverOptions(duration=0.2, output_step=0.05))
    m = sim.model
    rng = np.random.default_rng(11)
    q = m.q0 + 5e-4 * rng.standard_normal(m.n_q)
    v = 0.05 * rng.standard_normal(m.n_q)
    x0 = sim.initial_state(q, v)
    qc, vc = x0[: m.n_q], x0[m.n_q :]
    assert np.max(np.abs(as_array(m.function("areas")(qc)) / m.target_area - 1)) < 1e-13
    G = np.asarray(m.function("constraint_jacobian")(qc))
    assert np.abs(G @ vc).max() < 1e-12 * np.abs(G).max() * np.abs(vc).max()
    tr = oc.simulate(params, options=sim.options, initial_q=q, initial_v=v)
    assert np.allclose(state_matrix(tr)[0], x0, rtol=0, atol=1e-15)
    assert tr.area_drift() < 1e-5
    assert tr.metadata["initial_state"] is not None
    assert max_dist(oc.rerun(tr).points, tr.points) < 1e-12
    with pytest.raises(ValueError, match="shape"):
        sim.initial_state(q[:-1])


def test_rerun_reproduces_a_slightly_moved_initial_posture():
    """A user posture 1 um away from the default is recorded, so rerun reproduces the run."""
    params = small_params(4)
    sim = oc.Simulator(params, options=oc.SolverOptions(duration=0.2, output_step=0.05))
    m = sim.model
    q = m.q0.copy()
    for side in ("ventral", "dorsal"):
        q[m.layout.q_index(4, side, "x")] += 1e-6  # move the tip by 1 um along x
    tr = sim.run(x0=sim.initial_state(q))
    assert max_dist(tr.points[0], sim.run().points[0]) > 5e-7
    assert max_dist(oc.rerun(tr).points, tr.points) < 1e-12


def test_run_refuses_a_different_kind_of_command():
    """Simulator.run only accepts commands of the kind (and size) it was built for."""
    sim = oc.Simulator(small_params(3), oc.TravellingWave(), oc.SolverOptions(duration=0.1, output_step=0.05))
    with pytest.raises(ValueError, match="differs"):
        sim.run(oc.PiecewiseConstantActivation([0.0], [[0.1, 0.1, 0.1]]))
    piecewise = oc.Simulator(
        small_params(3), oc.PiecewiseConstantActivation([0.0, 0.05], [[0.1] * 3, [0.2] * 3]), sim.options
    )
    with pytest.raises(ValueError, match="differs"):  # other switch times need another grid
        piecewise.run(oc.PiecewiseConstantActivation([0.0, 0.07], [[0.1] * 3, [0.2] * 3]))
    # same switch times, other values: reuses the integrator
    other = piecewise.run(oc.PiecewiseConstantActivation([0.0, 0.05], [[0.3] * 3, [0.0] * 3]))
    assert np.allclose(other.activation[0], 0.3) and np.allclose(other.activation[-1], 0.0)


def test_run_with_other_wave_parameters_uses_them():
    """Simulator.run(TravellingWave(ac_a, ac_t)) reuses the integrator with the new theta = (ac_a, ac_t)."""
    params = small_params(4)
    opts = oc.SolverOptions(duration=0.3, output_step=0.05)
    sim = oc.Simulator(params, oc.TravellingWave(), opts)
    other = oc.TravellingWave(ac_a=0.3, ac_t=0.6)
    a = sim.run(other)
    b = oc.simulate(params, other, opts)
    assert max_dist(a.points, b.points) < 1e-12
    assert np.allclose(a.activation[-1, 0], 0.3 * 0.5 * (1 + np.tanh(0.3 / (0.6 / 4))), rtol=1e-12)


@pytest.mark.parametrize(
    "change", [{"profile": "bell"}, {"beta": 2.0}, {"i0": 0.0}, {"termination_position": 0.8}], ids=str
)
def test_run_with_a_different_wave_shape_is_refused(change):
    """A wave differing in a field that is not part of theta = (ac_a, ac_t) cannot reuse the integrator.

    (Before commit b1352ba it was silently integrated with the simulator's own wave shape while the
    metadata recorded the new one.)
    """
    sim = oc.Simulator(small_params(4), oc.TravellingWave(), oc.SolverOptions(duration=0.3, output_step=0.05))
    with pytest.raises(ValueError, match="differs"):
        sim.run(oc.TravellingWave(**change))


def test_ctrl_c_during_a_run_interrupts_instead_of_failing_over() -> None:
    """CasADi reports Ctrl-C inside the residual as IDA_RES_FAIL; the run must stop, not recover.

    Without the interrupt watch the simulator took the failure for a solver problem, integrated
    interval by interval to the end and returned status 'success'.
    """
    sim = oc.Simulator(options=oc.SolverOptions(duration=6.0, backend="vm"))
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            sim.run()
    finally:
        timer.cancel()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the watch restored the handler


def test_area_drift_decays_critically_damped_at_the_baumgarte_rate() -> None:
    """Started off the constraints at rest, every compartment's area error obeys c'' + k_v c' + k_p c = 0
    (the index-reduced constraint, docs/model.md): with the defaults k_v = 2 omega, k_p = omega^2,
    omega = 500 1/s (our choice, critically damped), c(t) = c(0) (1 + omega t) exp(-omega t)."""
    params = small_params(6)
    k = params.constraint
    omega = 500.0
    assert (k.velocity_gain, k.position_gain) == (2 * omega, omega**2)
    sim = oc.Simulator(
        params, oc.TravellingWave(), oc.SolverOptions(duration=0.012, output_step=5e-4, rtol=1e-10, atol=1e-13)
    )
    m = sim.model
    q = m.q0 + 2e-5 * np.random.default_rng(4).standard_normal(m.n_q)
    traj = sim.run(x0=np.concatenate([q, np.zeros(m.n_q)]))  # v = 0: c'(0) = G v = 0
    assert traj.status == "success", traj.message
    area = m.function("areas")
    c = np.array([np.asarray(area(x[: m.n_q])).ravel() for x in state_matrix(traj)]) - m.target_area
    expected = np.outer((1.0 + omega * traj.t) * np.exp(-omega * traj.t), c[0])
    assert np.abs(c[0]).min() > 1e-3 * np.abs(c[0]).max()  # every compartment starts off its area
    assert np.abs(c - expected).max() < 1e-6 * np.abs(c[0]).max()  # measured 2.5e-9; k_v = 1100: 4e-2


def test_velocity_tolerance_is_atol_over_the_velocity_time_scale() -> None:
    """IDAS holds positions to atol [m], velocities to atol / velocity_time_scale [m/s]; the
    pressures are outside the error test (their entries are placeholders)."""
    from octo_casadi.integration.options import integrator_options

    none = oc.PerturbationParameters()
    opts = integrator_options(oc.SolverOptions(atol=1e-8, velocity_time_scale=0.1), n_q=12, n_z=3, perturbation=none)
    assert opts["suppress_algebraic"] is True
    np.testing.assert_allclose(opts["abstolv"][:12], 1e-8, rtol=0)
    np.testing.assert_allclose(opts["abstolv"][12:24], 1e-7, rtol=1e-15)
    assert len(opts["abstolv"]) == 27


# ------------------------------------------------------------------ runs in pieces (SolverOptions.restart_every)


@pytest.mark.parametrize(
    "every, ends",
    [
        (0.5, [50, 100, 150]),
        (0.4, [40, 80, 120, 150]),
        (0.0, [150]),
        (1.5, [150]),
        (2.0, [150]),
        (1.49, [149, 150]),
        (1e-11, list(range(1, 151))),  # one piece per interval, without an array of 1e11 multiples
    ],
)
def test_pieces_end_at_the_first_grid_time_past_each_multiple(every, ends) -> None:
    from octo_casadi.integration.options import pieces as grid_pieces

    grid = np.linspace(0.0, 1.5, 151)
    pieces = grid_pieces(grid, every)
    assert [end for _, end in pieces] == ends
    assert pieces[0][0] == 0 and all(a[1] == b[0] for a, b in itertools.pairwise(pieces))


def test_a_run_in_pieces_agrees_with_one_piece_and_counts_every_piece() -> None:
    """Each piece restarts the integrator where the last one ended: the same trajectory to the
    integration error, with the pressures and activations of the whole run."""
    params, wave = small_params(6), oc.TravellingWave(ac_t=0.4)
    options = oc.SolverOptions(duration=0.6, output_step=0.02)
    whole = oc.simulate(params, wave, options)
    pieces = oc.simulate(params, wave, options.replace(restart_every=0.2))
    assert pieces.success and pieces.stats["pieces"] == 3 and "pieces" not in whole.stats
    assert np.array_equal(pieces.t, whole.t)
    assert max_dist(pieces.points, whole.points) < 2e-5 * ARM_LENGTH
    assert max_dist(pieces.points[-1], whole.points[0]) > 0.05 * ARM_LENGTH  # the arm moved meanwhile
    assert np.allclose(pieces.pressure, whole.pressure, rtol=1e-4, atol=1e-4 * np.abs(whole.pressure).max())
    assert np.allclose(pieces.activation, whole.activation, atol=1e-12)
    # every piece's steps are counted: at least a few dozen per piece to start up again
    assert pieces.stats["steps"] > 0.5 * whole.stats["steps"] + 3 * 20
    assert pieces.stats["residual_cpu_time"] > 0 and whole.stats["residual_cpu_time"] > 0
    assert pieces.area_drift() < 1e-5
    again = oc.rerun(pieces)  # the metadata splits the rerun the same way
    assert again.stats["pieces"] == 3 and max_dist(again.points, pieces.points) < 1e-12 * ARM_LENGTH


def _wrap_piece_calls(sim: oc.Simulator, before) -> list[dict]:
    """Route every call of ``sim``'s piece and interval integrators through ``before(n, offsets, args)``
    (n: the call's number, from 1) before the real call; returns the list of the calls' arguments."""
    real, calls = sim.engine.shifted_integrator, []

    def wrapped(offsets):
        integ = real(offsets)

        def call(**args):
            calls.append(args)
            before(len(calls), offsets, args)
            return integ(**args)

        return type("Wrapped", (), {"__call__": staticmethod(call), "stats": integ.stats})()

    sim.engine.shifted_integrator = wrapped
    return calls


def _count_interval_calls(sim: oc.Simulator, fail_first_try_of: float | None = None) -> list[float]:
    """Record the start time of every one-interval integration (the recovery path); optionally make the
    first attempt at the piece starting at ``fail_first_try_of`` [s] fail as IDAS would."""
    starts, failed = [], []

    def before(n, offsets, args):
        t0 = float(np.asarray(args["p"]).ravel()[-1])
        if len(offsets) == 1:
            starts.append(t0)
        elif fail_first_try_of is not None and abs(t0 - fail_first_try_of) < 1e-12 and not failed:
            failed.append(t0)
            raise RuntimeError('.../idas_interface.cpp: IDASolve returned "IDA_CONV_FAIL". Consult IDAS docs.')

    _wrap_piece_calls(sim, before)
    return starts


def test_a_failure_inside_a_piece_keeps_the_finished_pieces_and_names_its_time() -> None:
    """Full activation from 0.2 s needs more than 200 steps per interval: the piece from 0.2 s fails,
    only it is tried again interval by interval (the finished pieces are not recomputed)."""
    params, act = bend_command(0.02)
    ok = oc.simulate(params, act, oc.SolverOptions(duration=0.4, output_step=0.05, restart_every=0.1))
    sim = oc.Simulator(
        params, act, oc.SolverOptions(duration=0.4, output_step=0.05, max_num_steps=200, restart_every=0.1)
    )
    starts = _count_interval_calls(sim)
    tr = sim.run()
    assert ok.success and tr.status == "failed"
    assert starts == [pytest.approx(0.2)]
    assert "t = 0.2 s" in tr.message and tr.t[-1] == pytest.approx(0.2)
    assert tr.stats["pieces_finished"] == 2 and tr.stats["steps"] > 0
    assert max_dist(tr.points, ok.points[:5]) < 1e-7


def test_a_piece_whose_first_attempt_fails_is_recovered_and_the_run_goes_on() -> None:
    options = oc.SolverOptions(duration=0.6, output_step=0.05, restart_every=0.2)
    sim = oc.Simulator(small_params(4), oc.TravellingWave(ac_t=0.4), options)
    plain = sim.run()
    starts = _count_interval_calls(sim, fail_first_try_of=0.2)
    tr = sim.run()
    assert tr.success and "pieces from 0.2 s (IDA_CONV_FAIL)" in tr.message
    assert starts == pytest.approx([0.2, 0.25, 0.3, 0.35])  # that piece's intervals, and only those
    assert tr.stats["pieces_finished"] == 3 and tr.stats["steps"] > plain.stats["steps"] / 3
    assert max_dist(tr.points, plain.points) < 1e-5 * ARM_LENGTH


def test_ctrl_c_between_pieces_keeps_the_finished_ones() -> None:
    """SimulationInterrupted carries the pieces finished before the Ctrl-C, equal to those of the
    uninterrupted run; status 'interrupted', and the message says up to when."""
    options = oc.SolverOptions(duration=0.6, output_step=0.05, restart_every=0.2)
    sim = oc.Simulator(small_params(4), oc.TravellingWave(ac_t=0.4), options)
    full = sim.run()

    def third_piece_interrupted(n, offsets, args):
        if n == 3:
            raise KeyboardInterrupt

    calls = _wrap_piece_calls(sim, third_piece_interrupted)
    with pytest.raises(oc.SimulationInterrupted, match=r"t = 0\.4 s of 0\.6 s") as info:
        sim.run()
    kept = info.value.trajectory
    assert isinstance(info.value, KeyboardInterrupt)
    assert kept.status == "interrupted" and not kept.success
    assert kept.t[-1] == pytest.approx(0.4) and len(kept.t) == 9
    assert kept.stats["pieces_finished"] == 2 and kept.stats["interrupted_at"] == pytest.approx(0.4)
    assert np.array_equal(kept.points, full.points[:9])
    calls[:] = [None, None]  # the next piece call is the third: the first piece is interrupted
    with pytest.raises(oc.SimulationInterrupted, match="nothing after t = 0 is kept") as info:
        sim.run()
    assert len(info.value.trajectory.t) == 1


def test_rerun_of_a_file_older_than_a_parameter_uses_the_value_it_was_computed_with() -> None:
    """A file written before SolverOptions.state_order existed was integrated in the model's order
    (parameters.ADDED_LATER), not in today's default; its rerun must do the same."""
    tr = oc.simulate(small_params(4), options=oc.SolverOptions(duration=0.1, output_step=0.05, state_order="model"))
    meta = copy.deepcopy(tr.metadata)
    for key in ("state_order", "restart_every"):
        del meta["solver"][key]
    del meta["params"]["drag"]["radius"]
    again = oc.rerun(meta)
    for dotted, value in ADDED_LATER.items():
        section, *rest = dotted.split(".")
        stored = again.metadata["solver"] if section == "solver" else again.metadata["params"][section]
        for name in rest[:-1]:  # nested tables such as muscle.nonlinear
            stored = stored[name]
        assert stored[rest[-1]] == value, dotted  # state_order: not today's default
    assert max_dist(again.points, tr.points) < 1e-14


def test_a_ctrl_c_swallowed_inside_a_piece_still_stops_the_run_after_it() -> None:
    """CasADi can swallow a Ctrl-C (seen about 1 time in 5 right at a piece's start) and finish the
    piece: the run must stop there, keeping only the pieces before it, not run on to the end."""
    options = oc.SolverOptions(duration=0.6, output_step=0.05, restart_every=0.2)
    sim = oc.Simulator(small_params(4), oc.TravellingWave(ac_t=0.4), options)

    def second_piece_swallows_ctrl_c(n, offsets, args):
        if n == 2:
            with contextlib.suppress(KeyboardInterrupt):  # what CasADi does with it
                signal.raise_signal(signal.SIGINT)

    calls = _wrap_piece_calls(sim, second_piece_swallows_ctrl_c)
    with pytest.raises(oc.SimulationInterrupted) as info:
        sim.run()
    assert len(calls) == 2  # the third piece never started
    assert info.value.trajectory.t[-1] == pytest.approx(0.2)  # the touched second piece is not kept


# ------------------------------------------------------------------ threads


def test_one_simulator_shared_by_two_threads_runs_both_and_agrees_with_one_thread() -> None:
    """Two threads run one Simulator at the same moment (CasADi's integrators keep their work memory
    in the object, which crashed such runs); the runs take turns and each gives the one-thread result."""
    sim = oc.Simulator(small_params(4), oc.TravellingWave(ac_t=0.3), oc.SolverOptions(duration=0.3, backend="vm"))
    waves = [oc.TravellingWave(ac_a=0.5, ac_t=0.3), oc.TravellingWave(ac_a=0.8, ac_t=0.3)]
    alone = [sim.run(w) for w in waves]
    start = threading.Barrier(2)
    results: dict[int, list] = {0: [], 1: []}
    errors: list[BaseException] = []

    def work(i: int) -> None:
        try:
            start.wait(timeout=60)
            for _ in range(3):
                results[i].append(sim.run(waves[i]))
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert not errors and all(not t.is_alive() for t in threads)
    for i in range(2):
        assert len(results[i]) == 3
        for traj in results[i]:
            assert traj.success and np.array_equal(traj.points, alone[i].points)
    assert max_dist(alone[0].points, alone[1].points) > 1e-3  # the two threads ran different commands


def test_a_simulate_process_without_a_figure_loads_no_plotting_or_scipy_special() -> None:
    """`octo-arm simulate` without --plot imports neither matplotlib nor scipy.special (0.3 s, once
    pulled in by the initial posture's erf) nor the analysis stack's scipy modules."""
    import json
    import subprocess
    import sys

    probe = (
        "import json, sys\nfrom octo_casadi.cli import main\n"
        "code = main(['simulate', '--segments', '4', '--duration', '0.05', '--backend', 'vm', '--no-progress'])\n"
        "print(json.dumps([code, sorted(sys.modules)]))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    code, loaded = json.loads(out.stdout.splitlines()[-1])
    assert code == 0
    heavy = {"matplotlib", "scipy.special", "scipy.signal", "scipy.interpolate"} & set(loaded)
    assert not heavy, sorted(heavy)


def test_a_run_in_pieces_builds_no_whole_grid_integrator() -> None:
    """The integrator over the whole grid is built on first use: a run in pieces never needs it."""
    arm = oc.ArmParameters().replace(geometry=oc.GeometryParameters(n_segments=4))
    sim = oc.Simulator(arm, oc.TravellingWave(), oc.SolverOptions(duration=0.1, restart_every=0.05))
    assert len(sim.pieces) == 2 and sim.run().success
    assert sim.engine._integrator is None
    assert sim.integrator.stats is not None and sim.engine._integrator is not None
