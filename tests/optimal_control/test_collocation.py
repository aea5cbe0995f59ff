"""Radau IIA collocation of the free-form task (octo_casadi.optimal_control.collocation, its warm starts
in .warm_start: WarmStarting, and the continuation over meshes in .mesh_continuation).

No IPOPT here (a solve takes minutes on the 4-segment arm; docs/optimal_control.md). What could
be wrong and is checked:

* the Radau IIA differentiation matrix differentiates polynomials of the method's degree exactly;
* the collocation equations are those of the simulated arm: a plain simulation sampled at the
  collocation points satisfies the constraints (position level at mesh points, velocity form
  inside) and, away from the boundary layer after a control switch, the dynamics;
* the hold constraints sit at the mesh points of the window and their sign follows S.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.optimal_control import ControlGrid, Task, field_effort
from octo_casadi.optimal_control.collocation import (
    CollocationSolution,
    CollocationTranscription,
    graded_mesh_times,
    radau_matrices,
)
from octo_casadi.optimal_control.free_form_task import wave_field_on
from octo_casadi.optimal_control.mesh_continuation import refinement_path
from tests.problems import small_params

N = 4


@pytest.mark.parametrize("degree", [3, 4])
def test_radau_matrix_differentiates_polynomials_exactly(degree):
    tau, C = radau_matrices(degree)
    assert tau[-1] == pytest.approx(1.0)  # Radau IIA: the last point is the interval's end
    for p in range(degree + 1):
        values = tau**p
        exact = p * tau[1:] ** (p - 1) if p else np.zeros(degree)
        assert np.allclose(values @ C, exact, atol=1e-10)


@cache
def sampled_residuals(mesh: int, constraints: str = "mixed") -> tuple[np.ndarray, np.ndarray]:
    """Scaled dynamics residuals per mesh interval (N,) and the constraint rows (N, d, rows per
    point) of a plain simulation sampled at the collocation points."""
    task = Task("hold", 0.2, hold=0.05)
    tr = CollocationTranscription(
        task, small_params(N), grid=ControlGrid(2), mesh=mesh, constraints=constraints, models=shared_models
    )
    a = wave_field_on(oc.WaveParameters(ac_a=0.2, ac_t=0.2), tr.t_grid, N)
    w0 = tr.initial_guess(a, rtol=1e-10)
    w, J, g, lbg, ubg, lbx, ubx, n_eq, _ = tr.build_nlp(0.0)
    gv = np.asarray(ca.Function("g", [w], [g])(w0)).ravel()
    n_dyn = tr.nx * tr.degree * tr.N
    dyn = np.abs(gv[:n_dyn].reshape(tr.N, tr.degree * tr.nx)).max(axis=1)
    return dyn, gv[n_dyn:n_eq].reshape(tr.N, tr.degree, tr.nz)


shared_models: dict = {}


def residuals(mesh: int) -> tuple[np.ndarray, float, float]:
    """Scaled dynamics residuals per mesh interval, and the largest velocity-form and position-level
    constraint residuals, of a plain simulation sampled at the collocation points (mixed form)."""
    dyn, alg = sampled_residuals(mesh)
    return dyn, float(np.abs(alg[:, :-1]).max()), float(np.abs(alg[:, -1]).max())


def test_simulated_arm_satisfies_the_collocation_equations():
    dyn, vel, pos = residuals(8)
    # the constraints, in their velocity form at the interior points and at position level at the
    # mesh points, hold on the simulated arm to its drift control (relative to the areas)
    assert vel < 1e-6 and pos < 1e-6
    # the dynamics: large in the boundary layer after a switch of the controls, where the arm's fast
    # modes ring (measured: from rest, through all of the first 0.1 s), small once it has decayed
    per_control = dyn.reshape(-1, 8)
    assert np.all(per_control[1:, -1] < 0.05 * per_control[1:, 0]), per_control


@pytest.mark.parametrize("constraints", ["index3", "ggl"])
def test_simulated_arm_satisfies_each_constraint_form_at_every_collocation_point(constraints):
    dyn, alg = sampled_residuals(8, constraints)
    # index3: s(q) = s_c at every point; ggl: that (rows 0..n-1) and G v = 0 (rows n..2n-1) at every
    # point; the simulated arm meets both to its drift control (relative to the areas)
    assert alg.shape[-1] == (2 * N if constraints == "ggl" else N)
    assert np.abs(alg).max() < 1e-6
    # the start has mu = 0, so the dynamics rows are the mixed form's, boundary layers and all
    dyn_mixed, _ = sampled_residuals(8)
    assert np.allclose(dyn, dyn_mixed, rtol=1e-9, atol=1e-12) and dyn.max() > 1e-3


def test_unknown_constraint_form_is_refused_by_name():
    with pytest.raises(oc.ParameterError, match="constraints = 'index2'"):
        CollocationTranscription(
            Task("hold", 0.2, hold=0.05), small_params(N), grid=ControlGrid(2), constraints="index2"
        )


def test_hold_constraints_are_at_the_window_mesh_points_and_follow_the_straightness():
    task = Task("hold", 0.2, hold=0.1)
    tr = CollocationTranscription(task, small_params(N), grid=ControlGrid(2), mesh=2)
    model = tr.model(0.0)
    X_end = ca.MX.sym("X", tr.nx, tr.N)
    g, lb, ub = tr.task_constraints(model, X_end)
    in_window = [k for k in range(1, tr.N + 1) if 0.2 - 1e-9 <= tr.mesh_times[k] <= 0.3 + 1e-9]
    assert g.numel() == len(in_window) == 3
    straight = np.concatenate([model.q0, np.zeros(model.n_q)])
    S = float(oc.optimal_control.straightness_function(model)(straight))
    value = np.asarray(ca.Function("g", [X_end], [g])(np.tile((straight / tr.xscale)[:, None], (1, tr.N)))).ravel()
    assert np.allclose(value, (S - 0.95) / 0.05)
    assert np.all(lb == 0) and np.all(np.isinf(ub))


def test_refinement_path_halves_the_mesh_down_to_the_coarsest():
    assert refinement_path(12) == (3, 6, 12)
    assert refinement_path(8) == (4, 8)
    assert refinement_path(3) == (3,)
    assert refinement_path(24, coarsest=6) == (6, 12, 24)


def _fake_solution(tr: CollocationTranscription, w: np.ndarray, seed: int = 0) -> CollocationSolution:
    rng = np.random.default_rng(seed)
    _, _, g, *_ = tr.build_nlp(0.0)
    return CollocationSolution(
        ipopt_status="Solve_Succeeded",
        t_grid=tr.t_grid,
        activation=tr.field_of(w),
        effort=1.0,
        iterations=0,
        mesh_times=tr.mesh_times,
        mesh_states=tr.mesh_states(w),
        kkt_error=0.0,
        constraint_violation=0.0,
        w=w,
        lam_g=rng.normal(size=g.numel()),
        lam_x=rng.normal(size=len(w)),
        objective_scale=2.0,
        pressure_scale=tr.pscale,
    )


@pytest.mark.parametrize("constraints", ["mixed", "ggl"])
def test_warm_start_onto_a_doubled_mesh_carries_polynomial_states_and_scales_the_multipliers(constraints):
    coarse, fine = (
        CollocationTranscription(
            Task("hold", 0.2, hold=0.05),
            small_params(N),
            grid=ControlGrid(2),
            mesh=m,
            constraints=constraints,
            models=shared_models,
        )
        for m in (2, 4)
    )
    a = wave_field_on(oc.WaveParameters(ac_a=0.2, ac_t=0.2), coarse.t_grid, N)
    w = coarse.initial_guess(a)
    # states that are a cubic in time through the initial state (degree 3: the collocation
    # polynomial represents them exactly) and pressures that are a quadratic
    x0 = coarse.initial_state() / coarse.xscale
    rng = np.random.default_rng(1)
    c1, c3, p0, p2 = (rng.normal(size=k) for k in (coarse.nx, coarse.nx, coarse.nz, coarse.nz))

    def states(t):
        return x0[:, None] + np.outer(c1, t) + np.outer(c3, t**3)

    def pressures(t):
        return p0[:, None] + np.outer(p2, t**2)

    n_u = N * coarse.n_controls
    tc = coarse.collocation_times()
    w = np.concatenate([w[:n_u], states(tc).ravel(order="F"), pressures(tc).ravel(order="F")])
    sol = _fake_solution(coarse, w)
    warm = fine.warm_start_from(coarse, sol, project=False)
    tf = fine.collocation_times()
    nX = fine.nx * fine.degree * fine.N
    assert np.allclose(warm.w[:n_u], w[:n_u])
    assert np.allclose(warm.w[n_u : n_u + nX], states(tf).ravel(order="F"), atol=1e-10)
    assert np.allclose(warm.w[n_u + nX :], pressures(tf).ravel(order="F"), atol=1e-10)
    # dynamics multipliers ~ adjoint x step: each fine interval takes its coarse one's, halved
    d, nx = coarse.degree, coarse.nx
    lam_c = sol.lam_g[: nx * d * coarse.N].reshape(coarse.N, d, nx)
    lam_f = warm.lam_g[: nx * d * fine.N].reshape(fine.N, d, nx)
    assert np.allclose(lam_f[0::2], 0.5 * lam_c) and np.allclose(lam_f[1::2], 0.5 * lam_c)
    # task rows: kept on the coarse mesh points, zero on the new ones
    t_c, t_f = coarse.task_row_times(), fine.task_row_times()
    lam_task_c, lam_task_f = sol.lam_g[-len(t_c) :], warm.lam_g[-len(t_f) :]
    for t, lam in zip(t_f, lam_task_f, strict=True):
        hit = np.flatnonzero(np.isclose(t_c, t))
        assert lam == (lam_task_c[hit[0]] if hit.size else 0.0)
    assert np.allclose(warm.lam_x[:n_u], sol.lam_x[:n_u]) and not np.any(warm.lam_x[n_u:])
    assert warm.objective_scale == 2.0


def test_march_solves_the_collocation_equations_interval_by_interval_and_keeps_the_controls():
    task = Task("hold", 0.2, hold=0.05)
    # mesh 8: the march of Newton by CasADi's rootfinder and a KINSOL line search failed here on
    # mesh interval 3 (measured); plain Newton with the continuation in the step solves it
    tr = CollocationTranscription(task, small_params(N), grid=ControlGrid(2), mesh=8, models=shared_models)
    a = wave_field_on(oc.WaveParameters(ac_a=0.2, ac_t=0.2), tr.t_grid, N)
    w_sim = tr.initial_guess(a)
    w_m, status = tr.march(w_sim)
    assert status == "Solve_Succeeded"
    w, J, g, lbg, ubg, lbx, ubx, n_eq, _ = tr.build_nlp(0.0)
    g_of = ca.Function("g", [w], [g[:n_eq]])
    # the sampled simulation misses the equations in the boundary layers; the march meets them all
    assert np.abs(np.asarray(g_of(w_sim))).max() > 1e-4
    assert np.abs(np.asarray(g_of(w_m))).max() < 1e-7
    n_u = tr.n * tr.n_controls
    assert np.array_equal(w_m[:n_u], w_sim[:n_u])
    # and it is the simulated motion, to the scheme's error (positions, relative to L)
    nq = tr.nx // 2
    assert np.abs(tr.mesh_states(w_m)[:, :nq] - tr.mesh_states(w_sim)[:, :nq]).max() / tr.L < 1e-2


def test_every_constraint_form_marches_the_coarse_mesh_and_they_agree():
    """The small arm's wave on 4 mesh intervals per control interval (h = 25 ms): Newton from the
    sampled simulation fails on the mixed form's first interval, and the continuation in the step
    solves it (measured); the three forms' discrete trajectories agree to the scheme's error."""
    task = Task("hold", 0.2, hold=0.05)
    states = {}
    for form in ("mixed", "index3", "ggl"):
        tr = CollocationTranscription(
            task, small_params(N), grid=ControlGrid(2), mesh=4, constraints=form, models=shared_models
        )
        a = wave_field_on(oc.WaveParameters(ac_a=0.2, ac_t=0.2), tr.t_grid, N)
        w_sim = tr.initial_guess(a)
        w_m, status = tr.march(w_sim)
        assert status == "Solve_Succeeded"
        if form == "mixed":
            assert tr.march_continued == [0]
        w, J, g, lbg, ubg, lbx, ubx, n_eq, _ = tr.build_nlp(0.0)
        assert np.abs(np.asarray(ca.Function("g", [w], [g[:n_eq]])(w_m))).max() < 1e-7
        states[form] = tr.mesh_states(w_m)[:, : tr.nx // 2]
        sim = tr.mesh_states(w_sim)[:, : tr.nx // 2]
        assert np.abs(states[form] - sim).max() / tr.L < 1e-2  # the scheme's error on h = 25 ms (2.3e-3)
    assert np.abs(states["index3"] - states["ggl"]).max() / tr.L < 1e-3
    assert np.abs(states["mixed"] - states["ggl"]).max() / tr.L < 2e-3  # measured 1.2e-3


def test_graded_mesh_is_fine_after_each_switch_and_over_the_hold():
    t_grid = np.array([0.0, 0.1, 0.2, 0.3])  # two control intervals and the hold's
    times = graded_mesh_times(t_grid, 4, 3, 1, fine_after=0.2)
    steps = np.diff(times)
    assert times[0] == 0.0 and times[-1] == pytest.approx(0.3)
    assert all(np.min(np.abs(times - t)) < 1e-12 for t in t_grid)
    # per control interval: 3 fine steps of 25/3 ms then 3 of 25 ms; the hold's interval all fine
    assert np.allclose(steps[:6], [0.025 / 3] * 3 + [0.025] * 3)
    assert np.allclose(steps[6:12], steps[:6])
    assert np.allclose(steps[12:], 0.025 / 3) and len(steps[12:]) == 12
    with pytest.raises(oc.ParameterError, match="fine = 0"):
        graded_mesh_times(t_grid, 4, 0, 1)


def test_graded_mesh_transcription_marches_the_simulated_arm_and_carries_a_warm_start():
    task = Task("hold", 0.2, hold=0.05)
    coarse = CollocationTranscription(task, small_params(N), grid=ControlGrid(2), mesh=4, models=shared_models)
    times = graded_mesh_times(coarse.t_grid, 4, 4, 2, fine_after=0.2)
    fine = CollocationTranscription(
        task, small_params(N), grid=ControlGrid(2), mesh=4, mesh_times=times, models=shared_models
    )
    assert fine.h == pytest.approx(0.1 / 16) and fine.N == 2 * (2 * 4 + 2) + 16
    assert np.array_equal(fine.control_of, np.repeat([0, 1, 2], [10, 10, 16]))
    a = wave_field_on(oc.WaveParameters(ac_a=0.2, ac_t=0.2), fine.t_grid, N)
    w_sim = fine.initial_guess(a)
    # the hold rows sit on the window's mesh points, every one fine
    assert np.allclose(fine.task_row_times(), 0.2 + 0.1 / 16 * np.arange(9))
    w_m, status = fine.march(w_sim)
    assert status == "Solve_Succeeded"
    w, J, g, lbg, ubg, lbx, ubx, n_eq, _ = fine.build_nlp(0.0)
    assert np.abs(np.asarray(ca.Function("g", [w], [g[:n_eq]])(w_m))).max() < 1e-7
    nq = fine.nx // 2
    assert np.abs(fine.mesh_states(w_m)[:, :nq] - fine.mesh_states(w_sim)[:, :nq]).max() / fine.L < 1e-2
    # a uniform mesh's polynomial states carry onto the graded one exactly, and each fine
    # multiplier is its coarse interval's times the ratio of the steps
    x0 = coarse.initial_state() / coarse.xscale
    c1 = np.random.default_rng(2).normal(size=coarse.nx)
    n_u = N * coarse.n_controls
    tc, tf = coarse.collocation_times(), fine.collocation_times()
    w_c = np.concatenate([a.ravel(), (x0[:, None] + np.outer(c1, tc**2)).ravel(order="F"), np.ones(N * len(tc))])
    sol = _fake_solution(coarse, w_c)
    warm = fine.warm_start_from(coarse, sol, project=False)
    nX = fine.nx * fine.degree * fine.N
    assert np.allclose(warm.w[n_u : n_u + nX], (x0[:, None] + np.outer(c1, tf**2)).ravel(order="F"), atol=1e-10)
    d, nx = coarse.degree, coarse.nx
    lam_c = sol.lam_g[: nx * d * coarse.N].reshape(coarse.N, d, nx)
    lam_f = warm.lam_g[: nx * d * fine.N].reshape(fine.N, d, nx)
    assert np.allclose(lam_f[0], 0.25 * lam_c[0]) and np.allclose(lam_f[4], 0.25 * lam_c[1])
    assert np.allclose(lam_f[8], lam_c[2]) and np.allclose(lam_f[9], lam_c[3])


def test_estimated_multipliers_make_the_lagrangian_stationary_in_the_states_with_the_bounds_signs():
    task = Task("hold", 0.2, hold=0.05)
    tr = CollocationTranscription(
        task, small_params(N), grid=ControlGrid(2), mesh=4, constraints="index3", models=shared_models
    )
    a = wave_field_on(oc.WaveParameters(ac_a=0.2, ac_t=0.2), tr.t_grid, N)
    w, status = tr.march(tr.initial_guess(a))
    assert status == "Solve_Succeeded"
    wv, J, g, lbg, ubg, lbx, ubx, n_eq, _ = tr.build_nlp(0.0)
    lam_g, lam_x = tr.estimated_multipliers(w, 0.1, active_margin=1e3)  # every hold row may be active
    grad_fn = ca.Function("L", [wv], [ca.gradient(J / 0.1, wv), ca.jacobian(g, wv)])
    grad, jac = (np.asarray(v) for v in grad_fn(w))
    dL = grad.ravel() + jac.T @ lam_g + lam_x
    n_u = tr.n * tr.n_controls
    assert np.abs(dL[n_u:]).max() < 1e-8 * max(1.0, np.abs(lam_g).max())  # the discrete adjoint
    # hold rows are lower bounds (g >= 0): CasADi's multipliers are <= 0 there, and only controls
    # at 0 may carry a bound multiplier (<= 0)
    assert np.all(lam_g[n_eq:] <= 0) and np.any(lam_g[n_eq:] < 0)
    assert np.all(lam_x[n_u:] == 0) and np.all(lam_x[:n_u] <= 0)
    assert np.all(lam_x[:n_u][w[:n_u] > 1e-6] == 0)
    # least squares: the controls' residual is at most the objective gradient's own size
    assert np.linalg.norm(dL[:n_u]) <= np.linalg.norm(grad.ravel()[:n_u]) + 1e-12


def test_verification_compares_every_mesh_state_when_the_controls_outlast_the_window():
    """The CI hold task's controls run to 0.3 s, past its window's end (0.25 s, no report_extra):
    the plain simulation must cover the mesh's last point, or the comparison ran off its end."""
    from octo_casadi.optimal_control.verification import verify_field

    task = Task("hold", 0.2, hold=0.05, report_extra=0.0)
    tr = CollocationTranscription(task, small_params(N), grid=ControlGrid(2), mesh=4, models=shared_models)
    assert tr.mesh_times[-1] > task.horizon + 1e-9
    a = wave_field_on(oc.WaveParameters(ac_a=0.2, ac_t=0.2), tr.t_grid, N)
    w = tr.initial_guess(a)  # the plain simulation sampled on the mesh: its own states
    check, traj = verify_field(
        task, tr.model(0.0), tr.t_grid, a, step=tr.h, mesh_times=tr.mesh_times, mesh_states=tr.mesh_states(w)
    )
    assert traj.t[-1] == pytest.approx(tr.mesh_times[-1])
    assert check["state_difference"] < 1e-6 and check["straightness_difference"] < 1e-6, check
    # and a wrong state at the last mesh point, after the window, is seen
    wrong = tr.mesh_states(w).copy()
    wrong[-1, 0] += 0.01 * tr.L
    check, _ = verify_field(task, tr.model(0.0), tr.t_grid, a, step=tr.h, mesh_times=tr.mesh_times, mesh_states=wrong)
    assert check["state_difference"] == pytest.approx(0.01, rel=1e-3) and not check["reproduced"]


