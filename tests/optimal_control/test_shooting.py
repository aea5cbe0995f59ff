"""Multiple and single shooting of the free-form task (octo_casadi.optimal_control.shooting).

CI-sized (4 segments, horizons of 0.1-0.3 s). What could be wrong and is checked:

* the interval map's Jacobians A = dx(h)/dx(0) and B = dx(h)/du from the compiled forward
  variational equations are those of the integrated arm (central differences of the plain
  interval map);
* the NLP's constraint Jacobian (state scaling, the block-diagonal Jacobian of the mapped
  intervals through ``custom_jacobian``, single shooting's chained intervals) is that of its
  constraints (central differences);
* the start's mesh states are the plain simulator's;
* single shooting's Hessian (forward differences of the exact adjoint gradient, assembled block
  by block from restarted chains, all in one mapped call) is that of its Lagrangian, also with the
  looser adjoint tolerance IPOPT steps with, and so is multiple shooting's (one block per mesh
  interval, the task rows' symbolic Hessian, the effort's);
* (slow) single shooting with it certifies the CI hold optimum, which the plain simulator
  reproduces and whose effort is below the least wave's; multiple shooting with its own converges
  (Solve_Succeeded) to the same effort and reduced-Hessian eigenvalue; (slow) ``solve_task``
  certifies it by single shooting from all three starts, which reach the same minimum, with the
  mesh check passed;
* a failed interval integration leaves out only its block of multiple shooting's Hessian;
* Ctrl-C during a later start keeps the best verified earlier one (``solve_task``).
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.optimal_control import ControlGrid, Task
from octo_casadi.optimal_control.free_form_task import verify_field, wave_field_on
from octo_casadi.optimal_control.shooting import ShootingTranscription
from tests.problems import small_params

N = 4


@cache
def transcription(multiple: bool = True) -> ShootingTranscription:
    task = Task("hold", 0.2, hold=0.05, report_extra=0.0)
    return ShootingTranscription(task, small_params(N), grid=ControlGrid(2), mesh=1, multiple=multiple)


def start_field(tr: ShootingTranscription) -> np.ndarray:
    return wave_field_on(oc.WaveParameters(ac_a=0.2, ac_t=0.2), tr.t_grid, N)


SMOOTH = 0.05
"""Force-velocity smoothing for the difference tests: central differences across the exact
model's corners (F_v at zero muscle velocity) would measure the corner, not the derivative.
Their steps are 1e-5 (scaled): a state moved off the area constraints is pulled back by the
simulator's stiff drift control, so larger steps measure that nonlinearity too."""


def test_interval_jacobians_match_central_differences():
    tr = transcription()
    interval = tr.interval(SMOOTH)
    a = start_field(tr)
    x = np.asarray(interval.step(tr.initial_state(), a[0])).ravel()  # a moving, bent arm
    u = a[1]
    xf, A, B = (np.asarray(v) for v in interval.sensitivity(x, u))
    assert np.allclose(xf.ravel(), np.asarray(interval.step(x, u)).ravel(), rtol=0, atol=1e-5 * tr.L)
    sc = tr.xscale
    A_fd = np.zeros_like(A)
    for j in range(x.size):
        d = np.zeros(x.size)
        d[j] = 1e-5 * sc[j]
        A_fd[:, j] = (np.asarray(interval.step(x + d, u)) - np.asarray(interval.step(x - d, u))).ravel() / (2 * d[j])
    B_fd = np.zeros_like(B)
    for j in range(N):
        d = np.zeros(N)
        d[j] = 1e-4
        B_fd[:, j] = (np.asarray(interval.step(x, u + d)) - np.asarray(interval.step(x, u - d))).ravel() / 2e-4
    # in the NLP's scaled units (q / L, v / (L / T*)), where the entries reach O(10-100)
    A_s, A_fd_s = A * sc[None, :] / sc[:, None], A_fd * sc[None, :] / sc[:, None]
    B_s, B_fd_s = B / sc[:, None], B_fd / sc[:, None]
    assert np.abs(A_s).max() > 1 and np.abs(B_s).max() > 0.1  # not a trivial map
    assert np.abs(A_s - A_fd_s).max() < 1e-3 * np.abs(A_s).max()
    assert np.abs(B_s - B_fd_s).max() < 1e-3 * np.abs(B_s).max()


