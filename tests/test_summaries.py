"""Results print themselves: what ``octo-arm`` prints of a result is the result's own ``summary()``
(the trajectory, the minimal amplitude, the free-form task, the sweep), so a Python user gets the
same lines; each summary says what the result holds, including when it failed."""

from __future__ import annotations

import dataclasses

from octo_casadi.analysis import extension_time, straightness
from tests.problems import quick_reach


def test_trajectory_summary_says_what_the_run_did() -> None:
    traj = quick_reach()
    lines = traj.summary().splitlines()
    assert lines[0] == "nonlinear muscles, 6 segments, IDAS, ac_a 0.625, ac_t 0.3 s, constant front"
    assert lines[1].split() == ["status", "success"]
    assert lines[2].split() == ["simulated", f"{traj.t[-1]:.3f}", "s", "of", "0.5", "s"]
    assert f"{traj.stats['steps']} ({traj.stats['rhs_evaluations']} rhs" in traj.summary()
    ext = extension_time(traj)
    assert ext is not None and lines[-1].split()[:4] == ["straight", "at", f"{ext:.3f}", "s"]
    assert lines[-1].endswith(f"final {straightness(traj)[-1]:.3f})")


def test_trajectory_summary_of_a_failed_field_run_says_so() -> None:
    """A partial run of a piecewise-constant field: its status, the field (not a wave it did not
    follow), the time it reached, and a shear viscosity marked as a model change."""
    traj = quick_reach()
    meta = dict(traj.metadata, status="failed")
    meta["activation"] = {"kind": "piecewise_constant", "times": [0.0, 0.1, 0.2], "values": [[0.5] * 6] * 3}
    meta["params"] = {**meta["params"], "muscle": {**meta["params"]["muscle"], "shear_viscosity": 9.0}}
    cut = dataclasses.replace(traj, metadata=meta, **{a: getattr(traj, a)[:10] for a in ("t", "ventral", "dorsal")})
    lines = cut.summary().splitlines()
    assert "piecewise-constant activation (3 pieces)" in lines[0] and "ac_a" not in lines[0]
    assert lines[0].endswith("shear viscosity 9 N s/m^2 (not the paper's model)")
    assert lines[1].split() == ["status", "failed"]
    assert lines[2].split()[1:] == [f"{traj.t[9]:.3f}", "s", "of", "0.5", "s"]
    assert "straight at       never" in lines[-1]


def test_amplitude_summary_shows_a_missing_answer_as_such() -> None:
    """No ac_a and no extension for an infeasible target; the certifying bracket only when one was found."""
    from octo_casadi.optimal_control import AmplitudeResult

    none = AmplitudeResult("infeasible", 0.4, None, 0.4, 0.95, iterations=0, message="not reachable by 0.4 s")
    lines = none.summary().splitlines()
    assert lines[0] == "target time 0.4 s, straightness >= 0.95"
    assert lines[2].split() == ["ac_a", "-"] and lines[4].split()[:3] == ["extended", "at", "never"]
    assert "plain runs" not in none.summary() and lines[-1] == "  not reachable by 0.4 s"
    found = dataclasses.replace(none, status="optimal", ac_a=0.61234, extension_time=0.39, verification={})
    found = dataclasses.replace(found, verification={"bracket": [0.6123395, 0.6123405]}, ipopt_status="Solve_Succeeded")
    text = found.summary(ac_t_optimised=True)
    assert "ac_a              0.61234" in text and "0.4 s (optimised)" in text
    assert "extended at       0.390 s" in text and "a* in [0.6123395, 0.6123405]" in text
    assert "IPOPT             Solve_Succeeded, 0 iterations" in text


