"""The minimal activation amplitude that extends the arm by a target reach time (Y05 part II).

Given a target time T* and the shape of the travelling wave (Y05 Eqs. 12-13: profile,
beta, i0), find the smallest amplitude ac_a such that the arm is extended by T*:

    minimise ac_a   subject to   S(x(T*; ac_a, ac_t)) >= threshold,   ac_a in [ac_a_min, ac_a_max],

where S is the straightness of the centre line (the reach measure of
:mod:`octo_casadi.analysis`, smooth in the state) and x(T*) comes from the integrator, whose
forward variational equations, integrated with the state (compiled to C when a compiler
exists, :class:`~octo_casadi.optimal_control.sensitivity.ForwardReach`), give the
constraint's exact gradient. IPOPT solves it
(:func:`minimal_amplitude`); with ``free_ac_t=True`` the travelling time is a second decision
variable (minimal ac_a over (ac_a, ac_t)).

IPOPT starts from a bracket of a* of plain simulations (:mod:`.plain`), and every answer is
checked on plain simulations, independently of the optimiser: the arm must be extended at T*
with a*, not extended with a* - margin, and a bracket [lo, hi] of plain simulations 1e-6 wide
(Brent's method: not extended at lo, extended at hi) must agree with IPOPT within
``verify_tolerance``. Targets that no amplitude in range reaches,
or that the arm reaches at the lowest amplitude, are reported as such, with the closest
achievable reach time, never as a number that looks like an optimum.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import casadi as ca
import numpy as np

from ..analysis import extension_time
from ..integration.interrupt import interruptible
from ..model.arm import ArmModel
from ..parameters import AmplitudeOptions, SolverOptions
from ..progress import ipopt_iterations
from ..trajectory import Trajectory, json_clean
from .iterates import IterateRecorder
from .measure import GAP_EPS, log_gap
from .plain import CERTIFY_XTOL, START_XTOL, ReachSimulations
from .reach_constraint import ReachConstraint
from .sensitivity import ForwardReach
from .target import ReachTarget

__all__ = ["AmplitudeProblem", "AmplitudeResult", "minimal_amplitude"]

WARM_START_OPTIONS: dict[str, Any] = {
    "ipopt.mu_strategy": "monotone",
    "ipopt.mu_init": 1e-9,
    "ipopt.bound_push": 1e-9,
    "ipopt.bound_frac": 1e-9,
    "ipopt.slack_bound_push": 1e-9,
    "ipopt.slack_bound_frac": 1e-9,
}
"""IPOPT's options when it starts from the extended end of a plain-run bracket of a* (fixed ac_t).

