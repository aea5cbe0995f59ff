"""The free-form task layer (octo_casadi.optimal_control.task, .free_form_task), its files, and
``octo-arm free-form`` (octo_casadi.cli.free_form).

CI-sized (4 segments, short horizons). What could be wrong and is checked:

* the status rule: an acceptable-level IPOPT stop is never 'optimal', an unverified field never
  better than 'solver_failed', both for the rule itself and for a real solve forced to stop at
  IPOPT's acceptable level;
* the control grid covers the hold window with intervals of one length; the effort integral;
* the task measures on a plain simulation (hold, rest, point) and the verification over the
  whole window (it runs past T* + hold);
* a field file round-trips exactly through ``octo-arm simulate --activation-file`` and the API;
* the least wave on the control grid (brentq on plain simulations) does the task and no
  smaller amplitude does.
"""

from __future__ import annotations

import json
from functools import cache

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.cli import main
from octo_casadi.optimal_control import (
    AmplitudeOptions,
    ControlGrid,
    Objective,
    Task,
    field_effort,
    load_field,
    save_field,
    solve_free_form,
    solve_task,
    status_of,
)
from octo_casadi.optimal_control.free_form_task import (
    arm_variant,
    is_certified,
    verify_field,
    wave_field_on,
    wave_reference,
)
from octo_casadi.parameters import ParameterError
from tests.problems import small_params

N = 4


@cache
def model4():
    return oc.build_arm_model(small_params(N))


def damped_params(n: int = N, alpha: float = 9.0) -> oc.ArmParameters:
    """The damped variant: the paper's arm with the opt-in shear viscosity alpha [N s/m^2] (a model change)."""
    p = small_params(n)
    return p.replace(muscle=p.muscle.replace(shear_viscosity=alpha))


@pytest.mark.parametrize(
    ("ipopt_status", "verified", "expected"),
    [
        ("Solve_Succeeded", True, "optimal"),
        ("Solved_To_Acceptable_Level", True, "acceptable"),
        ("Maximum_Iterations_Exceeded", True, "feasible"),
        ("User_Requested_Stop", True, "feasible"),
        ("Restoration_Failed", True, "feasible"),
        ("Solve_Succeeded", False, "not_verified"),
        ("Solved_To_Acceptable_Level", False, "not_verified"),
        ("Maximum_Iterations_Exceeded", False, "solver_failed"),
    ],
)
def test_status_rule(ipopt_status, verified, expected):
    assert status_of(ipopt_status, verified) == expected


def test_an_acceptable_level_stop_of_a_real_solve_is_never_optimal():
    # acceptable_tol so loose that IPOPT stops at its acceptable level after one acceptable iterate
    result = solve_free_form(
        0.4,
        small_params(N),
        intervals=2,
        wave=oc.WaveParameters(ac_a=0.3, ac_t=0.4),
        solver_options=oc.SolverOptions(rtol=1e-5, atol=1e-7),
        options=AmplitudeOptions(max_iter=5),
        ipopt_options={"acceptable_tol": 1e20, "acceptable_iter": 1, "acceptable_constr_viol_tol": 1e20},
        report_after=0.1,
    )
    assert result.ipopt_status == "Solved_To_Acceptable_Level"
    assert result.status == "acceptable"
    assert "not certified optimal" in result.message
    # the verification ran past T*
    assert result.straightness_after["end_time"] == pytest.approx(0.5)


def test_control_grid_covers_the_hold_window_with_equal_intervals():
    task = Task("hold", 0.4, hold=0.25)
    t = ControlGrid(4).times(task)
    assert np.allclose(np.diff(t), 0.1)
    assert t[4] == pytest.approx(0.4) and t[-1] >= 0.65 - 1e-12 and t[-2] < 0.65
    assert ControlGrid(4).times(Task("hold", 0.4, hold=0.0))[-1] == pytest.approx(0.4)