def test_free_form_summary_lists_effort_checks_and_minima() -> None:
    import numpy as np

    from octo_casadi.optimal_control.free_form_task import TaskResult

    result = TaskResult(
        status="feasible", ipopt_status="Solve_Succeeded", method="collocation", task={}, t_grid=np.zeros(2),
        activation=np.zeros((1, 4)), effort=0.012, wave_effort=None, wave_ac_a=None, hold_min_straightness=0.9512,
        kkt_error=None, constraint_violation=None, mesh_change=3e-4, iterations=7, wall_time=1.25, starts=[],
        minima=[{"start": "wave", "effort": 0.012}, {"start": "zero", "effort": 0.0131}], verification={},
        certification={"certified": False}, message="not certified: no KKT error",
    )  # fmt: skip
    lines = result.summary().splitlines()
    assert lines[0].split() == ["status", "feasible", "(IPOPT", "Solve_Succeeded)"]
    assert lines[1].endswith("(least wave on the same grid: -)")
    assert "0.95120" in lines[2] and lines[3].split()[2:] == ["-;", "mesh", "change", "3.00e-04"]
    assert lines[4].split() == ["motion", "-"]  # not checked
    assert lines[5].split() == ["front", "-"]  # no shape given
    assert lines[6].split() == ["certified", "False"]
    assert lines[7].split(None, 1)[1] == "wave: 0.012 s, zero: 0.0131 s"
    folded = {"certified": False, "physically_possible_in_plain_simulation": False, "impossible_state": "at t = 0.03 s"}
    text = dataclasses.replace(result, certification=folded).summary()
    assert "motion            NOT physically possible: at t = 0.03 s" in text
    possible = {"certified": False, "physically_possible_in_plain_simulation": True}
    assert "motion            physically possible" in dataclasses.replace(result, certification=possible).summary()
    from octo_casadi.optimal_control.field_shape import field_shape

    t_grid = np.array([0.0, 0.1, 0.2, 0.3])
    shaped = dataclasses.replace(result, shape=field_shape(t_grid, np.eye(3)[:, [0, 1, 2, 2]] * 0.3, target_time=0.3))
    front = shaped.summary().splitlines()[5]  # slope of 1..4 on the onsets: 0.35 / 0.0275
    assert front.split(None, 1)[1] == (
        "onsets [0.05, 0.15, 0.25, 0.25] s; 12.7 segments/s (correlation 0.94); the wave's front 13.3 segments/s"
    )


def test_sweep_summary_counts_what_was_done_now_found_and_failed() -> None:
    from pathlib import Path

    from octo_casadi.sweep import SweepResult

    rows = [{"key": "a", "status": "success"}, {"key": "b", "status": "failed"}, {"key": "c", "status": "success"}]
    result = SweepResult(rows, computed=["b"], summary_path=Path("out") / "summary.csv")
    assert result.summary(5) == (
        f"3 of 5 points done (1 computed now, 2 found on disk), 1 failed; summary {Path('out') / 'summary.csv'}"
    )


def test_metrics_summary_states_the_measures_of_the_run() -> None:
    from octo_casadi.analysis import metrics_summary, reach_metrics

    m = reach_metrics(quick_reach())
    text = metrics_summary(m)
    assert f"extension time      {m['extension_time']:.3f} s" in text
    assert f"final length        {m['final_length']:.4f} m (initial {m['initial_length']:.4f} m)" in text
    assert f"max area drift      {m['area_drift']:.2e}" in text
    assert len([line for line in text.splitlines() if line.startswith("  l/l0 ")]) == len(m["muscle_length_range"])
    still = dict(m, extension_time=None, bend_start_fraction=None, drag_work_perpendicular=0.0)
    text = metrics_summary(still)
    assert "extension time      never" in text and "bend point          none" in text and "V_tan" not in text
    assert "perpendicular 0 mJ" in text


def test_curve_summary_has_one_line_per_point_computed_or_resumed() -> None:
    from octo_casadi.optimal_control import AmplitudeResult
    from octo_casadi.optimal_control.curve import curve_summary

    computed = AmplitudeResult("optimal", 0.5, 0.61234, 0.5, 0.95)
    resumed = {"target_time": 0.4, "status": "infeasible", "ac_a": None, "ac_t": 0.4}
    assert curve_summary([resumed, computed]).splitlines() == [
        "  T* 0.400 s  infeasible    ac_a -  ac_t 0.400 s",
        "  T* 0.500 s  optimal       ac_a 0.6123  ac_t 0.500 s",
    ]
