"""All metrics as one dict and Y05's difference measure Psi (octo_casadi.analysis.metrics)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.analysis import (
    AnalysisError,
    bend_point,
    centreline_length,
    extension_time,
    final_length,
    psi,
    reach_metrics,
    straightness,
)
from tests.problems import ci_reach


def test_ci_reach_bend_moves_from_base_to_tip_and_vanishes_as_the_arm_straightens() -> None:
    traj = ci_reach()
    m = reach_metrics(traj)
    assert m["extension_time"] == extension_time(traj)
    assert m["straightness_final"] == pytest.approx(straightness(traj)[-1])
    assert m["final_length"] == pytest.approx(final_length(traj)) == pytest.approx(centreline_length(traj)[-1])
    bend = bend_point(traj)
    frac = bend.fraction[bend.present]
    assert frac[0] < 0.3 and frac[-1] > 0.8
    assert np.all(frac > np.maximum.accumulate(frac) - 0.1)  # never back by more than a tenth of the arm
    assert m["bend_disappear_time"] is not None and m["extension_time"] is not None
    assert abs(m["bend_disappear_time"] - m["extension_time"]) < 0.1
    assert 0.0 < m["bend_peak_velocity"] < 2.0
    # drag dissipates; the two parts are of one magnitude (Y05: 'almost the same')
    per, tan = m["drag_work_perpendicular"], m["drag_work_tangential"]
    assert per < 0 and tan < 0 and 1 / 3 < per / tan < 3
    r = m["muscle_length_range"]
    assert set(r) == {"longitudinal_dorsal", "longitudinal_ventral", "longitudinal", "transverse", "all"}
    for v in r.values():
        assert 0.3 < v["min"] <= v["p5"] < v["p95"] <= v["max"] < 1.6
    json.dumps(m, allow_nan=False)


def test_saved_and_fresh_trajectories_give_the_same_metrics(tmp_path) -> None:
    traj = ci_reach()
    again = oc.Trajectory.load(traj.save(tmp_path / "run.npz"))
    assert reach_metrics(again) == reach_metrics(traj)


def test_psi_is_zero_against_itself_and_grows_with_the_difference() -> None:
    traj = ci_reach()
    assert psi(traj, traj) == 0.0

    def shifted(d: float) -> oc.Trajectory:
        return dataclasses.replace(traj, ventral=traj.ventral + d, dorsal=traj.dorsal - d)

    values = [psi(shifted(d), traj) for d in (1e-3, 3e-3, 1e-2)]
    assert values[0] < values[1] < values[2]
    count = len(traj.t) * 2 * (traj.n_segments + 1) * 2  # every mass, both coordinates
    assert values[2] == pytest.approx(np.log1p(count * 1e-4), rel=1e-12)
    with pytest.raises(AnalysisError, match="output grid"):
        psi(traj, dataclasses.replace(traj, t=traj.t * 1.01))
