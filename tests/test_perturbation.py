"""External perturbations (params.perturbation): a force pulse or a water current.

The perturbation is part of the model (``ArmModel.external_force``, model function 'external'),
added to the applied force by both formulations. Checked here: the parameters and their
round trips (dict, JSON metadata, TOML, sweeps), the pulse's window and total, the current as
the change of the model's own drag, the independent NumPy oracle, and simulations: the
deviation starts with the pulse, the areas stay constant, the momentum of the masses changes
by the impulse, and the energy by the pulse's work.
"""

from __future__ import annotations

import dataclasses
import json

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import quad

import octo_casadi as oc
from octo_casadi.analysis.dynamics import external_work, mechanical_energy, state_arrays
from octo_casadi.baseline import NumpyArm
from octo_casadi.cli import main
from octo_casadi.config import config_from_dict, load_config
from octo_casadi.export import build_export_functions, load_exported
from octo_casadi.formulation import applied_force
from octo_casadi.model.arm import perturbation_window, perturbed_pairs
from octo_casadi.optimal_control.sensitivity import sensitivity_options
from octo_casadi.parameters import ParameterError, PerturbationParameters, parameters_from_dict
from octo_casadi.sweep import apply_overrides
from octo_casadi.trajectory import Trajectory
from tests.problems import max_dist, random_state, small_params, straight_relaxed

PULSE = PerturbationParameters(kind="pulse", force_x=0.004, force_y=0.02, start=0.1, duration=0.02, ramp=0.005)
CURRENT = PerturbationParameters(kind="current", velocity_x=-0.05, velocity_y=0.15, start=0.1, duration=0.05)


def _model(pert: PerturbationParameters, n: int = 6, **overrides) -> oc.ArmModel:
    return oc.build_arm_model(small_params(n, perturbation=pert, **overrides))


