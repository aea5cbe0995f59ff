"""Minimal activation amplitude (octo_casadi.optimal_control.amplitude, .curve, .sensitivity, and
.reach_constraint: every solve below gives IPOPT the reach constraint through ReachConstraint).

CI-sized: a 4-segment arm at rtol 1e-5, the plain verification simulations on CasADi's
virtual machine. What could be wrong and is checked:

* the integrator's sensitivities of the reach measure against central finite differences;
* the answer is feasible (extended at T*), minimal (not extended just below) and certified by
  a 1e-6 bracket of plain simulations;
* a faster reach never needs less amplitude (monotone amplitude-time curve);
* unreachable and passively reached targets are reported as such, an IPOPT stop at its
  iteration limit is never reported as an optimum;
* the curve file is written after every point, resumes without recomputing, refuses other
  settings, and keeps finished points when interrupted;
* the CLI writes the documented JSON keys and exit statuses.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.cli import main
from octo_casadi.optimal_control import (
    AmplitudeOptions,
    AmplitudeProblem,
    AmplitudeResult,
    CurveFileError,
    ForwardReach,
    ReachTarget,
    amplitude_curve,
    effort,
    load_curve,
    reach_function,
    solve_free_form,
    straightness_function,
    wave_field,
)
from octo_casadi.optimal_control.certify import bracketed_amplitude
from tests.problems import small_params

N = 4
OPTIONS = oc.SolverOptions(rtol=1e-5, atol=1e-7)


@cache
def problem(target_time: float, free_ac_t: bool = False) -> AmplitudeProblem:
    return AmplitudeProblem(target_time, small_params(N), solver_options=OPTIONS, backend="vm", free_ac_t=free_ac_t)


@cache
def solved(target_time: float) -> AmplitudeResult:
    return problem(target_time).solve()


def test_straightness_function_matches_the_analysis_measure():
    traj = oc.simulate(small_params(N), oc.TravellingWave(ac_t=0.5), OPTIONS.replace(duration=0.3, backend="vm"))
    model = oc.build_arm_model(small_params(N))
    S = straightness_function(model)
    n = model.n_q
    for k in (0, len(traj.t) // 2, -1):
        q = np.hstack([traj.ventral[k, 1:], traj.dorsal[k, 1:]]).reshape(-1)  # per pair: x_v, y_v, x_d, y_d
        x = np.concatenate([q, np.zeros(n)])
        assert float(S(x)) == pytest.approx(oc.straightness(traj)[k], rel=1e-12)


def test_reach_gradient_matches_central_differences():
    p = problem(0.5)
    theta0 = np.array([0.04, 0.5])
    value, grad = p.gradient(*theta0)
    h = 2e-4
    fd = []
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        fd.append((p.gradient(*(theta0 + e))[0] - p.gradient(*(theta0 - e))[0]) / (2 * h))
    assert abs(grad[0]) > 1e-3  # a sensitive point, not the saturated plateau
    np.testing.assert_allclose(grad, fd, rtol=1e-3, atol=1e-6)  # measured 4.8e-5 and 1.0e-4 relative
    assert value == pytest.approx(p.straightness(*theta0), abs=1e-4)


@pytest.mark.parametrize("solver", ["idas", "cvodes"])
def test_compiled_variational_equations_match_casadi_sensitivities(solver):
    """The compiled augmented system (simplified Newton Jacobian) gives CasADi's own forward sensitivities."""
    if oc.codegen.find_compiler() is None:
        pytest.skip("no C compiler")
    p = problem(0.5)
    options = OPTIONS.replace(solver=solver)
    formulation = oc.build_formulation(p.model, oc.TravellingWave(ac_t=0.5), solver)
    theta = np.array([0.04, 0.5])
    compiled = ForwardReach(formulation, p.x0, 0.5, options, [0, 1], "compiled")(theta)
    vm = ForwardReach(formulation, p.x0, 0.5, options, [0, 1], "vm")(theta)
    reach = reach_function(formulation, p.x0, np.array([0.0, 0.5]), options, "forward")
    th = ca.MX.sym("th", 2)
    S = reach(th, ca.DM(0, 1))[0]
    ref = ca.Function("ref", [th], [S, ca.jacobian(S, th)])(theta)
    ref_grad = np.asarray(ref[1]).ravel()
    for value, grad in (compiled, vm):
        assert value == pytest.approx(float(ref[0]), abs=1e-6)
        np.testing.assert_allclose(grad, ref_grad, rtol=1e-4)