CI_TASK = Task("hold", 0.2, hold=0.05, report_extra=0.0)
"""The CI hold task (4 segments, two control intervals of 0.1 s and one held), which single shooting certifies."""
CI_MESH = 32
"""h = 3.125 ms: measured, the least mesh of 8, 16, 32, 64 on which the plain simulation reproduces the optimum's
states (the single-shooting field marched: 6.5e-3, 3.5e-3, 2.5e-4, 2.3e-5 L)."""


@pytest.mark.slow
def test_collocation_optimum_of_the_ci_task_is_converged_and_reproduced_by_the_plain_simulator():
    """The reduced-space route on M = 32 from the least wave on the grid (brentq, as ``solve_task``'s
    start; measured: SLSQP converged in 78 iterations, where from the wave ac_a = 0.4 it stopped at
    its 100): IPOPT on the full NLP accepts the point at tol 1e-6 and constraint violation 1e-8, the
    plain simulation at rtol 1e-8 does the task and reproduces the NLP's S and states, and the reduced
    Hessian is positive definite. (The mesh check and the three starts: the certification test below.)"""
    from octo_casadi.optimal_control.reduced_space import ReducedSpaceCollocation
    from octo_casadi.optimal_control.verification import verify_field, wave_reference

    rs = ReducedSpaceCollocation(CI_TASK, small_params(N), grid=ControlGrid(2), mesh=CI_MESH, models=shared_models)
    start = wave_reference(CI_TASK, rs.model(0.0), rs.t_grid, rs.h)["field"]
    sol = rs.solve(start, max_iter=60)
    assert sol.ipopt_status == "Solve_Succeeded", (sol.ipopt_status, rs.reduced)
    assert sol.kkt_error < 1e-6 and sol.constraint_violation < 1e-8
    assert sol.reduced_hessian_min_eig is not None and sol.reduced_hessian_min_eig > 0
    check, _ = verify_field(
        CI_TASK, rs.model(0.0), rs.t_grid, sol.activation, step=rs.h, mesh_times=sol.mesh_times,
        mesh_states=sol.mesh_states,
    )  # fmt: skip
    assert check["satisfied"], check
    assert check["straightness_difference"] <= 1e-4 and check["state_difference"] <= 1e-3, check
    assert sol.effort < 0.5 * field_effort(rs.t_grid, start)  # not the start returned