@pytest.mark.parametrize("multiple", [True, False])
def test_nlp_constraint_jacobian_matches_central_differences(multiple):
    tr = transcription(multiple)
    nlp, n_eq, _ = tr.build_shooting(SMOOTH)
    w0 = tr.initial_guess_shooting(start_field(tr), SMOOTH)
    n_u = tr.n * tr.n_controls
    rng = np.random.default_rng(1)
    w0[n_u:] += 1e-3 * rng.standard_normal(w0.size - n_u)  # off the continuity conditions
    g = ca.Function("g", [nlp.w], [nlp.g])
    J = np.asarray(ca.Function("J", [nlp.w], [ca.jacobian(nlp.g, nlp.w)])(w0))
    J_fd = np.zeros_like(J)
    for j in range(w0.size):
        d = np.zeros(w0.size)
        d[j] = 1e-5
        J_fd[:, j] = (np.asarray(g(w0 + d)) - np.asarray(g(w0 - d))).ravel() / 2e-5
    assert n_eq == (tr.nx * tr.N if multiple else 0)
    assert np.abs(J - J_fd).max() < 2e-3 * np.abs(J).max()


def test_start_mesh_states_are_the_plain_simulators():
    tr = transcription()
    a = start_field(tr)
    w0 = tr.initial_guess_shooting(a, 0.0)
    _, _, mesh_fn = tr.build_shooting(0.0)
    states = np.vstack([tr.initial_state()[None, :], (np.asarray(mesh_fn(w0)) * tr.xscale[:, None]).T])
    check, _ = verify_field(
        tr.task, tr.model(0.0), tr.t_grid, a, step=tr.h, mesh_times=tr.mesh_times, mesh_states=states
    )
    assert check["state_difference"] < 1e-5 and check["straightness_difference"] < 1e-6
    assert check["reproduced"]


def test_ctrl_c_during_a_later_start_keeps_the_best_verified_one(monkeypatch):
    """Ctrl-C while the second start runs: the first start's verified field is the answer, the
    result says it was interrupted, and the later start and the mesh check are skipped."""
    import os
    import signal

    from octo_casadi.optimal_control import free_form_task, shooting
    from octo_casadi.optimal_control.collocation import CollocationSolution
    from octo_casadi.optimal_control.task import field_effort

    calls = []

    def solve(self, start_field, **kwargs):
        calls.append(start_field)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C during the second start
        w = self.initial_guess_shooting(start_field, 0.0)
        _, _, mesh_fn = self.build_shooting(0.0)
        states = np.vstack([self.initial_state()[None, :], (np.asarray(mesh_fn(w)) * self.xscale[:, None]).T])
        return CollocationSolution(
            ipopt_status="User_Requested_Stop",
            t_grid=self.t_grid,
            activation=np.asarray(start_field),
            effort=field_effort(self.t_grid, start_field),
            iterations=3,
            mesh_times=self.mesh_times,
            mesh_states=states,
            kkt_error=float("nan"),
            constraint_violation=0.0,
        )

    monkeypatch.setattr(shooting.ShootingTranscription, "solve", solve)
    task = Task("hold", 0.2, hold=0.05, report_extra=0.0)
    result = free_form_task.solve_task(
        task, small_params(N), method="multiple-shooting", grid=ControlGrid(2), mesh=1,
        starts=("wave", "pulse", "zero"), smoothing=(0.0,),
    )  # fmt: skip
    assert len(calls) == 2  # the third start never ran
    assert result.certification["interrupted"] is True
    assert result.starts[0]["start"] == "wave" and result.starts[0]["verified"]
    assert result.status == "feasible"  # a verified point of an interrupted IPOPT: an upper bound only
    assert np.array_equal(result.activation, calls[0])
    assert result.mesh_change is None and "interrupted" in result.message


