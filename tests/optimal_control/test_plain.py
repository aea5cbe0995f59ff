"""optimal_control/plain.py: the plain simulations of a reach target, and the bracket of a* they give
(IPOPT's start and the certification of minimal_amplitude)."""

from __future__ import annotations

import pytest

import octo_casadi as oc
from octo_casadi.optimal_control import AmplitudeProblem
from octo_casadi.optimal_control.certify import bracketed_amplitude
from octo_casadi.optimal_control.plain import START_XTOL
from tests.problems import small_params

N = 4
OPTIONS = oc.SolverOptions(rtol=1e-5, atol=1e-7)


def test_the_start_brackets_a_star_within_its_width_in_a_few_plain_runs():
    p = AmplitudeProblem(0.5, small_params(N), solver_options=OPTIONS, backend="vm")
    lo, hi = p.bracket(START_XTOL)
    assert 0 < hi - lo <= START_XTOL
    assert p.straightness(lo) < p.options.threshold <= p.straightness(hi)
    # the two bounds and Brent's steps (12 measured); bisection from [0, 1] would need log2(1 / START_XTOL) + 2 = 22
    assert p.plain_runs <= 14
    a_star = bracketed_amplitude(AmplitudeProblem(0.5, small_params(N), solver_options=OPTIONS, backend="vm"))
    assert lo - 1e-6 <= a_star["ac_a"] <= hi + 1e-6
    with pytest.raises(ValueError, match="does not bracket"):
        p.bracket(level=0.1)  # extended already at ac_a = 0
