"""a* pinned by brentq on plain simulations (octo_casadi.optimal_control.certify), 4 segments."""

from __future__ import annotations

import pytest

import octo_casadi as oc
from octo_casadi.optimal_control import AmplitudeProblem
from octo_casadi.optimal_control.certify import bracketed_amplitude
from tests.problems import small_params


def test_bracketed_amplitude_pins_a_star_and_agrees_with_ipopt():
    problem = AmplitudeProblem(
        0.5, small_params(4), solver_options=oc.SolverOptions(rtol=1e-5, atol=1e-7), backend="vm"
    )
    cert = bracketed_amplitude(problem, xtol=1e-6)
    assert cert["bracket_holds"]
    assert cert["straightness_below"] < 0.95 <= cert["straightness_at"]
    assert cert["runs"] <= 40
    ipopt = problem.solve(verify=False, keep_trajectory=False)
    # IPOPT's answer carries the constraint margin (1e-5 in S) above the threshold: it lies just above a*
    assert cert["ac_a"] - 1e-6 <= ipopt.ac_a <= cert["ac_a"] + 2e-3
    assert ipopt.ac_a == pytest.approx(cert["ac_a"], abs=2e-3)