@cache
def tiny_hold_solution():
    """Multiple shooting with L-BFGS of a 0.2 s reach held 0.05 s, from the least wave on its grid."""
    from octo_casadi.optimal_control.free_form_task import wave_reference

    tr = transcription()
    ref = wave_reference(tr.task, tr.model(0.0), tr.t_grid, tr.h, xtol=1e-4)
    return tr, ref, tr.solve(ref["field"], max_iter=100, hessian="limited-memory")


@pytest.mark.slow
def test_multiple_shooting_solve_is_reproduced_by_the_plain_simulator():
    """Measured (docs/optimal_control.md): 100 L-BFGS iterations end unconverged (constraint violation
    8.1e-4), yet the plain simulation reproduces the NLP's states within 2.5e-5 L and S within 1.2e-6."""
    tr, ref, sol = tiny_hold_solution()
    assert sol.constraint_violation < 1e-2, sol.ipopt_status
    check, _ = verify_field(
        tr.task, tr.model(0.0), tr.t_grid, sol.activation, step=tr.h, mesh_times=sol.mesh_times,
        mesh_states=sol.mesh_states,
    )  # fmt: skip
    # the NLP's mesh states are the integrator's: the plain simulator at rtol 1e-8 reproduces them
    assert check["straightness_difference"] < 1e-4 and check["state_difference"] < 1e-3, check
    assert sol.effort <= ref["effort"] * (1 + 1e-6)  # never worse than the feasible start


def _tip_task_solution(kind: str):
    """A point task at the least wave's own tip at T* (tolerance 1 cm), or a rest task with half
    of that wave's kinetic energy at T*, solved from that wave by single shooting with its exact
    Hessian (measured: Solve_Succeeded in 19 and 17 iterations, 157 s and 90 s at a load of 6)."""
    from octo_casadi.optimal_control.free_form_task import wave_reference

    hold_tr = transcription()
    model = hold_tr.model(0.0)
    ref = wave_reference(hold_tr.task, model, hold_tr.t_grid, hold_tr.h, xtol=1e-4)
    check, _ = verify_field(hold_tr.task, model, hold_tr.t_grid, ref["field"], step=hold_tr.h)
    if kind == "point":
        task = Task("point", 0.2, hold=0.05, target=tuple(check["tip_at_target"]), tolerance=0.01, report_extra=0.0)
    else:
        task = Task("rest", 0.2, hold=0.05, kinetic_bound=0.5 * check["kinetic_energy_at_target"], report_extra=0.0)
    tr = ShootingTranscription(task, small_params(N), grid=ControlGrid(2), mesh=1, multiple=False)
    return tr, tr.solve(ref["field"], max_iter=60), ref


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["point", "rest"])
def test_tip_and_rest_tasks_hold_in_the_plain_simulation(kind):
    """The target-point and rest tasks converge, the plain simulation does them (the tip within its
    tolerance; the kinetic energy at T* within its bound) without a fold, for less than the wave's effort."""
    tr, sol, ref = _tip_task_solution(kind)
    check, _ = verify_field(
        tr.task, tr.model(0.0), tr.t_grid, sol.activation, step=tr.h, mesh_times=sol.mesh_times,
        mesh_states=sol.mesh_states,
    )  # fmt: skip
    assert sol.ipopt_status == "Solve_Succeeded", sol.ipopt_status
    assert check["reproduced"] and check["physically_possible"], check
    assert sol.effort < ref["effort"]
    if kind == "point":
        assert check["tip_max_distance"] <= tr.task.tolerance * (1 + 1e-6), check
    else:
        assert check["kinetic_energy_at_target"] <= tr.task.kinetic_bound * (1 + 1e-4), check
        assert check["straightness_at_target"] >= tr.task.threshold - 1e-6, check


