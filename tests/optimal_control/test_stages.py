"""The IPOPT stage loop shared by the free-form transcriptions (octo_casadi.optimal_control.stages).

A small NLP with a known answer stands in for a transcription: min (x0 - 1)^2 + (x1 - eps)^2
subject to x0 + x1 >= 2 + eps, x in [0, 3], whose optimum moves with the "smoothing" eps. What
could be wrong and is checked: each stage solves its own NLP and starts from the last one's
point; the records (status, iterations, effort) are per stage; the KKT error and the
constraint violation are the last stage's; an acceptable-level stop is reported as such.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from octo_casadi.optimal_control.stages import NLP, constraint_violation, run_stages


def build(eps: float) -> NLP:
    w = ca.MX.sym("w", 2)
    J = (w[0] - 1) ** 2 + (w[1] - eps) ** 2
    return NLP(w, J, w[0] + w[1], np.array([2.0 + eps]), np.array([np.inf]), np.zeros(2), np.full(2, 3.0))


def optimum(eps: float) -> np.ndarray:
    # the constraint is active: minimise the distance from (1, eps) to the line x0 + x1 = 2 + eps
    return np.array([1.0, eps]) + 0.5 * np.array([1.0, 1.0])


def effort(w: np.ndarray) -> float:
    return float((w[0] - 1) ** 2 + w[1] ** 2 + 1.0)


def test_stages_solve_in_order_from_the_last_point():
    seen = []

    def recording_build(eps: float) -> NLP:
        seen.append(eps)
        return build(eps)

    run = run_stages(recording_build, np.array([2.5, 2.5]), (0.5, 0.0), effort_of=effort, name="toy")
    assert seen == [0.5, 0.0]
    assert run.ipopt_status == "Solve_Succeeded"
    assert [s["smoothing"] for s in run.stages] == [0.5, 0.0]
    assert all(s["ipopt_status"] == "Solve_Succeeded" for s in run.stages)
    assert run.iterations == sum(s["iterations"] for s in run.stages)
    assert np.allclose(run.w, optimum(0.0), atol=1e-6)
    assert run.stages[0]["effort"] == pytest.approx(effort(optimum(0.5)), abs=1e-5)
    assert run.kkt_error < 1e-6 and run.constraint_violation < 1e-8
    assert run.lam_g[0] < 0  # an active lower bound on g
    assert len(run.iterates) == run.stages[-1]["iterations"] + 1  # the last stage's iterates, its start included


def test_an_acceptable_level_stop_is_reported_as_such():
    run = run_stages(
        build,
        np.array([2.5, 2.5]),
        (0.0,),
        effort_of=effort,
        name="toy",
        tol=1e-14,
        max_iter=50,
        ipopt_options={"acceptable_tol": 1e10, "acceptable_iter": 1, "acceptable_constr_viol_tol": 1e10},
    )
    assert run.ipopt_status == "Solved_To_Acceptable_Level"


def test_constraint_violation_is_the_largest_bound_excess():
    g = np.array([0.0, 2.0, -1.0])
    assert constraint_violation(g, np.array([0.5, 0.0, -np.inf]), np.array([1.0, 1.5, np.inf])) == pytest.approx(0.5)
    assert constraint_violation(np.zeros(0), np.zeros(0), np.zeros(0)) == 0.0
    with pytest.raises(ValueError, match="smoothing"):
        run_stages(build, np.zeros(2), (), effort_of=effort, name="toy")


def test_the_objective_scale_is_the_given_one_and_its_multipliers_follow_it():
    # IPOPT minimises J / scale, so the multipliers of the same optimum are divided by the scale
    runs = {
        s: run_stages(build, np.array([2.5, 2.5]), (0.0,), effort_of=effort, name="toy", objective_scale=s)
        for s in (1.0, 4.0)
    }
    assert runs[4.0].objective_scale == 4.0
    assert np.allclose(runs[4.0].w, runs[1.0].w, atol=1e-6)
    assert runs[4.0].lam_g[0] == pytest.approx(runs[1.0].lam_g[0] / 4.0, rel=1e-4)


def test_a_start_without_effort_is_scaled_by_the_floor_unless_given_a_scale():
    from octo_casadi.optimal_control.stages import MIN_OBJECTIVE_SCALE, objective_scale_of

    assert objective_scale_of(0.0) == MIN_OBJECTIVE_SCALE
    assert objective_scale_of(0.02) == 0.02
    assert objective_scale_of(0.0, 0.11) == 0.11
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="objective_scale"):
            objective_scale_of(0.0, bad)


def test_free_variables_are_told_from_bound_active_ones_at_a_coarse_barrier_parameter():
    """IPOPT converged to barrier parameter 1e-7 (its ``mu_target``; the tolerance 1e-6 accepts it) on
    min sum (x_i - c_i)^2, x in [0, 1]: the variables with c_i in (0, 1) are free, the others at a
    bound. Their bound multipliers are about mu / x_i, 5e-6 at x_i = 0.02, which the multiplier test
    alone (below 1e-6) counts as bound-active; with the point and its bounds every one is told right."""
    c = np.array([0.02, 0.05, 0.3, 0.9, -0.4, -0.01, 1.3])
    interior = np.flatnonzero((c > 0) & (c < 1))
    w = ca.MX.sym("w", c.size)
    solver = ca.nlpsol(
        "s",
        "ipopt",
        {"x": w, "f": ca.sumsqr(w - c)},
        {"print_time": False, "ipopt": {"print_level": 0, "mu_target": 1e-7}},
    )
    lbx, ubx = np.zeros(c.size), np.ones(c.size)
    sol = solver(x0=np.full(c.size, 0.5), lbx=lbx, ubx=ubx)
    assert solver.stats()["return_status"] == "Solve_Succeeded"
    x, lam_x = np.asarray(sol["x"]).ravel(), np.asarray(sol["lam_x"]).ravel()
    assert np.allclose(x[interior], c[interior], atol=1e-5)
    from octo_casadi.optimal_control.stages import free_variables

    assert not set(interior) <= set(free_variables(lam_x))  # the multiplier test alone misses some
    assert free_variables(lam_x, None, x, lbx, ubx).tolist() == interior.tolist()
    assert free_variables(lam_x, 3, x, lbx, ubx).tolist() == [i for i in interior if i < 3]