Our choice: that start is within START_XTOL of the answer. With IPOPT's defaults (a barrier of
0.1, the start and the constraint's slack pushed 1% into the interior) its first iterations
walk away from it and back: 4-5 iterations, each a forward-sensitivity integration. With a tiny
fixed barrier and no push it takes 2, to the same a* (1.5e-7 apart at most, measured at T* =
0.5, 0.65, 0.8, 1.0 and 1.4 s on the 20-segment arm), saving about 1 s of a warm ``optimize``.
A start far from the answer (ac_a_max with a free ac_t, or a user's guess) keeps the defaults.
"""

Status = Literal["optimal", "acceptable", "infeasible", "passive", "solver_failed", "not_verified", "simulation_failed"]


@dataclass
class AmplitudeResult:
    """The answer to one minimal-amplitude problem.

    ``status``: 'optimal' (IPOPT Solve_Succeeded and the plain-simulation checks passed),
    'acceptable' (IPOPT stopped at its acceptable level and the checks passed: not optimal),
    'infeasible' (not extended by T* even at ac_a_max; ``closest_reach_time`` says when it
    is), 'passive' (extended by T* already at ac_a_min, which is then the answer),
    'solver_failed' (IPOPT did not converge; ``ac_a`` is its best point, not an optimum),
    'not_verified' (IPOPT converged but a check failed; see ``verification``),
    'simulation_failed' (an integration failed; ``message`` says where).
    """

    status: Status
    target_time: float
    ac_a: float | None
    ac_t: float
    threshold: float
    extension_time: float | None = None
    straightness_at_target: float | None = None
    iterations: int = 0
    ipopt_status: str = ""
    constraint_violation: float | None = None
    closest_reach_time: float | None = None
    verification: dict[str, Any] = field(default_factory=dict)
    message: str = ""
    wall_time: float = 0.0
    trajectory: Trajectory | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """True when ``ac_a`` is a verified minimal amplitude (optimal, or the lower bound when passive)."""
        return self.status in ("optimal", "passive")

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable summary (no trajectory)."""
        data = asdict(self)
        data.pop("trajectory")
        return json_clean(data)

    def summary(self, *, ac_t_optimised: bool = False) -> str:
        """A few lines for the command line: the problem, the answer and how it was found
        (``ac_t_optimised``: ac_t was a decision too, ``free_ac_t``)."""
        ac_a = "-" if self.ac_a is None else f"{self.ac_a:.5g}"
        ext = "never" if self.extension_time is None else f"{self.extension_time:.3f} s"
        bracket = self.verification.get("bracket")
        return "\n".join(
            [
                f"target time {self.target_time:g} s, straightness >= {self.threshold:g}",
                f"  status            {self.status}",
                f"  ac_a              {ac_a}",
                f"  ac_t              {self.ac_t:.4g} s{' (optimised)' if ac_t_optimised else ''}",
                f"  extended at       {ext} (verified on a plain simulation)",
                *([] if bracket is None else ["  plain runs        a* in [{:.7g}, {:.7g}]".format(*bracket)]),
                f"  IPOPT             {self.ipopt_status or '-'}, {self.iterations} iterations",
                f"  wall time         {self.wall_time:.1f} s",
                f"  {self.message}",
            ]
        )


class AmplitudeProblem(ReachSimulations):
    """The minimal-amplitude problem of one :class:`ReachTarget`, built once.

    Parameters
    ----------
    target : what to reach: a :class:`ReachTarget` (the arm, the wave's shape, T*, ac_t or a
        free ac_t). The separate arguments of earlier releases still work:
        ``AmplitudeProblem(0.8, arm, wave, ac_t=..., free_ac_t=...)`` (see :meth:`ReachTarget.of`).
    solver_options : integrator and tolerances (duration and output step: set from T*).
    options : bounds, threshold, IPOPT and verification settings.
    backend : for the plain simulations and the variational equations of the gradient:
        'auto' (default when a C compiler exists: the compiled libraries if cached, else
        CasADi's virtual machine this run while they are built in the background), 'compiled'
        (build them now if need be) or 'vm'.
    model : a prebuilt model of the target's arm to reuse.
    """

    def __init__(
        self,
        target: ReachTarget | float | None = None,
        *arm_and_wave: Any,
        solver_options: SolverOptions | None = None,
        options: AmplitudeOptions | None = None,
        backend: str | None = None,
        model: ArmModel | None = None,
        **target_fields: Any,
    ) -> None:
        target = ReachTarget.of(target, *arm_and_wave, **target_fields)
        super().__init__(target, solver_options=solver_options, options=options, backend=backend, model=model)
        self._sensitivities: dict[tuple[int, ...], ForwardReach] = {}

    def sensitivity(self, directions: tuple[int, ...] = (0, 1)) -> ForwardReach:
        """The forward-sensitivity integrator of S(T*) for theta[directions] (built once, compiled if possible)."""
        if directions not in self._sensitivities:
            self._sensitivities[directions] = ForwardReach(
                self.simulator.formulation, self.x0, self.target_time, self.solver_options, directions, self.backend
            )
        return self._sensitivities[directions]

    def gradient(self, ac_a: float, ac_t: float | None = None) -> tuple[float, np.ndarray]:
        """S(T*) and its exact gradient with respect to (ac_a, ac_t), from the forward variational equations."""
        return self.sensitivity((0, 1))([ac_a, ac_t or self.wave.ac_t])

    # ------------------------------------------------------------------- solve
    def _start(self, s_hi: float) -> float:
        """IPOPT's start: the extended end of a bracket of width :data:`START_XTOL` on plain simulations.

        S(a) saturates near 1 well above the answer, where its gradient is tiny; starting there,
        IPOPT's first step can overshoot to the infeasible side and end in its restoration
        phase. A few plain simulations (Brent's method, :meth:`bracket`) put the start within
        START_XTOL of a* on the extended side; its runs are reused by the verification. With a free
        ac_t and the bound not extended at the initial ac_t, the start is ac_a_max.
        """
        if self.free_ac_t and s_hi < self.options.threshold:
            return self.options.ac_a_max
        return self.bracket(START_XTOL)[1]

    def _nlp(self, warm: bool = False):
        """IPOPT on the reach constraint; ``warm``: the start is a bracket end (:data:`WARM_START_OPTIONS`)."""
        o = self.options
        if self.free_ac_t:
            w = ca.MX.sym("w", 2)
            lbx, ubx = [o.ac_a_min, o.ac_t_min], [o.ac_a_max, o.ac_t_max]
            reach = self.sensitivity((0, 1))

            def theta_of(v: np.ndarray) -> np.ndarray:
                return v
        else:
            w = ca.MX.sym("w", 1)
            lbx, ubx = [o.ac_a_min], [o.ac_a_max]
            reach = self.sensitivity((0,))

            def theta_of(v: np.ndarray) -> np.ndarray:
                return np.array([v[0], self.wave.ac_t])

        self._constraint = ReachConstraint(reach, theta_of, w.numel())
        self._iterates = IterateRecorder(w.numel(), 1)  # kept alive with the solver; stops IPOPT on Ctrl-C
        nlp = {"x": w, "f": w[0], "g": self._constraint(w)}
        ipopt = {
            "ipopt.hessian_approximation": "limited-memory",
            "ipopt.tol": o.tol,
            "ipopt.constr_viol_tol": 0.1 * o.constraint_margin if o.constraint_margin > 0 else 1e-8,
            "ipopt.max_iter": o.max_iter,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "iteration_callback": self._iterates,
            **(WARM_START_OPTIONS if warm else {}),
        }
        solver = ca.nlpsol("minimal_amplitude", "ipopt", nlp, ipopt)
        return solver, lbx, ubx

    def _latest(self) -> str:
        """The latest IPOPT iterate, for the progress bar."""
        return f"ac_a {self._iterates.iterates[-1][1][0]:.4f}"

    @interruptible
    def solve(self, initial_guess: float | None = None, *, verify: bool = True, keep_trajectory: bool = True):
        """Solve with IPOPT and check the answer on plain simulations; returns an :class:`AmplitudeResult`."""
        start = time.perf_counter()
        o, T = self.options, self.target_time
        ac_t = self.wave.ac_t
        result = AmplitudeResult(status="optimal", target_time=T, ac_a=None, ac_t=ac_t, threshold=o.threshold)
        try:
            s_hi = self.straightness(o.ac_a_max)
            s_lo = self.straightness(o.ac_a_min)
        except RuntimeError as exc:
            result.status, result.message = "simulation_failed", str(exc)
            result.wall_time = time.perf_counter() - start
            return result
        if s_hi < o.threshold and not self.free_ac_t:
            result.status = "infeasible"
            result.straightness_at_target = s_hi
            result.closest_reach_time = self.reach_time(o.ac_a_max)
            reach = (
                "never within the horizon"
                if result.closest_reach_time is None
                else (f"at {result.closest_reach_time:.3g} s")
            )
            result.message = (
                f"not reachable: even at ac_a = {o.ac_a_max:g} the straightness at T* = {T:g} s is {s_hi:.4f} "
                f"< {o.threshold:g}; with ac_a = {o.ac_a_max:g} the arm is extended {reach}. Try a later target "
                "time, a faster wave (smaller ac_t) or a free travelling time "
                "(free_ac_t=True; octo-arm optimize --free-ac-t)"
            )
            result.wall_time = time.perf_counter() - start
            return result
        if s_lo >= o.threshold:
            result.status = "passive"
            result.ac_a = o.ac_a_min
            result.straightness_at_target = s_lo
            result.closest_reach_time = self.reach_time(o.ac_a_min)
            result.extension_time = result.closest_reach_time
            result.message = (
                f"the arm is extended by T* = {T:g} s already at ac_a = {o.ac_a_min:g} (the lower bound); it is "
                "the minimal amplitude"
            )
            result.wall_time = time.perf_counter() - start
            return result

        guess = self._start(s_hi) if initial_guess is None else float(initial_guess)
        solver, lbx, ubx = self._nlp(warm=initial_guess is None and not self.free_ac_t)
        guess = min(max(guess, o.ac_a_min), o.ac_a_max)
        x0 = [guess, ac_t] if self.free_ac_t else [guess]
        try:
            with ipopt_iterations(self._iterates.iterates, f"IPOPT, T* = {T:g} s", o.max_iter, objective=self._latest):
                sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=log_gap(o.threshold + o.constraint_margin), ubg=ca.inf)
        except RuntimeError as exc:
            result.status = "solver_failed"
            result.message = f"IPOPT stopped with an error in the integrator: {exc}"[:2000]
            result.wall_time = time.perf_counter() - start
            return result
        stats = solver.stats()
        w = np.clip(np.asarray(sol["x"]).ravel(), lbx, ubx)  # IPOPT may relax bounds by ~1e-8
        g = 1.0 + GAP_EPS - math.exp(-float(sol["g"]))  # back from the log gap to S
        result.ac_a = float(w[0])
        result.ac_t = float(w[1]) if self.free_ac_t else ac_t
        result.iterations = int(stats.get("iter_count", 0))
        result.ipopt_status = str(stats.get("return_status", "unknown"))
        result.constraint_violation = max(0.0, o.threshold + o.constraint_margin - g)
        result.straightness_at_target = g
        if not stats.get("success", False):
            result.status = "solver_failed"
            result.message = (
                f"IPOPT did not converge ({result.ipopt_status}) after {result.iterations} iterations; best point "
                f"ac_a = {result.ac_a:.6g}, ac_t = {result.ac_t:.6g} s, constraint violation "
                f"{result.constraint_violation:.3g}. This is not an optimum. Try a better initial guess, a looser "
                "AmplitudeOptions.tol or more max_iter"
            )
        elif verify:
            self._verify(result)
        if result.status == "optimal" and result.ipopt_status != "Solve_Succeeded":
            # stats['success'] is true at IPOPT's acceptable level too: verified, but not certified optimal
            result.status = "acceptable"
            result.message += f"; IPOPT stopped at its acceptable level ({result.ipopt_status}), not optimal"
        if keep_trajectory and result.ac_a is not None:
            result.trajectory = self.run(result.ac_a, result.ac_t)
            if result.extension_time is None:
                result.extension_time = extension_time(result.trajectory, o.threshold)
        result.wall_time = time.perf_counter() - start
        return result

    def _verify(self, result: AmplitudeResult) -> None:
        """The plain-simulation checks of an IPOPT answer (fills ``result.verification``)."""
        o = self.options
        a, ac_t = result.ac_a, result.ac_t
        s_opt = self.straightness(a, ac_t)
        below = max(o.ac_a_min, a - o.margin)
        s_below = self.straightness(below, ac_t) if below < a else None
        check: dict[str, Any] = {
            "straightness_at_optimum": s_opt,
            "extended_at_optimum": s_opt >= o.threshold,
            "margin": o.margin,
            "straightness_below": s_below,
            "not_extended_below": True if s_below is None else s_below < o.threshold,
            "xtol": CERTIFY_XTOL,
        }
        runs = self.plain_runs
        try:
            if self.extended(o.ac_a_min, ac_t):
                check["bracket"] = [o.ac_a_min, o.ac_a_min]
            else:
                check["bracket"] = list(self.bracket(CERTIFY_XTOL, ac_t))
            check["bracketed_ac_a"] = check["bracket"][1]
            check["bracket_agrees"] = abs(check["bracketed_ac_a"] - a) <= o.verify_tolerance
        except (RuntimeError, ValueError) as exc:
            check["bracket"] = check["bracketed_ac_a"] = None
            check["bracket_agrees"] = False
            check["bracket_error"] = str(exc)
        check["bracket_runs"] = self.plain_runs - runs
        check["tolerance"] = o.verify_tolerance
        run = self.run(a, ac_t)
        impossible = run.impossible_state  # at the output step: a* is the model's answer either way
        check["physically_possible"] = impossible is None
        check["impossible_state"] = impossible
        result.verification = check
        result.extension_time = extension_time(run, o.threshold)
        failed = [k for k in ("extended_at_optimum", "not_extended_below", "bracket_agrees") if not check[k]]
        if failed:
            result.status = "not_verified"
            result.message = (
                f"IPOPT converged to ac_a = {a:.6g}, but the plain-simulation check(s) {', '.join(failed)} failed "
                f"(the bracketing root finder gives {check.get('bracketed_ac_a')}); see verification. Try a "
                "tighter rtol"
            )
        else:
            lo, hi = check["bracket"]
            result.message = (
                f"minimal ac_a = {a:.5g} extends the arm by T* = {result.target_time:g} s (plain simulations: "
                f"a* in [{lo:.7g}, {hi:.7g}])"
            )
        if impossible:
            result.message += (
                f"; its motion is not physically possible ({impossible}, seen at the output step of "
                f"{self.simulator.options.output_step:g} s): a* is the model's answer, not a real arm's"
            )


def minimal_amplitude(
    target: ReachTarget | float | None = None,
    *arm_and_wave: Any,
    solver_options: SolverOptions | None = None,
    options: AmplitudeOptions | None = None,
    initial_guess: float | None = None,
    verify: bool = True,
    backend: str | None = None,
    model: ArmModel | None = None,
    **target_fields: Any,
) -> AmplitudeResult:
    """The smallest ac_a that extends the arm by the target's T* (see :class:`AmplitudeProblem`).

    ``minimal_amplitude(ReachTarget(0.8, arm, wave))``; the separate arguments of earlier
    releases (``minimal_amplitude(0.8, arm, wave, ac_t=..., free_ac_t=...)``) still work.
    """
    problem = AmplitudeProblem(
        target, *arm_and_wave, solver_options=solver_options, options=options, backend=backend, model=model,
        **target_fields,
    )  # fmt: skip
    return problem.solve(initial_guess, verify=verify)
