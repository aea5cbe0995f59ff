"""The refreshed single-shooting Hessian (octo_casadi.optimal_control.hessian_refresh).

What could be wrong and is checked:

* the exact Hessian is taken at the first call and every ``refresh``-th one after, never in between;
* in between, the SR1 update meets the secant condition C_k s = (J_k - J_{k-1})^T lam_k, from the
  Jacobians IPOPT asked for, and is skipped when its denominator vanishes;
* the effort's exact curvature is added to the approximated constraint part;
* with a secant tolerance, the exact Hessian is brought forward exactly when the updated matrix's
  relative secant error exceeds it, and every secant error is kept;
* on the CI hold task, IPOPT with it reaches the exact Hessian's optimum (Solve_Succeeded, the
  same effort) with fewer exact Hessians than iterations;
* a refresh for another method is refused naming the parameter.
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.optimal_control.hessian_refresh import RefreshedHessian

N_W = 4
A = [np.array([[2.0, 1.0, 0.0, 0.0], [1.0, -3.0, 0.5, 0.0], [0.0, 0.5, 1.0, 0.2], [0.0, 0.0, 0.2, -1.0]]), np.eye(N_W)]
"""Two quadratic constraints g_i = u^T A_i u / 2 + u_0^3 (the cube makes the curvature vary with u)."""


def jac(u: np.ndarray) -> np.ndarray:
    J = np.array([Ai @ u for Ai in A])
    J[:, 0] += 3 * u[0] ** 2
    return J


def hess_g(u: np.ndarray, lam: np.ndarray) -> np.ndarray:
    H = sum(li * Ai for li, Ai in zip(lam, A, strict=True))
    H[0, 0] += 6 * u[0] * lam.sum()
    return H


class FakeJacobian:
    """ConstraintJacobian's face: the last point's Jacobian."""

    def __init__(self) -> None:
        self.x, self.jac, self.evaluations = None, None, 0

    def evaluate(self, x):
        self.x, self.jac = np.array(x), jac(np.asarray(x))
        self.evaluations += 1

    def at(self, x):
        return None if self.x is None or not np.array_equal(self.x, x) else (self.jac, None)


class FakeExact:
    """SingleShootingHessian's face: the exact constraint curvature plus lam_f times the effort's."""

    def __init__(self) -> None:
        self.jacobian = FakeJacobian()
        self.n_w, self.n_g, self.sparsity = N_W, len(A), ca.Sparsity.upper(N_W)
        self.tr = SimpleNamespace(
            weights=np.ones(2), dt=0.25, n_controls=2, n=2, objective=oc.optimal_control.Objective()
        )
        self.e_ref, self.calls, self.failed_columns = 0.5, 0, []

    def hessian(self, u, lam_f, lam_g):
        self.calls += 1
        return hess_g(np.asarray(u), np.asarray(lam_g)) + lam_f * np.diag(np.full(N_W, 2 * 0.25 / 0.5))


def test_exact_at_the_first_and_every_refresh_th_call_and_sr1_secant_in_between():
    exact = FakeExact()
    hess = RefreshedHessian(exact, refresh=3)
    rng = np.random.default_rng(1)
    u_prev = None
    effort = np.diag(np.full(N_W, 2 * 0.25 / 0.5))  # 2 dt w / e_ref
    for call in range(7):
        u = rng.uniform(0.2, 0.8, N_W)
        lam = rng.uniform(0.5, 2.0, 2)
        exact.jacobian.evaluate(u)  # IPOPT asks for the Jacobian first
        H = hess.hessian(u, 0.7, lam)
        assert np.allclose(H, H.T)
        if call % 3 == 0:  # calls 1, 4, 7: exact
            assert np.allclose(H, exact.hessian(u, 0.7, lam))
        else:  # the secant condition of the constraint part
            s = u - u_prev
            y = (jac(u) - jac(u_prev)).T @ lam
            assert np.allclose((H - 0.7 * effort) @ s, y), call
            assert not np.allclose(H, exact.hessian(u, 0.7, lam))  # an approximation, not the exact one
        u_prev = u
    assert hess.exact_calls == 3 and hess.updates == 4 and hess.calls == 7
    assert exact.jacobian.evaluations == 7  # the Jacobian IPOPT had asked for: none evaluated again


def test_sr1_update_is_skipped_when_the_secant_is_already_met():
    """Same multipliers and a quadratic curvature the refresh already holds: r = y - C s = 0."""
    exact = FakeExact()
    hess = RefreshedHessian(exact, refresh=5)
    lam = np.array([1.0, 0.0])
    u0 = np.array([0.0, 0.3, 0.4, 0.5])
    u1 = np.array([0.0, 0.6, 0.1, 0.2])  # u_0 = 0: the cube's curvature does not change
    H0 = hess.hessian(u0, 0.0, lam)
    H1 = hess.hessian(u1, 0.0, lam)
    assert np.allclose(H0, H1) and hess.skipped == 1 and hess.updates == 0


def run_calls(hess: RefreshedHessian, exact: FakeExact, n: int) -> list[bool]:
    """n calls at random points; whether each returned the exact Hessian."""
    rng = np.random.default_rng(3)
    exact_at = []
    for _ in range(n):
        u, lam = rng.uniform(0.2, 0.8, N_W), rng.uniform(0.5, 2.0, 2)
        exact.jacobian.evaluate(u)
        before = hess.exact_calls
        hess.hessian(u, 0.0, lam)
        exact_at.append(hess.exact_calls > before)
    return exact_at


def test_a_secant_error_above_the_tolerance_brings_the_refresh_forward():
    """The cube's curvature moves between random points, so each secant error is of order one: a
    tolerance below every one makes every call exact, one above all of them only the period's."""
    periodic = RefreshedHessian(FakeExact(), refresh=4)
    calls = run_calls(periodic, periodic.exact, 8)
    errors = periodic.secant_errors
    assert calls == [True, False, False, False, True, False, False, False] and len(errors) == 6
    assert all(e > 0 for e in errors) and periodic.early == 0
    low = RefreshedHessian(FakeExact(), refresh=4, secant_tol=0.5 * min(errors))
    assert all(run_calls(low, low.exact, 8)) and low.early == 7
    high = RefreshedHessian(FakeExact(), refresh=4, secant_tol=2 * max(errors))
    assert run_calls(high, high.exact, 8) == calls and high.early == 0
    mid = sorted(errors)[len(errors) // 2]  # the same points: the first error above mid refreshes there
    between = RefreshedHessian(FakeExact(), refresh=4, secant_tol=mid)
    got = run_calls(between, between.exact, 8)
    updated = [i for i, exact in enumerate(calls) if not exact]  # the calls the errors were met at
    first = updated[next(k for k, e in enumerate(errors) if e > mid)]
    assert got[:first] == calls[:first] and got[first] and between.early >= 1, (got, errors, mid)


def test_a_refresh_is_refused_for_other_methods_and_bad_values():
    from octo_casadi.optimal_control import ControlGrid, Task, solve_task
    from tests.problems import small_params

    task = Task("hold", 0.2, hold=0.05, report_extra=0.0)
    with pytest.raises(oc.ParameterError, match="hessian_refresh = 3 is for method 'single-shooting' only"):
        solve_task(task, small_params(4), method="collocation", grid=ControlGrid(2), mesh=1, hessian_refresh=3)
    with pytest.raises(oc.ParameterError, match="hessian_refresh = 0 is out of range"):
        solve_task(task, small_params(4), method="single-shooting", grid=ControlGrid(2), mesh=1, hessian_refresh=0)
    with pytest.raises(oc.ParameterError, match="hessian_secant_tol = 0.3 needs hessian_refresh > 1"):
        solve_task(task, small_params(4), method="single-shooting", grid=ControlGrid(2), mesh=1, hessian_secant_tol=0.3)
    with pytest.raises(oc.ParameterError, match="hessian_secant_tol = 0 is out of range"):
        solve_task(
            task,
            small_params(4),
            method="single-shooting",
            grid=ControlGrid(2),
            mesh=1,
            hessian_refresh=3,
            hessian_secant_tol=0,
        )


def test_the_ci_hold_optimum_with_a_refreshed_hessian_is_the_exact_hessians():
    """IPOPT from the CI hold task's least wave with the exact Hessian at every third iterate:
    Solve_Succeeded at the exact Hessian's effort (1e-5 relative, IPOPT's tol 1e-6 on the scaled
    objective), with fewer exact Hessians than iterations."""
    from octo_casadi.optimal_control import ControlGrid, Task
    from octo_casadi.optimal_control.free_form_task import wave_reference
    from octo_casadi.optimal_control.shooting import ShootingTranscription
    from tests.problems import small_params

    task = Task("hold", 0.2, hold=0.05, report_extra=0.0)
    tr = ShootingTranscription(task, small_params(4), grid=ControlGrid(2), mesh=1, multiple=False)
    start = wave_reference(task, tr.model(0.0), tr.t_grid, tr.h, xtol=1e-4)["field"]
    exact = tr.solve(start, max_iter=40, reduced_hessian=False)
    refreshed = tr.solve(start, max_iter=40, reduced_hessian=False, hessian_refresh=3)
    assert exact.ipopt_status == refreshed.ipopt_status == "Solve_Succeeded"
    assert abs(refreshed.effort - exact.effort) <= 1e-5 * exact.effort, (refreshed.effort, exact.effort)
    st = refreshed.stages[-1]
    assert st["exact_hessians"] < st["hessians"], st
    assert exact.stages[-1]["exact_hessians"] == exact.stages[-1]["hessians"]
