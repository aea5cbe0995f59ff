"""Impossible states are found with their time and place; random valid arms never crash silently."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import octo_casadi as oc
from octo_casadi.integration.diagnostics import first_problem, folded_compartments


@pytest.fixture(scope="module")
def model() -> oc.ArmModel:
    return oc.build_arm_model(oc.ArmParameters().replace(geometry=oc.GeometryParameters(n_segments=6)))


def frames(model: oc.ArmModel, count: int = 5) -> tuple[np.ndarray, np.ndarray]:
    x, y = model.points(model.q0)
    pts = np.stack([x, y], axis=-1)
    return np.linspace(0.0, 0.4, count), np.repeat(pts[None], count, axis=0)


def test_sound_postures_pass(model) -> None:
    t, pts = frames(model)
    assert first_problem(t, pts, model.layout, model.muscle_relaxed_length) is None
    assert not folded_compartments(pts[0, :, 0], pts[0, :, 1], model.layout.compartment_corners).any()


def test_a_concave_compartment_is_possible_a_bow_tie_is_not(model) -> None:
    """A dart-shaped (concave) compartment is a shape muscles can take; crossed edges are not."""
    t, pts = frames(model, 2)
    corners = model.layout.compartment_corners
    j = 2
    v0, v1, d1, d0 = corners[j]
    dart = pts.copy()
    dart[1, d1] = dart[1, d1] + 0.6 * (0.5 * (dart[1, v0] + dart[1, d0]) - dart[1, d1])  # push one corner in
    x, y = dart[1, :, 0], dart[1, :, 1]
    assert not folded_compartments(x, y, corners)[j]
    bow = pts.copy()
    bow[1, [d0, d1]] = bow[1, [d1, d0]]  # the dorsal corners swapped: the edges cross
    assert folded_compartments(bow[1, :, 0], bow[1, :, 1], corners)[j]


def test_folded_compartment_is_named_with_its_time(model) -> None:
    t, pts = frames(model)
    pts[3:, [8, 9]] = pts[3:, [9, 8]]  # swap ventral and dorsal of pair 4: compartments 3 and 4 fold
    problem = first_problem(t, pts, model.layout, model.muscle_relaxed_length)
    assert problem is not None and problem.index == 3
    assert "compartment 3" in problem.message and f"t = {t[3]:.6g} s" in problem.message


def test_non_finite_position_is_named(model) -> None:
    t, pts = frames(model)
    pts[2, 5, 1] = np.nan  # dorsal mass of pair 2
    problem = first_problem(t, pts, model.layout, model.muscle_relaxed_length)
    assert problem.index == 2 and "dorsal mass of pair 2" in problem.message
    assert problem.kind == "non-finite"  # the simulator cuts a trajectory there (see below)


def test_collapsed_muscle_is_named(model) -> None:
    t, pts = frames(model)
    # move the dorsal masses of pairs 3 and 4 almost onto each other along their own edge, so that
    # the compartment stays convex (not folded) while its dorsal muscle collapses
    mid = 0.5 * (pts[1:, 7] + pts[1:, 9])
    edge = pts[1:, 9] - pts[1:, 7]
    unit = edge / np.linalg.norm(edge, axis=-1, keepdims=True)
    pts[1:, 7] = mid - 1e-5 * unit
    pts[1:, 9] = mid + 1e-5 * unit
    assert not folded_compartments(pts[1, :, 0], pts[1, :, 1], model.layout.compartment_corners).any()
    problem = first_problem(t, pts, model.layout, model.muscle_relaxed_length)
    assert problem.index == 1
    assert "longitudinal_dorsal_3" in problem.message and "compartment" not in problem.message


def test_folding_initial_posture_is_refused() -> None:
    params = oc.ArmParameters().replace(initial_shape=oc.InitialShapeParameters(curl_angle=6.0, bend_width=0.01))
    with pytest.raises(oc.ParameterError, match="curl_angle = 6 rad.*bend_width = 0.01.*inside out"):
        oc.build_arm_model(params)


def test_simulation_from_an_impossible_state_reports_it(model) -> None:
    sim = oc.Simulator(model=model, options=oc.SolverOptions(duration=0.05, output_step=0.01))
    x0 = sim.initial_state()
    q = x0[: model.n_q].reshape(-1, 4).copy()
    q[-1] = q[-1][[2, 3, 0, 1]]  # tip pair: ventral and dorsal swapped, the last compartment folds
    x0[: model.n_q] = q.ravel()
    traj = sim.run(x0=x0)
    assert traj.warnings and "compartment 5" in traj.warnings[0] and "t = 0 s" in traj.warnings[0]
    assert np.all(np.isfinite(traj.ventral)) and np.all(np.isfinite(traj.dorsal))
    assert traj.impossible_state.startswith("at t = 0 s compartment 5 is folded")
    assert sim.run().impossible_state is None  # the rest posture itself is possible


def test_a_coarse_arm_whipping_its_tip_is_reported() -> None:
    """Six segments and a fast wave: the 40 mm tip compartment crosses itself; the run says when."""
    params = oc.ArmParameters().replace(geometry=oc.GeometryParameters(n_segments=6))
    traj = oc.simulate(params, oc.TravellingWave(ac_t=0.3), oc.SolverOptions(duration=0.2, output_step=0.005))
    assert any("compartment 5" in w and "folded inside out or self-intersecting" in w for w in traj.warnings)
    default = oc.simulate(options=oc.SolverOptions(duration=0.3))
    assert default.warnings == []  # the 20-segment standard reach stays sound


arms = st.builds(
    dict,
    n=st.integers(3, 10),  # GeometryParameters.n_segments >= 3
    length=st.floats(0.05, 0.5),
    base_ratio=st.floats(0.02, 0.15),
    taper=st.floats(0.05, 1.0),
    curl=st.floats(-2 * math.pi, 2 * math.pi),
    bend_position=st.floats(0.0, 1.0),
    bend_width=st.floats(0.02, 0.5),
)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(arms)
def test_random_arms_are_sound_or_refused(arm) -> None:
    """Any valid arm: a folded posture is refused with ParameterError; otherwise the posture meets the
    constraints with positive areas, the model is finite, and a short run succeeds with small drift or
    fails with a diagnosis, never with a crash or a silent NaN."""
    base = arm["base_ratio"] * arm["length"]
    params = oc.ArmParameters().replace(
        geometry=oc.GeometryParameters(
            n_segments=arm["n"], length=arm["length"], base_width=base, tip_width=base * arm["taper"]
        ),
        initial_shape=oc.InitialShapeParameters(
            curl_angle=arm["curl"], bend_position=arm["bend_position"], bend_width=arm["bend_width"]
        ),
    )
    try:
        model = oc.build_arm_model(params)
    except oc.ParameterError as exc:
        assert "inside out" in str(exc)
        return
    areas = np.asarray(model.function("areas")(model.q0)).ravel()
    assert np.all(areas > 0) and np.allclose(areas, model.target_area, rtol=1e-12)
    f = np.asarray(model.function("forces")(model.q0, np.zeros(model.n_q), np.full(arm["n"], 0.5))[0])
    assert np.all(np.isfinite(f))
    traj = oc.simulate(params, oc.TravellingWave(ac_t=0.1), oc.SolverOptions(duration=0.03, output_step=0.01))
    assert np.all(np.isfinite(traj.ventral)) and np.all(np.isfinite(traj.dorsal))
    if traj.success:
        assert traj.area_drift() < 1e-3
    else:
        assert traj.message and ("Try" in traj.message)


def test_non_finite_state_cuts_the_trajectory_at_the_last_sound_frame(model) -> None:
    """A run whose state turns NaN from some output time on is kept up to the frame before,
    marked failed, and says when and what to try."""
    sim = oc.Simulator(model=model, options=oc.SolverOptions(duration=0.05, output_step=0.01))
    X = np.tile(sim.initial_state()[:, None], (1, len(sim.grid)))
    X[5, 3:] = np.nan  # y of the dorsal mass of pair 2, from the fourth output time on
    traj = sim.trajectory(sim.activation, X, {"wall_time": 0.0}, "success", "", False)
    assert traj.status == "failed"
    assert np.array_equal(traj.t, sim.grid[:3])
    assert traj.metadata["stats"]["impossible_state_time"] == pytest.approx(sim.grid[3])
    assert "non-finite" in traj.message and "last sound output time is kept" in traj.message
    assert "non-finite position" in traj.impossible_state and "Try" not in traj.impossible_state
    assert np.all(np.isfinite(traj.points))