@pytest.mark.slow
def test_collocation_and_multiple_shooting_agree_on_the_ci_optimum():
    """Two transcriptions that share nothing but the model and the task: collocation's certified
    optimum of the CI hold task (its own states on M = 32, three starts, the mesh check) and
    multiple shooting's (the integrator's interval maps, M = 1) within 1% in effort and within
    0.01 in every activation of the field. (On the documented 4-segment problem, T* = 0.5 s, no
    transcription is certified: its least wave folds the tip, docs/optimal_control.md.)"""
    from tests.optimal_control.test_collocation import ci_collocation_result

    colloc = ci_collocation_result()
    assert colloc.certification["certified"], colloc.certification
    tr, ref, shoot = ci_solution(True)
    assert_converged_and_reproduced(tr, shoot, ref)
    assert abs(colloc.effort - shoot.effort) <= 0.01 * shoot.effort, (colloc.effort, shoot.effort)
    assert np.allclose(colloc.activation, shoot.activation, rtol=0, atol=1e-2), (colloc.activation, shoot.activation)


@cache
def tiny_single_shooting() -> ShootingTranscription:
    """Single shooting of a 0.1 s reach (two intervals of 0.05 s and one held; the hold's one
    constrained mesh point is T*): the Hessian checks."""
    task = Task("hold", 0.1, hold=0.04, report_extra=0.0)
    return ShootingTranscription(task, small_params(N), grid=ControlGrid(2), mesh=1, multiple=False)


def test_single_shooting_hessian_is_the_lagrangians_second_derivative():
    """The causal, block-by-block forward differences (the chains restarted at x_{cM}, the
    block-upper triangle filled by symmetry, the objective's part exact) against plain central
    differences of the whole NLP's exact Lagrangian gradient."""
    from octo_casadi.optimal_control.shooting_hessian import ADJOINT_ATOL, ConstraintJacobian, SingleShootingHessian

    tr = tiny_single_shooting()
    nlp, _, _ = tr.build_shooting(SMOOTH)
    a = wave_field_on(oc.WaveParameters(ac_a=0.3, ac_t=0.1), tr.t_grid, N)
    w0 = tr.initial_guess_shooting(a, SMOOTH)
    e_ref, lam_f = 0.02, 0.7
    lam_g = np.linspace(0.5, 1.5, nlp.g.numel())
    hess = SingleShootingHessian(tr, SMOOTH, e_ref)
    H = hess.hessian(w0, lam_f, lam_g)
    lam = ca.MX.sym("lam", nlp.g.numel())
    grad = ca.Function("grad", [nlp.w, lam], [ca.gradient(lam_f * nlp.J / e_ref + ca.dot(lam, nlp.g), nlp.w)])
    g0 = np.asarray(grad(w0, lam_g)).ravel()
    m = tr.n * (tr.n_controls - 1)  # the controls that reach a constrained mesh point
    H_fd = np.zeros((w0.size, m))
    for j in range(m):  # the whole chain and gradient each time, every row
        d = np.zeros(w0.size)
        d[j] = 1e-4
        H_fd[:, j] = (np.asarray(grad(w0 + d, lam_g)).ravel() - g0) / 1e-4
    assert np.allclose(H, H.T)
    block = 0.5 * (H_fd[:m] + H_fd[:m].T)
    assert np.abs(block - np.diag(np.diag(block))).max() > 10  # the constraints' curvature, not only the effort's
    assert np.abs(H[:m, :m] - block).max() < 3e-2 * np.abs(block).max()
    assert np.abs(H[m:, :m]).max() < 1e-6 * np.abs(block).max()  # the held controls move no constraint
    # and the held interval's own block is the effort's curvature alone
    assert np.allclose(H[m:, m:], np.diag(lam_f * 2 * tr.dt * tr.weights / e_ref))
    # the Hessian IPOPT steps with (adjoint sweeps at a looser tolerance, the unperturbed gradient
    # from IPOPT's Jacobian at the same point) is the same matrix
    jac = ConstraintJacobian(tr, SMOOTH)
    jac.evaluate(w0)
    fast = SingleShootingHessian(tr, SMOOTH, e_ref, adjoint_atol=ADJOINT_ATOL, jacobian=jac)
    assert np.abs(fast.hessian(w0, lam_f, lam_g) - H).max() < 1e-2 * np.abs(block).max()
    assert fast.gradients == hess.gradients - 1  # the unperturbed one was known