def test_effort_is_the_integral_of_the_weighted_activation():
    t = np.array([0.0, 0.1, 0.3])
    a = np.array([[0.5, 0.0], [0.2, 1.0]])
    assert field_effort(t, a) == pytest.approx(0.1 * 0.25 + 0.2 * (0.04 + 1.0))
    assert field_effort(t, a, Objective("linear")) == pytest.approx(0.1 * 0.5 + 0.2 * 1.2)
    assert field_effort(t, a, Objective("squared", (2.0, 0.0))) == pytest.approx(2 * (0.1 * 0.25 + 0.2 * 0.04))


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"kind": "reach"}, "task"),
        ({"target_time": 0.0}, "target_time"),
        ({"hold": -0.1}, "hold"),
        ({"threshold": 1.0}, "threshold"),
        ({"kind": "point"}, "target"),
        ({"kind": "point", "target": (0.1, 0.0), "tolerance": 0.0}, "tolerance"),
    ],
)
def test_bad_task_names_the_parameter(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        Task(**kwargs)


def test_verification_runs_over_the_whole_window_and_judges_each_task():
    task = Task("hold", 0.3, hold=0.1, report_extra=0.1)
    t_grid = ControlGrid(3).times(task)
    model = model4()
    strong = np.full((len(t_grid) - 1, N), 0.6)
    check, traj = verify_field(task, model, t_grid, strong, step=0.05)
    assert traj.t[-1] == pytest.approx(0.5)  # T* + hold + report_extra
    S = oc.straightness(traj)
    inside = (traj.t >= 0.3 - 1e-9) & (traj.t <= 0.4 + 1e-9)
    assert check["hold_min_straightness"] == pytest.approx(S[inside].min(), abs=1e-12)
    assert check["satisfied"] == (S[inside].min() >= 0.95)
    passive, _ = verify_field(task, model, t_grid, np.zeros_like(strong), step=0.05)
    assert not passive["satisfied"]  # the curled arm at rest is not extended
    # the point task: a target at the simulated tip itself is met, one 5 cm away is not
    tip = check["tip_at_target"]
    near = Task("point", 0.3, hold=0.0, target=tuple(tip), tolerance=1e-3, report_extra=0.0)
    far = Task("point", 0.3, hold=0.0, target=(tip[0] + 0.05, tip[1]), tolerance=1e-3, report_extra=0.0)
    assert verify_field(near, model, t_grid[:4], strong[:3], step=0.05)[0]["satisfied"]
    assert not verify_field(far, model, t_grid[:4], strong[:3], step=0.05)[0]["satisfied"]


def test_verification_finds_the_thin_tip_folding_between_mesh_points():
    """The CI hold task's least wave (ac_a = 0.378) folds the 4-segment arm's 1 mm tip compartment
    inside out for some 25 ms between the mesh points 0.1 s apart; a 3 mm tip does not fold. The
    task is still judged (and the trajectory returned) on the mesh step."""
    task = Task("hold", 0.2, hold=0.05, report_extra=0.0)
    t_grid = ControlGrid(2).times(task)
    wave = wave_field_on(oc.WaveParameters(ac_a=0.378, ac_t=0.2), t_grid, N)
    thin, traj = verify_field(task, model4(), t_grid, wave, step=0.1)
    assert np.allclose(np.diff(traj.t), 0.1)
    assert not thin["physically_possible"] and "compartment 3 is folded" in thin["impossible_state"]
    assert 0.01 < thin["folded_time"] < 0.05
    blunt, _ = verify_field(task, oc.build_arm_model(small_params(N, tip_width=0.003)), t_grid, wave, step=0.1)
    assert blunt["physically_possible"] and blunt["impossible_state"] is None and blunt["folded_time"] == 0.0


def test_least_wave_on_the_grid_does_the_task_and_a_smaller_one_does_not():
    task = Task("hold", 0.4, hold=0.1, report_extra=0.0)
    t_grid = ControlGrid(4).times(task)
    model = model4()
    seen: list[tuple[float, float]] = []
    ref = wave_reference(task, model, t_grid, 0.05, xtol=1e-4, progress=lambda a, m: seen.append((a, m)))
    assert ref["ac_a"] is not None and 0 < ref["ac_a"] < 1
    # the progress callback reports every plain simulation, each amplitude once, the least wave's doing the task
    assert len(seen) == ref["runs"] == len({a for a, _ in seen}) and dict(seen)[ref["ac_a"]] >= 0
    assert any(m < 0 for _, m in seen)
    assert ref["effort"] == pytest.approx(field_effort(t_grid, ref["field"]))
    check = verify_field(task, model, t_grid, ref["field"], step=0.05)[0]
    assert ref["physically_possible"] == check["physically_possible"]
    assert ref["impossible_state"] == check["impossible_state"]
    below = wave_field_on(oc.WaveParameters(ac_a=ref["ac_a"] - 2e-3, ac_t=0.4), t_grid, N)
    assert check["satisfied"]
    assert not verify_field(task, model, t_grid, below, step=0.05)[0]["satisfied"]


def test_least_wave_of_a_point_task_is_found_by_the_scan_though_the_strongest_wave_overshoots():
    """A target point at the CI hold task's least wave's own tip at T*: the strongest wave (ac_a = 1)
    overshoots it, so the margin is not monotone; the scan finds the least wave that does the task
    (measured: the feasible amplitudes are about 0.34-0.43), and a slightly smaller one does not."""
    hold = Task("hold", 0.2, hold=0.05, report_extra=0.0)
    t_grid = ControlGrid(2).times(hold)
    model = model4()
    h = float(t_grid[1] - t_grid[0])
    least = wave_reference(hold, model, t_grid, h, xtol=1e-4)
    tip = verify_field(hold, model, t_grid, least["field"], step=h)[0]["tip_at_target"]
    point = Task("point", 0.2, hold=0.05, target=tuple(tip), tolerance=0.01, report_extra=0.0)
    ref = wave_reference(point, model, t_grid, h, xtol=1e-4)
    assert ref["search"] == "scan" and least["search"] == "bracket"
    assert ref["ac_a"] is not None and ref["ac_a"] < least["ac_a"]
    assert verify_field(point, model, t_grid, ref["field"], step=h)[0]["satisfied"]
    below = wave_field_on(oc.WaveParameters(ac_a=ref["ac_a"] - 2e-3, ac_t=0.2), t_grid, N)
    assert not verify_field(point, model, t_grid, below, step=h)[0]["satisfied"]
    one = wave_field_on(oc.WaveParameters(ac_a=1.0, ac_t=0.2), t_grid, N)
    assert not verify_field(point, model, t_grid, one, step=h)[0]["satisfied"]


def test_least_wave_of_a_point_task_is_the_first_that_does_it_though_a_stronger_one_misses():
    """On 8 segments (the documented window, T* = 0.5 s, H = 0.125 s, K = 4) a target point where
    the wave at ac_a = 0.3 settles its tip (docs: the point8 stage) is held by that wave, missed by
    the wave at 0.4 and held again from 0.6 (measured): brentq on [1e-3, 1] would return a crossing
    near 0.467. The scan must return the first amplitude that does the task, below 0.3."""
    p = oc.ArmParameters()
    model = oc.build_arm_model(p.replace(geometry=p.geometry.replace(n_segments=8)))
    task = Task("point", 0.5, hold=0.125, target=(0.23115624, 0.00269314), tolerance=0.01)
    t_grid = ControlGrid(4).times(task)
    h = float(t_grid[1] - t_grid[0]) / 3
    ref = wave_reference(task, model, t_grid, h, xtol=1e-4)
    assert ref["search"] == "scan" and 0.25 < ref["ac_a"] < 0.3
    assert verify_field(task, model, t_grid, ref["field"], step=h)[0]["satisfied"]
    for ac_a, done in ((ref["ac_a"] - 2e-3, False), (0.4, False), (0.6, True)):
        wave = wave_field_on(oc.WaveParameters(ac_a=ac_a, ac_t=0.5), t_grid, 8)
        assert verify_field(task, model, t_grid, wave, step=h)[0]["satisfied"] is done, ac_a


def test_only_converged_starts_count_as_local_minima():
    from octo_casadi.optimal_control.free_form_task import distinct_minima

    records = [
        {"start": "wave", "status": "optimal", "verified": True, "effort": 0.02883},
        {"start": "pulse", "status": "optimal", "verified": True, "effort": 0.02883 * (1 + 1e-5)},
        {"start": "zero", "status": "feasible", "verified": True, "effort": 0.02965},
        {"start": "other", "status": "not_verified", "verified": False, "effort": 0.01},
    ]
    assert [m["start"] for m in distinct_minima(records)] == ["wave"]
    records[2]["status"] = "acceptable"
    assert [m["start"] for m in distinct_minima(records)] == ["wave", "zero"]


def test_field_file_round_trips_through_the_simulate_command(tmp_path):
    t_grid = np.array([0.0, 0.05, 0.12, 0.2])
    rng = np.random.default_rng(3)
    a = rng.uniform(0.0, 0.4, size=(3, N))
    path = save_field(tmp_path / "field.npz", t_grid, a, {"note": "test"})
    t2, a2 = load_field(path)
    assert np.array_equal(t2, t_grid) and np.array_equal(a2, a)
    out = tmp_path / "run.npz"
    argv = ["simulate", "--segments", str(N), "--duration", "0.2", "--output-step", "0.01", "--backend", "vm"]
    assert main([*argv, "--no-progress", "--activation-file", str(path), "--out", str(out)]) == 0
    run = oc.Trajectory.load(out)
    assert run.metadata["activation"]["kind"] == "piecewise_constant"
    assert np.array_equal(np.asarray(run.metadata["activation"]["values"]), a)
    assert np.array_equal(np.asarray(run.metadata["activation"]["times"]), t_grid[:-1])
    # each output time carries the activation of the piece it starts (the last one holds at the end)
    piece = np.clip(np.searchsorted(t_grid, run.t + 1e-12, side="right") - 1, 0, 2)
    assert np.array_equal(run.activation, a[piece])
    # and the API, given the same field, computes the same motion
    api = oc.simulate(
        small_params(N),
        oc.PiecewiseConstantActivation(t_grid[:-1], a),
        oc.SolverOptions(duration=0.2, output_step=0.01, backend="vm"),
    )
    assert np.allclose(api.points, run.points, rtol=0, atol=1e-12)


def test_bad_field_files_are_refused(tmp_path):
    np.savez(tmp_path / "no_a.npz", t_grid=np.array([0.0, 1.0]))
    with pytest.raises(ParameterError, match="lacks a"):
        load_field(tmp_path / "no_a.npz")
    np.savez(tmp_path / "shape.npz", t_grid=np.array([0.0, 1.0]), a=np.zeros((2, N)))
    with pytest.raises(ParameterError, match="shape"):
        load_field(tmp_path / "shape.npz")
    np.savez(tmp_path / "range.npz", t_grid=np.array([0.0, 1.0]), a=np.full((1, N), 1.5))
    with pytest.raises(ParameterError, match=r"\[0, 1\]"):
        load_field(tmp_path / "range.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(ParameterError, match="junk.npz"):
        load_field(tmp_path / "junk.npz")
    with pytest.raises(ParameterError, match="increasing"):
        save_field(tmp_path / "x.npz", np.array([0.0, 0.0]), np.zeros((1, N)))


def test_cli_free_form_writes_the_documented_json_and_field(tmp_path):
    """A tiny run cut at 3 IPOPT iterations: the JSON has the documented keys and says it is not optimal."""
    out_json, out_field = tmp_path / "ff.json", tmp_path / "ff.npz"
    argv = ["free-form", "--target-time", "0.2", "--hold", "0.05", "--segments", str(N), "--intervals", "2"]
    argv += ["--mesh", "1", "--starts", "zero", "--max-iter", "3", "--no-mesh-check", "--no-progress"]
    status = main([*argv, "--shear-viscosity", "9", "--json", str(out_json), "--field", str(out_field)])
    data = json.loads(out_json.read_text())
    # the arm solved is named: the damped variant, not Y05's model
    assert data["arm"]["shear_viscosity"] == 9.0 and data["arm"]["variant"] == "damped"
    assert "not Y05's model" in data["arm"]["description"] and "damped variant" in data["message"]
    for key in (
        "status",
        "ipopt_status",
        "method",
        "effort",
        "wave_effort",
        "hold_min_straightness",
        "kkt_error",
        "mesh_change",
        "iterations",
        "wall_time",
        "starts",
        "certification",
    ):
        assert key in data, key
    assert data["method"] == "collocation"
    assert data["ipopt_status"] != "Solve_Succeeded" and data["status"] != "optimal"
    assert data["certification"]["certified"] is False
    assert status == (0 if data["status"] in ("acceptable", "feasible") else 1)
    t_grid, a = load_field(out_field)
    assert np.allclose(t_grid, [0.0, 0.1, 0.2, 0.3]) and np.allclose(a, np.asarray(data["activation"]))
    with np.load(out_field) as saved:
        assert json.loads(str(saved["metadata"]))["arm"]["shear_viscosity"] == 9.0


def test_a_field_carried_over_to_more_segments_keeps_its_profile_along_the_arm():
    from octo_casadi.optimal_control import resample_segments

    a = np.array([[0.1, 0.2, 0.3, 0.4], [0.5, 0.5, 0.5, 0.5]])
    assert np.array_equal(resample_segments(a, 4), a)
    fine = resample_segments(a, 20)
    assert fine.shape == (2, 20) and np.allclose(fine[1], 0.5)
    # a profile linear in the position along the arm stays linear (inside), held at the ends
    x = (np.arange(20) + 0.5) / 20
    inside = (x >= 0.125) & (x <= 0.875)
    assert np.allclose(fine[0, inside], 0.1 + 0.4 * (x[inside] - 0.125))
    assert np.allclose(fine[0, x < 0.125], 0.1) and np.allclose(fine[0, x > 0.875], 0.4)
    with pytest.raises(ParameterError, match="n = 0"):
        resample_segments(a, 0)


CI_HOLD = Task("hold", 0.2, hold=0.05, report_extra=0.0)
"""The CI hold task (4 segments, ControlGrid(2), M = 1), certified in docs/optimal_control.md."""
CI_NEAR = np.array([[0.217, 0.232, 0.112, 0.133], [0.228, 0.268, 0.262, 0.243], [0.0, 0.0, 0.0, 0.0]])
"""Its certified optimum (effort 0.0383724 s) rounded to 3 digits, as the docs give it."""


def ci_single_shooting(**kw):
    """solve_task on the CI hold task by single shooting, without the mesh check."""
    return solve_task(
        CI_HOLD,
        small_params(N),
        method="single-shooting",
        grid=ControlGrid(2),
        mesh=1,
        smoothing=(0.0,),
        check_mesh=False,
        **kw,
    )


def test_least_scale_makes_a_weak_field_do_the_task_and_no_smaller_factor_does():
    """The CI hold task's certified optimum rounded to 3 digits, halved: the least factor that makes
    it do the task again is about 2 (the optimum sits on S = 0.95), and 2e-3 less does not do it."""
    from octo_casadi.optimal_control.verification import least_scale

    task, near = CI_HOLD, CI_NEAR
    t_grid = ControlGrid(2).times(task)
    model = model4()
    h = float(t_grid[1] - t_grid[0])
    seen: list[float] = []
    out = least_scale(task, model, t_grid, 0.5 * near, h, progress=lambda k, m: seen.append(k))
    assert 1.95 < out["scale"] < 2.05 and out["check"]["satisfied"] and out["runs"] == len(seen) == len(set(seen))
    assert np.allclose(out["field"], out["scale"] * 0.5 * near)
    assert out["effort"] == pytest.approx(field_effort(t_grid, out["field"]))
    weaker = (out["scale"] - 2e-3) * 0.5 * near
    assert not verify_field(task, model, t_grid, weaker, step=h)[0]["satisfied"]
    assert least_scale(task, model, t_grid, np.zeros_like(near), h)["scale"] is None


@pytest.mark.parametrize(
    "fields, match",
    [
        ({"coarse": np.zeros((2, N))}, r"start field 'coarse' has shape \(2, 4\): use \(3, 4\)"),
        ({"coarse": np.full((3, N), 1.2)}, r"outside \[0, 1\]"),
        ({"zero": np.zeros((3, N))}, "start_fields name 'zero'"),
    ],
)
def test_bad_start_fields_are_refused_before_any_solve(fields, match):
    with pytest.raises(ParameterError, match=match):
        ci_single_shooting(start_fields=fields)


def test_a_given_start_near_the_certified_ci_optimum_converges_to_it():
    """The CI hold task's certified optimum rounded to 3 digits (docs/optimal_control.md: effort
    0.0383724 s) as the only start: IPOPT converges in a few iterations to the same effort, and the
    answer, one start only, is not certified (the three standard starts did not run)."""
    result = ci_single_shooting(starts=(), start_fields={"rounded": CI_NEAR}, max_iter=30)
    (rec,) = result.starts
    assert rec["start"] == "rounded" and rec["ipopt_status"] == "Solve_Succeeded" and rec["iterations"] <= 15
    # the record keeps IPOPT's iteration table: iteration 0 to the last, which met tol 1e-6
    (log,) = rec["ipopt_log"]
    assert len(log["inf_du"]) == len(log["mu"]) == rec["iterations"] + 1 and log["inf_du"][-1] <= 1e-6
    assert result.effort == pytest.approx(0.0383724, rel=1e-5)
    assert result.certification["starts"] == 0 and result.status == "not_certified"


def test_cli_free_form_runs_a_start_field_of_another_segment_count_alone(tmp_path, capsys):
    """--starts '' with --start-field: the file's field (8 segments, the CI optimum carried over)
    is carried back to the 4-segment arm and is the only start, named 'file'."""
    from octo_casadi.optimal_control import resample_segments

    save_field(tmp_path / "f8.npz", ControlGrid(2).times(CI_HOLD), resample_segments(CI_NEAR, 8))
    argv = ["free-form", "--target-time", "0.2", "--hold", "0.05", "--segments", str(N), "--intervals", "2"]
    argv += ["--mesh", "1", "--method", "single-shooting", "--starts", "", "--max-iter", "2", "--no-mesh-check"]
    argv += ["--start-field", str(tmp_path / "f8.npz"), "--no-progress", "--json", str(tmp_path / "r.json")]
    status = main(argv)
    out = capsys.readouterr().out
    assert "start 'file': 8 segments carried over to 4 along the arm" in out and "starts file" in out
    data = json.loads((tmp_path / "r.json").read_text())
    (rec,) = data["starts"]
    # the CLI's two smoothing stages (0.05, then the exact model), each cut at 2 iterations
    assert rec["start"] == "file" and len(rec["ipopt_log"]) == 2 and 1 <= rec["iterations"] <= 4
    assert status == (0 if data["status"] in ("optimal", "not_certified", "acceptable", "feasible") else 1)


def test_cli_free_form_refuses_a_start_field_on_another_grid_in_one_line(tmp_path, capsys):
    save_field(tmp_path / "f.npz", np.array([0.0, 0.1, 0.2]), np.zeros((2, N)))
    argv = ["free-form", "--target-time", "0.2", "--hold", "0.05", "--segments", str(N), "--intervals", "2"]
    assert main([*argv, "--start-field", str(tmp_path / "f.npz"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("octo-arm: error: --start-field = ") and "[0.0, 0.1, 0.2, 0.3]" in err[0]
    assert main([*argv, "--start-field", str(tmp_path / "missing.npz"), "--no-progress"]) == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.parametrize(
    "option, words",
    [
        ("mu_strategyy=adaptive", "No such IPOPT option: mu_strategyy"),
        ("mu_strategy=foo", "mu_strategy = 'foo' is refused by IPOPT"),
        ("tol=1e-3", "tol is not allowed: the certification asks for tol 1e-6"),
        ("adaptive", "use OPTION=VALUE"),
    ],
)
def test_cli_free_form_refuses_a_bad_ipopt_option_in_one_line(option, words, capsys):
    """Refused before any model is built: exit 2, one line on stderr naming --ipopt, nothing of
    IPOPT's own option documentation on stdout."""
    argv = ["free-form", "--target-time", "0.2", "--hold", "0.05", "--segments", str(N), "--no-progress"]
    assert main([*argv, "--ipopt", option]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("octo-arm: error: --ipopt") and words in lines[0], lines
    assert "Valid Settings" not in out


def test_ipopt_options_reach_every_start():
    """An IPOPT option given to solve_task is used: max_iter = 2 through ``ipopt_options`` stops the
    start after two iterations though solve_task's own max_iter is 30."""
    from octo_casadi.cli.free_form import ipopt_option

    assert ipopt_option("max_iter=2") == ("max_iter", 2) and ipopt_option("mu_init=1e-3") == ("mu_init", 1e-3)
    assert ipopt_option(" mu_strategy = adaptive ") == ("mu_strategy", "adaptive")
    result = ci_single_shooting(starts=("zero",), max_iter=30, ipopt_options={"max_iter": 2})
    (rec,) = result.starts
    assert rec["iterations"] == 2 and rec["ipopt_status"] == "Maximum_Iterations_Exceeded"


def test_the_arm_variant_says_whether_it_is_the_papers_model():
    faithful = arm_variant(small_params(N))
    assert faithful["variant"] == "faithful" and faithful["shear_viscosity"] == 0.0
    damped = arm_variant(damped_params(N))
    assert damped["variant"] == "damped" and damped["shear_viscosity"] == 9.0 and damped["n_segments"] == N


@pytest.mark.parametrize("value", ["-1", "nan", "1e9"])
def test_cli_free_form_refuses_a_bad_shear_viscosity_in_one_line(value, capsys):
    """Exit status 2 before any solve, one line naming --shear-viscosity and its range."""
    assert main(["free-form", "--target-time", "0.5", "--shear-viscosity", value, "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("octo-arm: error: --shear-viscosity = ") and ">= 0" in err[0]


def test_cli_free_form_refuses_an_unknown_continuation_in_one_line(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["free-form", "--target-time", "0.5", "--continuation", "coarse", "--no-progress"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--continuation" in err[0] and "'coarse'" in err[0]


def test_cli_free_form_whose_every_start_fails_says_so_in_one_line(tmp_path, monkeypatch, capsys):
    """No start gave a point: a solver failure (status 1) with the reasons and advice, no traceback."""
    from octo_casadi.optimal_control import free_form_task

    def failing(*args, **kwargs):
        raise free_form_task.FreeFormFailure("every start failed: wave: IDA_TOO_MUCH_WORK")

    monkeypatch.setattr(free_form_task, "solve_task", failing)
    status = main(["free-form", "--target-time", "0.5", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 1
    assert err[-1].startswith("octo-arm: free-form failed: every start failed: wave: IDA_TOO_MUCH_WORK. Try:")


def test_certified_only_when_every_item_passes():
    passing = {
        "ipopt_solve_succeeded": True,
        "task_satisfied_in_plain_simulation": True,
        "reproduced_by_plain_simulation": True,
        "physically_possible_in_plain_simulation": True,
        "mesh_converged": True,
        "reduced_hessian_min_eig": 0.1,
        "at_or_below_wave": True,
        "starts": 3,
        "interrupted": False,
    }
    assert is_certified(passing)
    assert is_certified({**passing, "reduced_hessian_min_eig": None})  # not computed (shooting)
    failing = {
        "ipopt_solve_succeeded": False,
        "task_satisfied_in_plain_simulation": False,
        "reproduced_by_plain_simulation": None,
        "physically_possible_in_plain_simulation": False,  # a compartment folded inside out
        "mesh_converged": None,  # the mesh check was not run
        "reduced_hessian_min_eig": -1e-3,
        "at_or_below_wave": None,  # no wave does the task
        "starts": 2,
        "interrupted": True,
    }
    for key, value in failing.items():
        assert not is_certified({**passing, key: value}), key


def test_an_unconverged_reduced_space_sqp_says_so_before_ipopt_starts(capsys):
    """SLSQP stopped at its iteration limit (2) leaves a point that misses the task (measured: task margin
    -8.4, scaled); the record says the SQP did not converge and a line on stderr says where IPOPT starts."""
    from octo_casadi.optimal_control.reduced_space import ReducedSpaceCollocation

    task = Task("hold", 0.2, hold=0.05)
    rs = ReducedSpaceCollocation(task, damped_params(), grid=ControlGrid(2), mesh=2, sqp_iterations=2)
    wave = wave_reference(task, rs.model(0.0), rs.t_grid, rs.h, xtol=1e-5)
    sol = rs.solve(wave["field"], max_iter=1, progress=lambda k, f: None)
    info = rs.reduced
    assert not info["sqp_success"] and info["sqp_iterations"] == 2, info
    assert info["smallest_task_margin"] < 0, info  # the SQP's last iterate does not do the task
    err = capsys.readouterr().err
    assert "reduced-space SQP: Iteration limit reached after 2 iterations" in err, err
    assert "not from an SQP optimum" in err and "sqp_iterations=...), now 2" in err, err
    assert sol.ipopt_status != "Solve_Succeeded"  # one IPOPT iteration from there certifies nothing


@pytest.mark.slow
def test_reduced_space_optimum_is_a_kkt_point_that_ipopt_accepts():
    """The SQP in the controls (states marched on the mesh) ends at a point of the full collocation NLP
    that IPOPT, warm-started there with the fitted multipliers, accepts as optimal at tol 1e-6 at once;
    it is below the least wave's effort and a strict local minimum (on a mesh too coarse to be certified).
    6.5 minutes at a load average of 14 on 2 cores, hence slow."""
    from octo_casadi.optimal_control.reduced_space import ReducedSpaceCollocation

    task = Task("hold", 0.2, hold=0.05)
    rs = ReducedSpaceCollocation(task, damped_params(), grid=ControlGrid(2), mesh=2)
    wave = wave_reference(task, rs.model(0.0), rs.t_grid, rs.h, xtol=1e-5)
    ticks: list[tuple[int, float]] = []
    sol = rs.solve(wave["field"], max_iter=20, progress=lambda k, f: ticks.append((k, f)))
    assert rs.reduced["sqp_success"], rs.reduced
    # progress: one tick per SLSQP iteration (the scaled effort), then IPOPT's own
    n = rs.reduced["sqp_iterations"]
    assert [k for k, _ in ticks[:n]] == list(range(1, n + 1)), ticks
    assert ticks[n - 1][1] == pytest.approx(sol.effort / sol.objective_scale, rel=1e-4)
    assert sol.ipopt_status == "Solve_Succeeded" and sol.iterations <= 3, (sol.ipopt_status, sol.iterations)
    assert sol.kkt_error <= 1e-6 and sol.constraint_violation <= 1e-8
    assert sol.effort < 0.9 * wave["effort"]  # the free field is well below the wave on this grid
    assert sol.reduced_hessian_min_eig is not None and sol.reduced_hessian_min_eig > 0
    assert sol.stages[0]["reduced_space"]["effort"] == pytest.approx(sol.effort, rel=1e-6)


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured (docs/optimal_control.md, damped variant): at M = 16 the optimum converges (IPOPT "
    "Solve_Succeeded, 0.337 of the least wave) but the plain simulation misses it by 7.7e-3 L and its hold by 1.9e-6",
)
def test_a_certified_optimum_of_the_damped_variant_holds_in_the_plain_simulation():
    """The CI-sized hold task on the damped variant (shear viscosity 9, a model change), collocation
    reached in the reduced space (h = 6.25 ms, the mesh the fixed-control check needs): every
    certification item passes; the plain simulation of the field, by itself, holds S >= 0.95 over
    the window; the effort is at most the least wave's on the same grid. Minutes on 2 cores."""
    from octo_casadi.optimal_control import solve_task

    task = Task("hold", 0.2, hold=0.05)
    params = damped_params()
    r = solve_task(task, params, grid=ControlGrid(2), mesh=16, continuation="reduced-space")
    assert r.certification["certified"], r.certification
    assert r.status == "optimal" and r.ipopt_status == "Solve_Succeeded"
    assert r.arm["variant"] == "damped" and r.arm["shear_viscosity"] == 9.0
    assert r.wave_effort is not None and r.effort <= r.wave_effort
    # the plain simulation of the returned field alone, run past the window
    model = oc.build_arm_model(params)
    check, traj = verify_field(task, model, r.t_grid, r.activation, step=0.0125)
    assert check["satisfied"] and check["hold_min_straightness"] >= 0.95
    S = oc.straightness(traj)
    inside = (traj.t >= 0.2 - 1e-9) & (traj.t <= 0.25 + 1e-9)
    assert S[inside].min() >= 0.95
    assert r.certification["state_difference_in_L"] <= 1e-3 and r.certification["straightness_difference"] <= 1e-4
    assert r.mesh_change is not None and r.mesh_change < 0.01
    assert len(r.starts) == 3


def test_reduced_space_gradients_match_central_differences_of_the_marched_mesh():
    """dg/du of the task rows through the marched collocation states (one sparse LU) against central
    differences of the march itself, on the damped variant; the effort's gradient against 2 dt a."""
    from octo_casadi.optimal_control.collocation import CollocationTranscription
    from octo_casadi.optimal_control.reduced_space import ReducedProblem

    task = Task("hold", 0.2, hold=0.05)
    tr = CollocationTranscription(task, damped_params(), grid=ControlGrid(2), mesh=1)
    rng = np.random.default_rng(7)
    a = rng.uniform(0.2, 0.5, size=(tr.n_controls, N))
    w0 = tr.initial_guess(a)
    problem = ReducedProblem(tr, w0, e_ref=1.0)
    u = w0[: problem.n_u].copy()
    entry = problem.derivatives(problem.at(u))
    assert entry["ok"] and entry["dg"].shape == (len(problem.lbt), problem.n_u)
    step = 1e-5
    for j in (0, 5, problem.n_u - 1):
        du = np.zeros_like(u)
        du[j] = step
        fd = (problem.at(u + du)["g"] - problem.at(u - du)["g"]) / (2 * step)
        assert np.allclose(entry["dg"][:, j], fd, rtol=1e-3, atol=1e-5 * max(1.0, np.abs(fd).max())), j
    assert np.allclose(entry["df"], 2 * tr.dt * u)  # effort = dt sum a^2, controls ordered as w's


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--hessian-refresh", "0"], "--hessian-refresh"),
        (["--hessian-refresh", "3", "--method", "collocation"], "--hessian-refresh = 3 is for --method single"),
        (["--checkpoint", "FILE"], "--checkpoint = "),
        (["--hessian-secant-tol", "0.3", "--method", "single-shooting"], "--hessian-secant-tol = 0.3 needs"),
        (["--hessian-secant-tol", "-1", "--hessian-refresh", "3", "--method", "single-shooting"], "out of range"),
    ],
)
def test_cli_free_form_refuses_a_bad_refresh_or_checkpoint_in_one_line(extra, words, tmp_path, capsys):
    (tmp_path / "file").write_text("not a directory")
    extra = [str(tmp_path / "file") if x == "FILE" else x for x in extra]
    argv = ["free-form", "--target-time", "0.2", "--hold", "0.05", "--segments", str(N), "--no-progress"]
    with pytest.raises(SystemExit) as info:  # argparse's own refusals exit; the command's return 2
        raise SystemExit(main([*argv, *extra]))
    assert info.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], lines