def test_auto_gradients_run_on_the_vm_and_a_later_problem_uses_the_library_built_meanwhile(tmp_path, monkeypatch):
    """backend 'auto', nothing cached: the gradient comes from the virtual machine with the compiled code's
    Newton matrix (CasADi's custom_jacobian) and equals the exact-Jacobian VM one; the library is built in
    the background (with that Newton Jacobian), and a later 'auto' gradient uses it."""
    import time

    if oc.codegen.find_compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("OCTO_CASADI_CACHE", str(tmp_path))
    p = problem(0.5)
    formulation = p.simulator.formulation
    theta = np.array([0.04, 0.5])
    first = ForwardReach(formulation, p.x0, 0.5, p.solver_options, [0], "auto")
    assert first.compiled is None
    value, grad = first(theta)
    exact = ForwardReach(formulation, p.x0, 0.5, p.solver_options, [0], "vm")(theta)
    assert value == pytest.approx(exact[0], abs=1e-7)
    np.testing.assert_allclose(grad, exact[1], rtol=1e-4)
    logs = list(tmp_path.glob("octo_arm_sens1_*.log"))
    assert len(logs) == 1  # one background build started
    deadline = time.monotonic() + 900
    while "ready" not in logs[0].read_text():
        assert time.monotonic() < deadline and "rror" not in logs[0].read_text(), logs[0].read_text()
        time.sleep(0.5)
    later = ForwardReach(formulation, p.x0, 0.5, p.solver_options, [0], "auto")
    assert later.compiled is not None and later.compiled.cached
    assert later(theta)[0] == pytest.approx(value, abs=1e-7)


def test_the_answer_says_when_its_motion_folds_the_thin_tip():
    """The 4-segment arm's 1 mm tip compartment turns inside out at a* (T* = 0.5 s); a* is still
    the model's answer, and says so; with a 3 mm tip the motion at its own a* is possible."""
    r = solved(0.5)
    assert r.status == "optimal"
    assert r.verification["physically_possible"] is False
    assert "compartment 3 is folded" in r.verification["impossible_state"] and "not physically possible" in r.message
    blunt = AmplitudeProblem(0.5, small_params(N, tip_width=0.003), solver_options=OPTIONS, backend="vm").solve()
    assert blunt.status == "optimal" and blunt.ac_a > r.ac_a  # the fold made the reach easier
    assert blunt.verification["physically_possible"] and blunt.verification["impossible_state"] is None


def test_minimal_amplitude_is_feasible_minimal_and_certified_by_a_bracket_of_plain_runs():
    r = solved(0.5)
    assert r.status == "optimal", r.message
    assert r.ipopt_status == "Solve_Succeeded"
    p = problem(0.5)
    assert p.straightness(r.ac_a) >= p.options.threshold
    assert p.straightness(r.ac_a - p.options.margin) < p.options.threshold
    assert r.verification["bracket_agrees"]
    lo, hi = r.verification["bracket"]
    assert 0 < hi - lo <= 1e-6 and r.verification["bracketed_ac_a"] == hi
    assert abs(hi - r.ac_a) <= p.options.verify_tolerance
    # the bracket holds on fresh simulations (a new problem: nothing cached), and an independent
    # root finder from the amplitude bounds finds the same a*
    fresh = AmplitudeProblem(0.5, small_params(N), solver_options=OPTIONS, backend="vm")
    assert fresh.straightness(lo) < fresh.options.threshold <= fresh.straightness(hi)
    assert bracketed_amplitude(fresh, xtol=1e-7)["ac_a"] == pytest.approx(hi, abs=1.1e-6)
    assert r.extension_time is not None and r.extension_time <= 0.5 + 1e-12
    assert 0.0 < r.ac_a < 1.0
    # bisection itself returns an extending amplitude with a non-extending one within its tolerance below
    b = p.bisect()
    assert p.extended(b) and not p.extended(b - p.options.verify_tolerance)