@cache
def ci_collocation_result():
    """``solve_task`` by collocation on the CI task: three starts, the mesh check on M = 64."""
    from octo_casadi.optimal_control.free_form_task import solve_task

    return solve_task(
        CI_TASK, small_params(N), method="collocation", grid=ControlGrid(2), mesh=CI_MESH,
        continuation="reduced-space", smoothing=(0.0,), max_iter=60,
    )  # fmt: skip


@pytest.mark.slow
def test_collocation_certifies_the_ci_hold_optimum_and_agrees_with_single_shooting():
    """Every certification item (IPOPT Solve_Succeeded, the plain simulation doing the task and
    reproducing the NLP, the doubled mesh within 1%, the reduced Hessian positive definite, at or
    below the least wave, three starts), and the effort within 1% of single shooting's certified
    optimum of the same task (another transcription: the integrator's states, mesh M = 1)."""
    from tests.optimal_control.test_shooting import ci_single_shooting_solution

    res = ci_collocation_result()
    cert = res.certification
    assert cert["certified"] and res.status == "optimal", cert
    assert res.kkt_error < 1e-6 and res.constraint_violation < 1e-8
    assert cert["straightness_difference"] <= 1e-4 and cert["state_difference_in_L"] <= 1e-3, cert
    assert res.mesh_change is not None and res.mesh_change < 0.01, cert["mesh_doubled"]
    assert res.reduced_hessian_min_eig > 0
    for r in (r for r in res.starts if r["ipopt_status"] != "error"):  # each start says what its SQP did
        sqp = r["reduced_space"]
        assert sqp["sqp_iterations"] >= 1 and 0 < sqp["wall_time"] <= r["wall_time"], r
    _, _, shooting = ci_single_shooting_solution()
    assert shooting.ipopt_status == "Solve_Succeeded"
    assert abs(res.effort - shooting.effort) <= 0.01 * shooting.effort, (res.effort, shooting.effort)