def test_multiple_shooting_hessian_is_the_lagrangians_second_derivative():
    """The interval blocks (forward differences of each interval's adjoint gradient, all mapped in
    one call), the task rows' symbolic Hessian and the effort's, placed in the NLP's variables,
    against central differences of the whole NLP's Lagrangian gradient, whose derivatives come
    from the forward variational equations instead, along random directions. The last interval's
    multipliers are zero (nothing after T* is constrained), so it is left out."""
    from octo_casadi.optimal_control.multiple_shooting_hessian import MultipleShootingHessian

    task = tiny_single_shooting().task
    # every sensitivity under full error control: the reference differences its gradient (single
    # shooting's tolerances: what is checked is the differentiation, and they halve the cost)
    tr = ShootingTranscription(
        task, small_params(N), grid=ControlGrid(2), mesh=1, sensitivity_atol=None, rtol=1e-8, atol=1e-10
    )
    nx, n, n_u = tr.nx, tr.n, tr.n * tr.n_controls
    nlp, n_eq, _ = tr.build_shooting(SMOOTH)
    a = wave_field_on(oc.WaveParameters(ac_a=0.3, ac_t=0.1), tr.t_grid, N)
    w0 = tr.initial_guess_shooting(a, SMOOTH)
    rng = np.random.default_rng(0)
    w0[n_u:] += 1e-3 * rng.standard_normal(w0.size - n_u)  # off the continuity conditions
    e_ref, lam_f = 0.02, 0.7
    lam_g = rng.uniform(0.5, 1.5, nlp.g.numel())
    lam_g[2 * nx : 3 * nx] = 0.0
    hess = MultipleShootingHessian(tr, SMOOTH, e_ref)
    H = hess.hessian(w0, lam_f, lam_g)
    assert hess.gradients == (1 + n) + (1 + nx + n)  # the first interval starts at the fixed x0; the last is out
    lam = ca.MX.sym("lam", nlp.g.numel())
    grad = ca.Function("grad", [nlp.w, lam], [ca.gradient(lam_f * nlp.J / e_ref + ca.dot(lam, nlp.g), nlp.w)])
    V = rng.standard_normal((w0.size, 2))
    d = 1e-5
    HV = np.column_stack(
        [(np.asarray(grad(w0 + d * v, lam_g)) - np.asarray(grad(w0 - d * v, lam_g))).ravel() / (2 * d) for v in V.T]
    )
    assert np.array_equal(H, H.T)
    for c in range(V.shape[1]):
        assert np.abs(H @ V[:, c] - HV[:, c]).max() < 3e-2 * np.abs(HV[:, c]).max()
    X = [slice(n_u + nx * k, n_u + nx * (k + 1)) for k in range(tr.N)]  # the scaled mesh states X_1, X_2, X_3
    assert not H[X[0], X[1]].any() and not H[X[2], :].any()  # no term couples them
    assert np.abs(H[X[1], X[1]]).max() > 1  # the curvature of S at T*: the task rows' own Hessian
    held = slice(n * (tr.n_controls - 1), n_u)  # enter the effort and the (left-out) last interval only
    assert np.array_equal(H[held, held], np.diag(lam_f * 2 * tr.dt * tr.weights / e_ref))