def test_faster_reach_needs_more_amplitude():
    times = (0.35, 0.5, 0.7)
    amps = [solved(t).ac_a for t in times]
    assert all(solved(t).status == "optimal" for t in times)
    assert amps[0] > amps[1] > amps[2]


def test_unreachable_target_is_reported_infeasible_with_the_closest_reach_time():
    r = problem(0.12).solve()
    assert r.status == "infeasible"
    assert r.ac_a is None and not r.ok
    assert r.closest_reach_time is None or r.closest_reach_time > 0.12
    assert "not reachable" in r.message and "ac_a = 1" in r.message
    assert r.iterations == 0


def test_target_reached_at_the_lower_bound_is_reported_passive():
    p = AmplitudeProblem(
        0.5, small_params(N), solver_options=OPTIONS, backend="vm", options=AmplitudeOptions(ac_a_min=0.5)
    )
    r = p.solve()
    assert r.status == "passive" and r.ac_a == 0.5 and r.ok
    assert r.extension_time is not None and r.extension_time <= 0.5


def test_iteration_limit_is_not_reported_as_an_optimum():
    p = AmplitudeProblem(
        0.5, small_params(N), solver_options=OPTIONS, backend="vm", options=AmplitudeOptions(max_iter=1)
    )
    r = p.solve(initial_guess=0.9)
    assert r.status == "solver_failed" and not r.ok
    assert "Maximum_Iterations_Exceeded" in r.ipopt_status
    assert "not an optimum" in r.message and "constraint violation" in r.message
    assert r.ac_a is not None and r.constraint_violation is not None


def test_free_travelling_time_does_not_need_more_amplitude():
    fixed = solved(0.5)
    free = problem(0.5, True).solve(initial_guess=fixed.ac_a)
    assert free.status in ("optimal", "not_verified"), free.message
    assert free.ac_a <= fixed.ac_a + 1e-3
    assert problem(0.5, True).options.ac_t_min <= free.ac_t <= problem(0.5, True).options.ac_t_max
    assert problem(0.5).straightness(free.ac_a, free.ac_t) >= 0.95 - 1e-6
    # at its optimal ac_t, the free problem's amplitude is the fixed problem's minimum for that ac_t
    at_optimum = AmplitudeProblem(0.5, small_params(N), solver_options=OPTIONS, backend="vm", ac_t=free.ac_t).solve(
        initial_guess=free.ac_a
    )
    assert at_optimum.status == "optimal", at_optimum.message
    assert free.ac_a == pytest.approx(at_optimum.ac_a, abs=2e-3)
    # and no neighbouring travelling time needs less amplitude (the optimum is one along a*(ac_t))
    opts = problem(0.5, True).options
    for step in (-0.1, 0.1):
        ac_t = free.ac_t + step
        if opts.ac_t_min <= ac_t <= opts.ac_t_max:
            near = AmplitudeProblem(0.5, small_params(N), solver_options=OPTIONS, backend="vm", ac_t=ac_t).solve()
            assert near.status == "optimal", near.message
            assert near.ac_a >= free.ac_a - 1e-3, (ac_t, near.ac_a, free.ac_a)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"target_time": -1.0}, "target_time"),
        ({"target_time": 0.5, "options": {"threshold": 1.5}}, "threshold"),
        ({"target_time": 0.5, "options": {"ac_a_min": 0.6, "ac_a_max": 0.5}}, "ac_a_min"),
        ({"target_time": 0.5, "ac_t": 0.0}, "ac_t"),
        ({"target_time": 0.5, "ac_t": 5.0, "free_ac_t": True}, "ac_t"),
    ],
)
def test_bad_problem_input_names_the_parameter(kwargs, name):
    kwargs = dict(kwargs)
    with pytest.raises(oc.ParameterError, match=name):
        if "options" in kwargs:
            kwargs["options"] = AmplitudeOptions(**kwargs["options"])
        AmplitudeProblem(params=small_params(N), backend="vm", **kwargs)


# ------------------------------------------------------------------ the curve file


