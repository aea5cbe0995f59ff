"""What needs the model (octo_casadi.analysis.dynamics): drag and shear work, muscle lengths, and the
parameters they need."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.analysis import (
    AnalysisError,
    bend_point,
    drag_work,
    mechanical_energy,
    muscle_lengths,
    shear_work,
)
from tests.problems import ci_reach, small_params, straight_relaxed


def test_drag_work_is_dissipative_and_closes_the_energy_balance() -> None:
    """Passive, undamped muscles: the mechanical energy changes by exactly the drag work."""
    params = small_params(6, passive_damping=0.0)
    opts = oc.SolverOptions(duration=0.3, output_step=0.002, rtol=1e-8, atol=1e-10)
    traj = oc.simulate(params, oc.TravellingWave(ac_a=0.0), opts)
    drag = drag_work(traj)
    energy = mechanical_energy(traj)
    assert np.all(drag.power_perpendicular <= 1e-15) and np.all(drag.power_tangential <= 1e-15)
    assert drag.total_perpendicular < 0 and drag.total_tangential < 0
    assert drag.dissipated_perpendicular == -drag.total_perpendicular
    work = drag.work_perpendicular + drag.work_tangential
    change = energy["total"] - energy["total"][0]
    assert abs(work[-1]) > 1e-5  # something happens
    assert np.max(np.abs(change - work)) < 5e-3 * abs(work[-1])
    assert drag.force_integral("perpendicular") > 0 and drag.force_integral("tangential") > 0


def test_shear_work_is_zero_for_the_paper_model() -> None:
    shear = shear_work(ci_reach())
    assert shear.force.shape == (len(ci_reach().t), 4 * ci_reach().n_segments)
    assert not np.any(shear.force) and shear.dissipated == 0.0


def test_muscle_lengths_of_the_relaxed_arm_are_its_relaxed_ratio() -> None:
    """l0 = relaxed length / 0.8, so every muscle of the straight relaxed arm sits at 0.8 l0."""
    params = straight_relaxed(5)
    traj = oc.simulate(params, oc.TravellingWave(ac_a=0.0), oc.SolverOptions(duration=0.02))
    lengths = muscle_lengths(traj)
    assert lengths.ratio.shape == (len(traj.t), 16)
    np.testing.assert_allclose(lengths.ratio[0], params.muscle.relaxed_length_ratio, rtol=1e-9)
    r = lengths.ranges()["transverse"]
    assert r["min"] == pytest.approx(0.8, abs=1e-3) and r["max"] == pytest.approx(0.8, abs=1e-3)


def test_model_measures_need_the_parameters() -> None:
    traj = dataclasses.replace(ci_reach(), metadata={})
    with pytest.raises(AnalysisError, match="params"):
        drag_work(traj)
    assert bend_point(traj).present.any()  # geometry alone needs none