def test_a_failed_interval_integration_leaves_out_only_its_block():
    """One interval's adjoint fails (IDAS raises): the map is retried interval by interval, that
    block is left out and recorded, the others are kept. The interval gradient is replaced by a
    linear one, grad = Q z, whose differences are Q, so no integration runs."""
    from octo_casadi.optimal_control.multiple_shooting_hessian import MultipleShootingHessian

    tr = transcription(True)
    hess = MultipleShootingHessian(tr, 0.0, 1.0)
    nx, n = tr.nx, tr.n
    rng = np.random.default_rng(2)
    Q = rng.standard_normal((nx + n, nx + n))
    Q = Q + Q.T
    w = tr.initial_guess_shooting(start_field(tr), 0.0)
    failing = w[hess.variables(1)[:nx]]  # the start of the second mesh interval, X_1

    def mapped(P):
        def call(Z, L):
            if np.any(np.all(np.isclose(Z[:nx], failing[:, None], rtol=0, atol=1e-4), axis=0)):
                raise RuntimeError("IDACalcICB returned IDA_LINESEARCH_FAIL")
            return Q @ Z

        return call

    hess._mapped = mapped
    H = hess.hessian(w, 0.0, np.ones(hess.n_g))
    assert hess.failed_blocks == [(1, 1)]  # the interval of the second control interval
    u0, x1u1, x2u2 = hess.variables(0), hess.variables(1), hess.variables(2)
    assert np.allclose(H[np.ix_(u0, u0)], Q[nx:, nx:], rtol=1e-6, atol=1e-6)
    assert np.allclose(H[np.ix_(x2u2[:nx], x2u2[:nx])] - H[np.ix_(x2u2[:nx], x2u2[:nx])].T, 0.0)
    assert np.allclose(H[np.ix_(x2u2[nx:], x2u2[nx:])], Q[nx:, nx:], rtol=1e-6, atol=1e-6)
    assert not H[np.ix_(x1u1, x1u1)].any()  # X_1 and U_1 enter no task row, no effort (lam_f = 0): only that block


def test_a_failed_single_shooting_column_is_differenced_backwards_or_left_out():
    """IDAS fails in one perturbed chain (the mapped call raises): the columns are taken one by one,
    the failing one by the backward difference, which agrees with the forward one to O(d); when that
    fails too, only that column is left out (no constraint curvature) and recorded."""
    from octo_casadi.optimal_control.shooting_hessian import SingleShootingHessian

    tr = tiny_single_shooting()
    a = wave_field_on(oc.WaveParameters(ac_a=0.3, ac_t=0.1), tr.t_grid, N)
    w0 = tr.initial_guess_shooting(a, SMOOTH)
    lam_g = np.linspace(0.5, 1.5, tr.build_shooting(SMOOTH)[0].g.numel())
    hess = SingleShootingHessian(tr, SMOOTH, 0.02, workers=1)
    H = hess.hessian(w0, 0.7, lam_g)
    n, K, d = tr.n, tr.n_controls, hess.d
    U0 = w0.reshape(n, K, order="F")
    c, j = 0, 2  # the failing column: segment 3's activation in the first interval
    real = hess._switch

    def failing(signs):
        def switch(which, x, Xb, U, lam):
            if any(np.isclose(np.asarray(U)[j, c] - U0[j, c], s * d, rtol=0, atol=1e-9) for s in signs):
                raise RuntimeError("IDACalcICB returned IDA_LINESEARCH_FAIL")
            return real(which, x, Xb, U, lam)

        return switch

    def broken(P):
        def call(*args):
            raise RuntimeError("IDASolve returned IDA_CONV_FAIL")

        return call

    hess._mapped, hess._switch = broken, failing((1,))
    H_b = hess.hessian(w0, 0.7, lam_g)
    col = c * n + j
    others = [k for k in range(n * K) if k != col]
    assert hess.failed_columns == []
    assert np.allclose(H_b[np.ix_(others, others)], H[np.ix_(others, others)], rtol=0, atol=1e-9 * np.abs(H).max())
    assert np.abs(H_b[:, col] - H[:, col]).max() < 3e-2 * np.abs(H[:, col]).max()
    assert np.abs(H_b[:, col] - H[:, col]).max() > 0  # it is the other difference
    hess._switch = failing((1, -1))
    H_0 = hess.hessian(w0, 0.7, lam_g)
    assert hess.failed_columns == [(hess.calls, col)]
    later = slice((c + 1) * n, n * (K - 1))
    assert not H_0[later, col].any() and np.abs(H[later, col]).max() > 1  # its curvature is gone
    assert np.allclose(H_0[np.ix_(others, others)], H[np.ix_(others, others)], rtol=0, atol=1e-9 * np.abs(H).max())