def _fake_solve(calls):
    def solve(self, initial_guess=None, *, verify=True, keep_trajectory=True):
        calls.append(self.target_time)
        return AmplitudeResult("optimal", self.target_time, 1.0 / self.target_time / 10, self.wave.ac_t, 0.95)

    return solve


def test_curve_file_resumes_without_recomputing(tmp_path, monkeypatch):
    calls: list[float] = []
    monkeypatch.setattr(AmplitudeProblem, "solve", _fake_solve(calls))
    out = tmp_path / "curve.csv"
    args = dict(params=small_params(N), solver_options=OPTIONS, backend="vm", out=out, progress=False)
    amplitude_curve([0.4, 0.6], **args)
    assert calls == [0.4, 0.6]
    first = load_curve(out.with_name("curve.csv.json"))
    amplitude_curve([0.4, 0.5, 0.6], **args)
    assert calls == [0.4, 0.6, 0.5]  # only the new point
    data = load_curve(out.with_name("curve.csv.json"))
    assert [p["target_time"] for p in data["points"]] == [0.4, 0.5, 0.6]
    assert data["points"][0] == first["points"][0]
    rows = out.read_text().strip().splitlines()
    assert rows[0].startswith("target_time,status,ac_a,ac_t,extension_time") and len(rows) == 4


def test_curve_file_with_other_settings_is_refused_and_kept(tmp_path, monkeypatch):
    monkeypatch.setattr(AmplitudeProblem, "solve", _fake_solve([]))
    out = tmp_path / "curve.csv"
    amplitude_curve([0.4], small_params(N), solver_options=OPTIONS, backend="vm", out=out, progress=False)
    before = out.with_name("curve.csv.json").read_text()
    with pytest.raises(CurveFileError, match="other settings"):
        amplitude_curve([0.4], small_params(N), ac_t=1.0, solver_options=OPTIONS, backend="vm", out=out)
    assert out.with_name("curve.csv.json").read_text() == before


def test_interrupted_curve_keeps_finished_points(tmp_path, monkeypatch):
    calls: list[float] = []
    fake = _fake_solve(calls)

    def solve(self, *a, **k):
        if len(calls) == 1:
            calls.append(-1.0)
            raise KeyboardInterrupt
        return fake(self, *a, **k)

    monkeypatch.setattr(AmplitudeProblem, "solve", solve)
    out = tmp_path / "curve.csv"
    args = dict(params=small_params(N), solver_options=OPTIONS, backend="vm", out=out, progress=False)
    with pytest.raises(KeyboardInterrupt):
        amplitude_curve([0.4, 0.5, 0.6], **args)
    assert [p["target_time"] for p in load_curve(out.with_name("curve.csv.json"))["points"]] == [0.4]
    monkeypatch.setattr(AmplitudeProblem, "solve", fake)
    amplitude_curve([0.4, 0.5, 0.6], **args)
    assert calls == [0.4, -1.0, 0.5, 0.6]


def test_foreign_curve_file_is_refused(tmp_path):
    path = tmp_path / "c.csv.json"
    path.write_text('{"kind": "something else"}')
    with pytest.raises(CurveFileError, match="not an octo_casadi amplitude curve"):
        load_curve(path)


# ------------------------------------------------------------------ command line


def test_cli_optimize_writes_the_documented_json(tmp_path, capsys):
    out = tmp_path / "r.json"
    run = tmp_path / "r.npz"
    code = main(
        ["optimize", "--target-time", "0.5", "--segments", str(N), "--rtol", "1e-5", "--atol", "1e-7"]
        + ["--json", str(out), "--out", str(run)]
    )
    assert code == 0, capsys.readouterr().err
    data = json.loads(out.read_text())
    for key in ("status", "ac_a", "ac_t", "target_time", "extension_time", "iterations"):
        assert key in data
    assert data["status"] == "optimal" and data["target_time"] == 0.5
    assert data["ac_a"] == pytest.approx(solved(0.5).ac_a, abs=2e-3)
    traj = oc.Trajectory.load(run)
    assert traj.metadata["activation"]["wave"]["ac_a"] == pytest.approx(data["ac_a"])