def _external(model: oc.ArmModel, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.asarray(model.function("external")(t, q, v)).ravel()


# --------------------------------------------------------------------------------------- parameters
def test_default_is_no_perturbation_and_leaves_the_equations_alone() -> None:
    """Kind 'none' by default; the external force then has no nonzeros and the formulations use
    model.force itself, so the unperturbed equations are exactly the old ones."""
    p = oc.ArmParameters()
    assert p.perturbation == PerturbationParameters() and p.perturbation.kind == "none"
    model = oc.build_arm_model(small_params(6))
    assert model.external_force.shape == (model.n_q, 1) and model.external_force.nnz() == 0
    assert applied_force(model) is model.force
    # a pulse of zero force changes no value of the dynamics
    zero = _model(PerturbationParameters(kind="pulse"))
    rng = np.random.default_rng(3)
    q, v = random_state(model, rng)
    x = np.concatenate([q, v])
    for build in (oc.build_dae, oc.build_ode):
        f0, f1 = build(model, oc.TravellingWave()), build(zero, oc.TravellingWave())
        z = rng.standard_normal(6)
        out = []
        for f in (f0, f1):
            fn = ca.Function("f", [f.dae["t"], f.dae["x"], f.dae.get("z", ca.SX(0, 1)), f.dae["p"]], [f.dae["ode"]])
            out.append(np.asarray(fn(0.11, x, z if f.kind == "dae" else [], [0.625, 1.0])).ravel())
        np.testing.assert_array_equal(out[0], out[1])


def test_region_defaults() -> None:
    """The distal half for a pulse, the whole arm for a current, unless region_start is given."""
    assert PerturbationParameters(kind="pulse").region == (0.5, 1.0)
    assert PerturbationParameters(kind="current").region == (0.0, 1.0)
    assert PerturbationParameters(kind="pulse", region_start=0.25, region_end=0.75).region == (0.25, 0.75)
    pulse = small_params(6, perturbation=PerturbationParameters(kind="pulse"))
    current = small_params(6, perturbation=PerturbationParameters(kind="current"))
    assert perturbed_pairs(pulse).tolist() == [3, 4, 5, 6]  # pairs at 0.5 ... 1 of the arm
    assert perturbed_pairs(current).tolist() == [0, 1, 2, 3, 4, 5, 6]  # the water flows past the base too


@pytest.mark.parametrize(
    ("kwargs", "names"),
    [
        ({"kind": "push"}, ["kind", "push", "pulse"]),
        ({"duration": 0.0}, ["duration", "> 0"]),
        ({"ramp": -0.001}, ["ramp", ">= 0"]),
        ({"duration": 0.01, "ramp": 0.006}, ["ramp", "duration / 2"]),
        ({"region_start": 0.6, "region_end": 0.6}, ["region_end", "region_start"]),
        ({"region_end": 1.5}, ["region_end", "1.5", "<= 1"]),
        ({"region_start": -0.1}, ["region_start", ">= 0"]),
        ({"force_y": float("nan")}, ["force_y", "nan", "finite"]),
        ({"velocity_x": float("inf")}, ["velocity_x", "inf"]),
        ({"force_x": "1 N"}, ["force_x", "not a number"]),
    ],
)
def test_bad_values_name_the_parameter(kwargs, names) -> None:
    with pytest.raises(ParameterError) as info:
        PerturbationParameters(**kwargs)
    for text in names:
        assert text in str(info.value)


def test_region_without_free_pair_is_refused() -> None:
    """A region between the base and the first free pair perturbs nothing: refused when the model is built."""
    with pytest.raises(ParameterError, match="region.*no free mass pair"):
        _model(PerturbationParameters(kind="pulse", region_start=0.0, region_end=0.1))


def test_round_trips_dict_json_toml_and_sweeps(tmp_path) -> None:
    p = small_params(6, perturbation=PULSE.replace(region_start=0.25))
    data = dataclasses.asdict(p)
    assert parameters_from_dict(oc.ArmParameters, data) == p
    assert parameters_from_dict(oc.ArmParameters, json.loads(json.dumps(data))) == p
    path = tmp_path / "run.toml"
    path.write_text('[perturbation]\nkind = "current"\nvelocity_y = 0.1\nstart = 0.0\nduration = 0.2\n')
    cfg = load_config(path)
    assert cfg.arm.perturbation == PerturbationParameters(kind="current", velocity_y=0.1, start=0.0, duration=0.2)
    swept = apply_overrides(cfg, {"perturbation.velocity_y": -0.3})
    assert swept.arm.perturbation.velocity == (0.0, -0.3)
    with pytest.raises(ParameterError, match="perturbation: unknown parameter.*force"):
        config_from_dict({"perturbation": {"force": [0.0, 1.0]}})


# -------------------------------------------------------------------------------------------- pulse
def test_window_is_smooth_exact_outside_and_integrates_to_duration_minus_ramp() -> None:
    t = ca.SX.sym("t")
    for ramp in (0.005, 0.0, 0.01):
        w = ca.Function("w", [t], [perturbation_window(t, 0.1, 0.02, ramp)])
        values = [float(w(s)) for s in (0.0, 0.0999999, 0.1200001, 0.13)]
        assert values == [0.0, 0.0, 0.0, 0.0]
        assert float(w(0.11)) == 1.0
        area = quad(lambda s, w=w: float(w(s)), 0.09, 0.13, points=[0.1, 0.1 + ramp, 0.12 - ramp, 0.12], limit=200)[0]
        assert area == pytest.approx(0.02 - ramp, rel=1e-9)
    dw = ca.Function("dw", [t], [ca.jacobian(perturbation_window(t, 0.1, 0.02, 0.005), t)])
    assert abs(float(dw(0.1))) < 1e-9 and abs(float(dw(0.105))) < 1e-9  # C1 (C2 in fact) at the corners
    assert float(dw(0.1025)) > 0.0 > float(dw(0.1175))


def test_pulse_is_zero_outside_and_sums_to_the_total_inside() -> None:
    model = _model(PULSE)
    q, v = random_state(model, np.random.default_rng(0))
    for t in (0.0, 0.0999, 0.1200001, 0.5):
        np.testing.assert_array_equal(_external(model, t, q, v), 0.0)
    for t in (0.105, 0.11, 0.115):
        f = _external(model, t, q, v)
        assert f[0::2].sum() == pytest.approx(0.004, rel=1e-13)
        assert f[1::2].sum() == pytest.approx(0.02, rel=1e-13)
        fy = f[1::2].reshape(-1, 2)  # (pair 1..n, ventral/dorsal)
        # the distal half: pairs 3..6 of 6, equal shares of the 8 masses, nothing on pairs 1-2
        np.testing.assert_array_equal(fy[:2], 0.0)
        np.testing.assert_allclose(fy[2:], 0.02 / 8, rtol=1e-14)
    f = _external(model, 0.1025, q, v)  # half way up the ramp: smoothstep(1/2) = 1/2
    assert f[1::2].sum() == pytest.approx(0.01, rel=1e-12)


# ------------------------------------------------------------------------------------------ current
def _drag(model: oc.ArmModel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    per, tan = model.function("drag")(q, v)
    return np.asarray(per + tan).ravel()


@pytest.mark.parametrize(
    ("drag", "region_start"),
    [("compartment", 1.0 / 6.0), ("corner", None), ("corner", 0.4), ("reynolds", 1.0 / 6.0)],
)
def test_current_is_drag_at_relative_velocity_minus_drag(drag: str, region_start: float | None) -> None:
    """f_ext = drag(q, v - w) - drag(q, v) with the model's own 'drag' function.

    That function holds the clamped base pair at rest, so the identity holds exactly when the
    current leaves the base pair out (region from pair 1) or when each mass's drag depends on its
    own velocity only ('corner' sharing, whose base-pair share is not a free coordinate).
    """
    drag_params = oc.DragParameters(model="reynolds") if drag == "reynolds" else oc.DragParameters(sharing=drag)
    pert = CURRENT.replace(region_start=region_start)
    model = _model(pert, drag=drag_params)
    rng = np.random.default_rng(1)
    pairs = perturbed_pairs(model.params)
    on = np.zeros((model.n_segments, 4))
    on[pairs[pairs > 0] - 1] = 1.0
    for t in (0.11, 0.103, 0.148):
        q, v = random_state(model, rng)
        w = float(ca.Function("w", [model.t], [perturbation_window(model.t, 0.1, 0.05, 0.005)])(t))
        assert 0.0 < w <= 1.0
        shift = (on * w * np.array([-0.05, 0.15, -0.05, 0.15])).ravel()
        expected = _drag(model, q, v - shift) - _drag(model, q, v)
        np.testing.assert_allclose(_external(model, t, q, v), expected, rtol=1e-12, atol=1e-15 * np.abs(expected).max())
        assert np.abs(expected).max() > 1e-4  # not vacuous: a current of 0.15 m/s pushes


def test_current_is_zero_without_water_motion() -> None:
    still = _model(PerturbationParameters(kind="current", start=0.0, duration=1.0))
    off_window = _model(CURRENT)
    q, v = random_state(still, np.random.default_rng(2))
    np.testing.assert_array_equal(_external(still, 0.5, q, v), 0.0)
    np.testing.assert_array_equal(_external(off_window, 0.05, q, v), 0.0)
    np.testing.assert_array_equal(_external(off_window, 0.2, q, v), 0.0)
    no_drag = _model(CURRENT, drag=oc.DragParameters(model="off"))
    np.testing.assert_array_equal(_external(no_drag, 0.12, q, v), 0.0)


# ------------------------------------------------------------------------------------------- oracle
ORACLE_CASES = {
    "pulse": (PULSE, {}),
    "pulse-rectangular-proximal": (PULSE.replace(ramp=0.0, region_start=0.0, region_end=0.4), {}),
    "current": (CURRENT, {}),
    "current-corner": (CURRENT, {"drag": oc.DragParameters(sharing="corner")}),
    "current-reynolds-middle": (
        CURRENT.replace(region_start=0.3, region_end=0.8),
        {"drag": oc.DragParameters(model="reynolds")},
    ),
}


def _rel(mine: np.ndarray, ref: np.ndarray) -> float:
    return float(np.linalg.norm(mine - ref) / np.linalg.norm(ref))


@pytest.mark.parametrize("case", sorted(ORACLE_CASES))
def test_numpy_oracle_agrees(case: str) -> None:
    """The oracle's external force and its right-hand side (with the perturbation) agree with the
    CasADi model and its ODE to 1e-10 relative at random states and times in the window."""
    pert, overrides = ORACLE_CASES[case]
    params = small_params(6, perturbation=pert, **overrides)
    model, arm = oc.build_arm_model(params), NumpyArm(params)
    ode = oc.build_ode(model, oc.TravellingWave())
    rhs = ca.Function("rhs", [ode.dae["t"], ode.dae["x"], ode.dae["p"]], [ode.dae["ode"]])
    quiet = NumpyArm(small_params(6, **overrides))  # the same arm without the perturbation
    rng = np.random.default_rng(sorted(ORACLE_CASES).index(case))
    for t in rng.uniform(pert.start, pert.start + pert.duration, 4):
        q, v = oc.consistent_state(model, *random_state(model, rng))
        mine, ref = _external(model, t, q, v), arm.external_force(t, q, v)
        assert np.linalg.norm(ref) > 1e-7  # not vacuous (near the ramps' feet the force is small)
        assert _rel(mine, ref) < 1e-10
        x = np.concatenate([q, v])
        mine = np.asarray(rhs(t, x, [0.625, 1.0])).ravel()
        assert _rel(mine, arm.rhs(t, x)) < 1e-10
        assert _rel(mine, quiet.rhs(t, x)) > 1e-8  # the comparison sees the perturbation
    q, v = random_state(model, rng)
    # outside the window (the oracle's drag(v - 0) - drag(v) leaves round-off of 1e-20 N)
    assert np.abs(arm.external_force(pert.start + pert.duration + 0.01, q, v)).max() < 1e-15


# -------------------------------------------------------------------------------------- simulations
def test_lateral_pulse_deviates_only_after_its_start_and_keeps_the_areas() -> None:
    """A 20 ms lateral pulse at 0.1 s during a reach: identical before, mm-scale deviation after."""
    opts = oc.SolverOptions(duration=0.3, output_step=0.005, backend="vm")
    wave = oc.TravellingWave(ac_t=0.3)
    base = oc.simulate(small_params(6), wave, opts)
    pushed = oc.simulate(small_params(6, perturbation=PULSE), wave, opts)
    assert base.success and pushed.success
    dev = np.array([max_dist(a, b) for a, b in zip(pushed.points, base.points, strict=True)])
    before = pushed.t < PULSE.start
    assert np.all(dev[before] == 0.0)
    assert dev[~before].max() > 1e-3  # measured 5.7 mm
    assert pushed.area_drift() < 1e-5 and pushed.area_drift() < 10 * max(base.area_drift(), 1e-7)
    assert pushed.metadata["params"]["perturbation"]["kind"] == "pulse"


def _impulse_run(**overrides):
    pulse = PerturbationParameters(kind="pulse", force_x=0.005, force_y=0.01, start=0.0, duration=0.004, ramp=0.001)
    params = straight_relaxed(6, drag=oc.DragParameters(model="off"), perturbation=pulse, **overrides)
    opts = oc.SolverOptions(duration=0.02, output_step=0.00025, rtol=1e-8, atol=1e-10, backend="vm")
    traj = oc.simulate(params, oc.TravellingWave(ac_a=0.0), opts)
    assert traj.success
    return oc.build_arm_model(params), traj, pulse


def test_momentum_changes_by_the_pulse_impulse() -> None:
    """Straight relaxed arm, no drag, no gravity: sum m v changes by the impulse force (duration - ramp).

    Only the lateral (y) component is compared: a push along the straight arm's axis is passed on
    to the base at once through the incompressible compartments (the base takes 1.1% of the axial
    impulse within the 4 ms, measured), a lateral one bends the arm and is not.
    The pulse starts at t = 0 (an arm at rest lets IDAS take long steps; starting there makes it
    resolve the window). The only other external force is the clamped base's reaction: the relaxed
    muscles' passive force is zero with zero slope at the relaxed length and the pressure forces of a
    compartment sum to zero, so over the 4 ms pulse the base takes ~1e-10 of the impulse (measured).
    The tolerance 1e-4 is 50 times the measured error at rtol 1e-8 (2e-6) and far below what a wrong
    share (x8), a wrong window integral (duration instead of duration - ramp: +33%) or a pulse lost by
    the formulation (-100%) would give.
    """
    model, traj, pulse = _impulse_run()
    _, v = state_arrays(traj)
    momentum = v * model.mass
    px, py = momentum[:, 0::2].sum(axis=1), momentum[:, 1::2].sum(axis=1)
    end = np.searchsorted(traj.t, pulse.start + pulse.duration)
    jx, jy = pulse.force_x * (pulse.duration - pulse.ramp), pulse.force_y * (pulse.duration - pulse.ramp)
    assert py[end] == pytest.approx(jy, rel=1e-4) and py[-1] == pytest.approx(jy, rel=1e-4)
    assert 0.9 * jx < px[end] < jx  # the axial part: some of it goes into the clamped base
    impulse = external_work(traj, model).impulse
    assert impulse[-1] == pytest.approx([jx, jy], rel=1e-6)  # the trapezoid of the output grid resolves the ramps


def test_energy_changes_by_the_work_of_the_pulse() -> None:
    """No drag, passive and undamped muscles: kinetic + elastic energy changes by int f_ext . v dt.

    The area constraints do no work (G v = 0 up to the Baumgarte drift). The work is a trapezoid
    sum over the 0.25 ms output grid (the ramps are 1 ms); measured agreement 3e-6 relative.
    """
    model, traj, _ = _impulse_run(passive_damping=0.0)
    energy = mechanical_energy(traj, model)
    work = external_work(traj, model)
    change = energy["total"] - energy["total"][0]
    assert work.total > 1e-7
    assert change[-1] == pytest.approx(work.total, rel=1e-4)
    assert energy["elastic"][-1] > 0.0  # the muscles take part: some of the work is stored


def test_current_pushes_the_arm_downstream() -> None:
    """A lateral current from t = 0 pushes the resting straight arm's tip along +y, none along -y."""
    current = PerturbationParameters(kind="current", velocity_y=0.1, start=0.0, duration=0.3, ramp=0.01)
    opts = oc.SolverOptions(duration=0.2, output_step=0.01, backend="vm")
    traj = oc.simulate(straight_relaxed(6, perturbation=current), oc.TravellingWave(ac_a=0.0), opts)
    assert traj.success
    tip_y = traj.points[:, -2:, 1].mean(axis=1)
    assert tip_y[-1] - tip_y[0] > 1e-3


# ---------------------------------------------------------------------------------- export and CLI
def test_export_carries_the_perturbation() -> None:
    model = _model(PULSE)
    fns = build_export_functions(model, oc.TravellingWave())
    assert fns["external"].name_in() == ["t", "q", "v"] and fns["external"].name_out() == ["f_ext"]
    q, v = random_state(model, np.random.default_rng(4))
    np.testing.assert_array_equal(np.asarray(fns["external"](0.11, q, v)).ravel(), _external(model, 0.11, q, v))
    x = np.concatenate([q, v])
    pressure = fns["pressure"](0.11, x, [0.625, 1.0], [])
    quiet = build_export_functions(oc.build_arm_model(small_params(6)), oc.TravellingWave())
    assert _rel(np.asarray(pressure), np.asarray(quiet["pressure"](0.11, x, [0.625, 1.0], []))) > 1e-6


def test_cli_simulate_with_perturbation_table(tmp_path, capsys) -> None:
    cfg = tmp_path / "push.toml"
    cfg.write_text(
        "[geometry]\nn_segments = 5\n[activation]\nac_t = 0.3\n[solver]\nduration = 0.2\nbackend = 'vm'\n"
        "[perturbation]\nkind = 'pulse'\nforce_y = 0.02\nstart = 0.05\nduration = 0.02\nramp = 0.005\n"
        "region_start = 0.4\n"
    )
    out = tmp_path / "push.npz"
    assert main(["simulate", "--config", str(cfg), "--out", str(out)]) == 0
    assert "max area drift" in capsys.readouterr().out
    traj = Trajectory.load(out)
    pert = traj.metadata["params"]["perturbation"]
    assert (pert["kind"], pert["force_y"], pert["region_start"]) == ("pulse", 0.02, 0.4)
    again = oc.rerun(traj)  # the metadata alone rebuilds the perturbed model
    assert max_dist(again.points, traj.points) < 1e-9
    plain = oc.simulate(small_params(5), oc.TravellingWave(ac_t=0.3), oc.SolverOptions(duration=0.2, backend="vm"))
    assert max_dist(plain.points, traj.points) > 1e-4


def test_higher_amplitude_resists_a_pulse_on_the_extended_arm() -> None:
    """Y05 part II: once extended, a stronger stiffening wave is deviated less by the same push.

    6 segments, ac_t = 0.8 s, a 10 mN lateral pulse on the distal half at 0.8 s, when both arms
    are extended. Measured: 0.085 L at ac_a = 0.115 against 0.033 L at ac_a = 1
    (docs/optimal_control.md, 'Resolution').
    """
    arm = oc.ArmParameters()
    arm = arm.replace(geometry=arm.geometry.replace(n_segments=6))
    pulse = PerturbationParameters(kind="pulse", force_y=0.01, start=0.8, duration=0.05, ramp=0.005)
    opts = oc.SolverOptions(duration=1.3, rtol=1e-6, atol=1e-8, backend="vm")
    deviations = []
    for ac_a in (0.115, 1.0):
        wave = oc.TravellingWave(ac_a=ac_a, ac_t=0.8)
        free = oc.simulate(arm, wave, opts)
        pushed = oc.simulate(arm.replace(perturbation=pulse), wave, opts)
        assert free.success and pushed.success and oc.extension_time(free) < pulse.start
        deviations.append(max(max_dist(a, b) for a, b in zip(pushed.points, free.points, strict=True)))
    weak, strong = np.array(deviations) / arm.geometry.length
    assert strong < 0.6 * weak, (weak, strong)


def test_a_loaded_export_and_the_sensitivities_keep_the_perturbation_step_rule(tmp_path) -> None:
    """A short pulse on an arm at rest, far from any output time: without the step cap the integrator
    takes long steps and can step over it unseen. The export's loader and the sensitivities' integrator
    options use the same rule as Simulator, so the loaded export moves the arm exactly as simulate does."""
    pulse = PerturbationParameters(kind="pulse", force_y=0.01, start=0.13, duration=0.004, ramp=0.001)
    params = straight_relaxed(4, perturbation=pulse)
    opts = oc.SolverOptions(duration=0.3, output_step=0.1, backend="vm")
    wave = oc.TravellingWave(ac_a=0.0)
    ref = oc.simulate(params, wave, opts)
    tip = ref.points[:, -1, 1]
    assert ref.success and abs(tip[-1] - tip[0]) > 1e-4  # the pulse moved the arm
    out = oc.export_model(params, wave, tmp_path / "e", ("casadi", "card"), options=opts).directory
    for solver in ("idas", "cvodes"):
        traj = load_exported(out, backend="casadi", solver=solver).run()
        want = ref if solver == "idas" else oc.simulate(params, wave, opts.replace(solver="cvodes"))
        assert traj.success and max_dist(traj.points, want.points) < 1e-9
    formulation = oc.build_formulation(oc.build_arm_model(params), wave, "idas")
    for mode in ("forward", "reverse"):
        assert sensitivity_options(opts, formulation, mode)["max_step_size"] == pytest.approx(0.5 * pulse.ramp)
