"""The minimal amplitude a* certified on plain simulations by a bracketing root finder.

``minimal_amplitude`` answers with IPOPT and checks it by a bisection to 1e-3. Here a* is pinned
to ``xtol`` (1e-6 by default) by :func:`scipy.optimize.brentq` on S(T*; ac_a) - threshold, each
value a plain simulation (the problem's own simulator and tolerances), and the bracket
[a* - xtol, a*] is checked: not extended at its lower end, extended at its upper end.
"""

from __future__ import annotations

from typing import Any

from scipy.optimize import brentq

from .amplitude import AmplitudeProblem

__all__ = ["bracketed_amplitude"]


def bracketed_amplitude(problem: AmplitudeProblem, xtol: float = 1e-6, ac_t: float | None = None) -> dict[str, Any]:
    """a* to ``xtol`` by brentq on plain simulations; returns a*, the bracket's straightness and the run count."""
    o = problem.options
    runs = [0]

    def gap(a: float) -> float:
        runs[0] += 1
        return problem.straightness(a, ac_t) - o.threshold

    lo, hi = o.ac_a_min, o.ac_a_max
    if gap(hi) < 0:
        return {"ac_a": None, "runs": runs[0], "message": f"not extended by T* even at ac_a = {hi:g}"}
    if gap(lo) >= 0:
        return {"ac_a": lo, "runs": runs[0], "message": "extended already at the lower bound"}
    root = brentq(gap, lo, hi, xtol=xtol)
    upper = root
    while gap(upper) < 0:  # brentq's root may sit a hair on the unextended side
        upper += xtol
    lower = max(lo, upper - xtol)
    s_lower = problem.straightness(lower, ac_t)
    return {
        "ac_a": upper,
        "xtol": xtol,
        "straightness_at": problem.straightness(upper, ac_t),
        "straightness_below": s_lower,
        "bracket_holds": s_lower < o.threshold <= problem.straightness(upper, ac_t),
        "runs": runs[0],
    }