def test_cli_optimize_reports_an_unreachable_target(capsys):
    code = main(["optimize", "--target-time", "0.12", "--segments", str(N), "--rtol", "1e-5", "--atol", "1e-7"])
    captured = capsys.readouterr()
    assert code == 3
    assert "infeasible" in captured.out and "not reachable" in captured.err
    assert "Traceback" not in captured.err


@pytest.mark.parametrize(
    "argv, name",
    [
        (["optimize", "--target-time", "-1"], "target_time"),
        (["optimize", "--target-time", "0.5", "--threshold", "2"], "threshold"),
        (["optimize", "--target-time", "0.5", "--ac-t", "0"], "ac_t"),
        (["amplitude-curve", "--from", "0.5", "--to", "0.4", "--out", "c.csv"], "--to"),
        (["amplitude-curve", "--from", "0.4", "--to", "0.5", "--points", "0", "--out", "c.csv"], "--points"),
    ],
)
def test_cli_bad_optimal_control_input_exits_2(argv, name, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert name in err and len(err.splitlines()) == 1


# ------------------------------------------------------------------ free-form activation


def test_free_form_adjoint_gradient_matches_central_differences():
    model = oc.build_arm_model(small_params(N))
    K, T = 3, 0.5
    times = np.arange(K) * T / K
    field = wave_field(oc.WaveParameters(ac_a=0.06, ac_t=T), times, T / K, N)
    command = oc.PiecewiseConstantActivation(times, field)
    formulation = oc.build_formulation(model, command, "idas")
    x0 = np.concatenate([model.q0, np.zeros(model.n_q)])
    reach = reach_function(formulation, x0, np.append(times, T), OPTIONS.replace(duration=T), "reverse")
    U = ca.MX.sym("U", N, K)
    S = reach(ca.DM(0, 1), U)[0]
    grad = np.asarray(ca.Function("g", [U], [ca.gradient(S, ca.vec(U))])(field.T)).ravel()
    # the reference: central differences of a far tighter integration, so that the comparison
    # measures the adjoint's error rather than the differences' (measured: 1.4e-5 relative)
    tight = reach_function(formulation, x0, np.append(times, T), oc.SolverOptions(rtol=1e-11, atol=1e-13, duration=T))
    h = 1e-5
    fd = np.zeros(N * K)
    for j in range(N * K):
        e = np.zeros(N * K)
        e[j] = h
        E = e.reshape(K, N).T
        fd[j] = (float(tight(ca.DM(0, 1), field.T + E)[0]) - float(tight(ca.DM(0, 1), field.T - E)[0])) / (2 * h)
    assert np.linalg.norm(grad - fd) <= 2e-4 * np.linalg.norm(fd)


def test_free_form_lowers_the_effort_of_the_wave_and_reports_honestly():
    wave = solved(0.5)
    result = solve_free_form(
        0.5,
        small_params(N),
        intervals=3,
        wave=oc.WaveParameters(ac_a=wave.ac_a * 1.2, ac_t=wave.ac_t),
        solver_options=OPTIONS,
        options=AmplitudeOptions(max_iter=12),
    )
    assert result.activation.shape == (3, N)
    assert np.all((result.activation >= 0) & (result.activation <= 1))
    assert result.effort == pytest.approx(effort(result.activation, 0.5 / 3))
    assert result.effort < 0.9 * result.wave_effort
    assert result.status in ("optimal", "acceptable", "feasible"), result.message
    assert (result.status == "optimal") == (result.ipopt_status == "Solve_Succeeded")
    # what is returned is extended, checked on an independent plain simulation of the field
    check = oc.simulate(
        small_params(N), oc.PiecewiseConstantActivation(result.times, result.activation), OPTIONS.replace(duration=0.5)
    )
    assert oc.straightness(check)[-1] >= 0.95
    if result.status == "feasible":
        assert "Not certified optimal" in result.message


@pytest.mark.slow
def test_interrupted_amplitude_curve_process_resumes(tmp_path):
    """Ctrl-C (SIGINT) to a real `octo-arm amplitude-curve` keeps the finished points; the rerun completes them."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "c.csv"
    argv = [sys.executable, "-m", "octo_casadi.cli", "amplitude-curve", "--from", "0.4", "--to", "0.6"]
    argv += ["--points", "3", "--segments", str(N), "--rtol", "1e-5", "--atol", "1e-7", "--out", str(out)]
    argv += ["--no-progress"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    json_path = out.with_name("c.csv.json")
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if json_path.exists() and len(load_curve(json_path)["points"]) >= 1:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    kept = load_curve(json_path)["points"]
    # Ctrl-C must stop the curve (CasADi reports it to IPOPT as a failed evaluation, which
    # IPOPT alone would answer by going on)
    assert proc.returncode == 130, err[-2000:]
    assert "run the same command again to resume" in err and "Traceback" not in err
    assert 1 <= len(kept) < 3
    done = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    final = load_curve(json_path)["points"]
    assert [p["target_time"] for p in final] == [0.4, 0.5, 0.6]
    assert final[0] == kept[0]  # not recomputed


def test_config_file_sets_the_optimal_control_options(tmp_path):
    from octo_casadi.config import ConfigError, load_config

    path = tmp_path / "opt.toml"
    path.write_text("[optimize]\nthreshold = 0.9\nac_t_ratio = 0.8\n[geometry]\nn_segments = 4\n")
    cfg = load_config(path)
    assert cfg.optimize == AmplitudeOptions(threshold=0.9, ac_t_ratio=0.8)
    path.write_text("[optimize]\nthreshhold = 0.9\n")
    with pytest.raises(ConfigError, match="threshhold"):
        load_config(path)
    path.write_text("[optimize]\nthreshold = 1.5\n")
    with pytest.raises(ConfigError, match="threshold = 1.5"):
        load_config(path)


def test_documented_curve_commands_resume_the_committed_curves():
    """Every `octo-arm amplitude-curve ... --out docs/optimal_control/X.csv` in docs/optimal_control.md
    has the settings of the committed X.csv.json, so that command resumes it instead of refusing it
    (a changed solver default must come with rerun curves)."""
    import re
    import shlex

    from octo_casadi.cli import amplitude_setup, build_parser
    from octo_casadi.optimal_control.curve import curve_settings, settings_match

    root = Path(__file__).resolve().parents[2]
    text = (root / "docs" / "optimal_control.md").read_text().replace("\\\n", " ")
    commands = re.findall(r"octo-arm amplitude-curve [^\n`]*--out docs/optimal_control/[^\n`]*", text)
    assert len(commands) == 4
    for command in commands:
        args = build_parser().parse_args(shlex.split(command)[1:])
        cfg, target, options = amplitude_setup(args)
        settings = curve_settings(target, cfg.solver, options)
        stored = load_curve(root / f"{args.out}.json")
        assert settings_match(stored, settings), f"{args.out} was computed with other settings than: {command}"


def test_a_parameter_added_later_keeps_old_curves_resumable_only_at_its_earlier_value():
    """A curve file written before drag.radius existed was computed with 'current', today's default:
    it resumes. One written before solver.state_order existed was computed in the model's order,
    not today's default: it is refused (parameters.ADDED_LATER)."""
    from dataclasses import asdict

    from octo_casadi.optimal_control.curve import curve_settings, settings_digest, settings_match

    target = ReachTarget(1.0)
    settings = json.loads(json.dumps(curve_settings(target, oc.SolverOptions(), AmplitudeOptions())))
    old = json.loads(json.dumps(settings))
    del old["params"]["drag"]["radius"]
    assert settings_match({"settings": old, "digest": settings_digest(old)}, settings)
    relaxed_arm = oc.ArmParameters(drag=oc.DragParameters(radius="relaxed"))
    relaxed = curve_settings(target.replace(params=relaxed_arm), oc.SolverOptions(), AmplitudeOptions())
    assert not settings_match({"settings": old}, relaxed)
    older = json.loads(json.dumps(settings))
    del older["solver"]["state_order"]
    assert not settings_match({"settings": older}, settings)
    model_order = curve_settings(target, oc.SolverOptions(state_order="model"), AmplitudeOptions())
    assert settings_match({"settings": older}, model_order)
    assert asdict(oc.SolverOptions())["state_order"] == "nested_dissection"