def test_an_unknown_hessian_is_refused_naming_it():
    tr = transcription(True)
    with pytest.raises(oc.ParameterError, match="hessian = 'newton'.*'exact' or 'limited-memory'"):
        tr.solve(start_field(tr), hessian="newton")


@cache
def ci_solution(multiple: bool):
    """Single or multiple shooting with the exact Hessian of the CI hold task, from the least wave on its grid."""
    from octo_casadi.optimal_control.free_form_task import wave_reference

    tr = transcription(multiple)
    ref = wave_reference(tr.task, tr.model(0.0), tr.t_grid, tr.h, xtol=1e-4)
    return tr, ref, tr.solve(ref["field"], hessian="exact", max_iter=40)


def ci_single_shooting_solution():
    return ci_solution(False)


def assert_converged_and_reproduced(tr: ShootingTranscription, sol, ref: dict) -> None:
    """IPOPT Solve_Succeeded to tol, the plain simulation does the task and reproduces the NLP's
    S and states, at well under half the least wave's effort."""
    assert sol.ipopt_status == "Solve_Succeeded", sol.ipopt_status
    assert sol.kkt_error < 1e-6 and sol.constraint_violation < 1e-8
    check, _ = verify_field(
        tr.task, tr.model(0.0), tr.t_grid, sol.activation, step=tr.h, mesh_times=sol.mesh_times,
        mesh_states=sol.mesh_states,
    )  # fmt: skip
    assert check["satisfied"] and check["hold_min_straightness"] >= tr.task.threshold - 1e-6, check
    assert check["straightness_difference"] < 1e-4 and check["state_difference"] < 1e-3, check
    assert sol.effort < 0.5 * ref["effort"]  # a real improvement on the wave, not the start returned


@pytest.mark.slow
def test_single_shooting_optimum_is_certified_and_reproduced_by_the_plain_simulator():
    """Measured (docs/optimal_control.md): Solve_Succeeded after 11 iterations at an effort of 0.336 of
    the least wave's, the reduced Hessian positive definite, and the plain simulation at rtol 1e-8
    reproduces S to 2e-10 and the states to 5e-9 L (L-BFGS wandered for 100 iterations here)."""
    tr, ref, sol = ci_single_shooting_solution()
    assert_converged_and_reproduced(tr, sol, ref)
    assert sol.reduced_hessian_min_eig is not None and sol.reduced_hessian_min_eig > 0


@pytest.mark.slow
def test_multiple_shooting_converges_is_reproduced_and_agrees_with_single_shooting():
    """The same NLP optimum in other variables: multiple shooting with its interval-block Hessian
    converges (Solve_Succeeded; measured in docs/optimal_control.md), the plain simulation reproduces
    it, and its effort and reduced-Hessian eigenvalue agree with single shooting's, computed here."""
    tr, ref, sol = ci_solution(True)
    assert_converged_and_reproduced(tr, sol, ref)
    _, _, single = ci_single_shooting_solution()
    assert single.ipopt_status == "Solve_Succeeded", single.ipopt_status
    assert abs(sol.effort - single.effort) <= 0.01 * single.effort, (sol.effort, single.effort)
    eig, eig_single = sol.reduced_hessian_min_eig, single.reduced_hessian_min_eig
    assert eig is not None and eig > 0 and abs(eig - eig_single) <= 0.1 * eig_single, (eig, eig_single)


@pytest.mark.slow
def test_single_shooting_solve_task_certifies_the_ci_hold_optimum_from_every_start():
    """The certified solve of issue #16's speed target, through ``solve_task``: the three starts
    (least wave, pulse, zero) each converge (Solve_Succeeded, verified by the plain simulation)
    to the same minimum, the kept start's reduced Hessian is positive definite, and the effort
    changes by less than 1% when the mesh is doubled (the warm-started mesh check)."""
    from octo_casadi.optimal_control.free_form_task import solve_task

    task = Task("hold", 0.2, hold=0.05, report_extra=0.0)
    result = solve_task(
        task, small_params(N), method="single-shooting", grid=ControlGrid(2), mesh=1, smoothing=(0.0,),
        max_iter=60,
    )  # fmt: skip
    cert = result.certification
    assert cert["certified"], cert
    assert cert["starts"] == 3 and [r["start"] for r in result.starts] == ["wave", "pulse", "zero"]
    assert all(r["status"] == "optimal" and r["verified"] and r["reproduced"] for r in result.starts), result.starts
    efforts = np.array([r["effort"] for r in result.starts])
    assert np.ptp(efforts) <= 1e-4 * efforts.min(), efforts
    assert len(result.minima) == 1
    assert cert["mesh_doubled"]["ipopt_status"] == "Solve_Succeeded" and cert["mesh_converged"], cert["mesh_doubled"]
    assert cert["mesh_change"] < 1e-2
    assert result.reduced_hessian_min_eig is not None and result.reduced_hessian_min_eig > 0
    assert result.effort < 0.5 * result.wave_effort  # well below the least wave's: not a start returned


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["point", "rest"])
def test_single_shooting_solve_task_certifies_the_ci_point_and_rest_tasks(kind):
    """The target-point and rest tasks of the CI problem certified through ``solve_task``, the three
    starts on three processes (measured: 317 s and 320 s at a load of 3-6, all starts converged to
    one minimum; docs/optimal_control.md). The point task's least wave is found by the scan (the
    strongest wave overshoots), so the effort is compared with a wave that does the same task."""
    from octo_casadi.optimal_control.free_form_task import solve_task, wave_reference

    hold_tr = transcription()
    model = hold_tr.model(0.0)
    ref = wave_reference(hold_tr.task, model, hold_tr.t_grid, hold_tr.h)
    check, _ = verify_field(hold_tr.task, model, hold_tr.t_grid, ref["field"], step=hold_tr.h)
    if kind == "point":
        task = Task("point", 0.2, hold=0.05, target=tuple(check["tip_at_target"]), tolerance=0.01, report_extra=0.0)
    else:
        task = Task("rest", 0.2, hold=0.05, kinetic_bound=0.5 * check["kinetic_energy_at_target"], report_extra=0.0)
    result = solve_task(
        task, small_params(N), method="single-shooting", grid=ControlGrid(2), mesh=1, smoothing=(0.0,),
        max_iter=80, workers=3,
    )  # fmt: skip
    cert = result.certification
    assert cert["certified"], cert
    assert all(r["status"] == "optimal" for r in result.starts), result.starts
    assert result.wave_effort is not None and result.effort < 0.5 * result.wave_effort
    if kind == "point":
        assert result.verification["tip_max_distance"] <= task.tolerance
    else:
        assert result.verification["kinetic_energy_at_target"] <= task.kinetic_bound
        assert result.verification["straightness_at_target"] >= task.threshold
