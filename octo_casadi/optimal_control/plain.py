"""The plain simulations of one reach target: S(T*) for a command, and brackets of the minimal amplitude.

:class:`ReachSimulations` runs the target's arm over [0, T*] for a given amplitude (and travelling
time), once per command (cached), and measures the straightness S(T*) there. It finds brackets
[lo, hi] of the minimal extending amplitude a*, not extended at lo and extended at hi, with Brent's
bracketing root finder on the log gap of S (:meth:`ReachSimulations.bracket`). These are the
optimiser-independent facts that :class:`~octo_casadi.optimal_control.amplitude.AmplitudeProblem`
starts IPOPT from and verifies its answer by.
"""

from __future__ import annotations

import numpy as np

from ..analysis import extension_time, straightness
from ..codegen import find_compiler
from ..model.activation import TravellingWave
from ..model.arm import ArmModel
from ..parameters import AmplitudeOptions, ParameterError, SolverOptions, check_optional_types
from ..simulate import Simulator
from ..trajectory import Trajectory
from .measure import log_gap
from .target import ReachTarget

__all__ = ["CERTIFY_XTOL", "START_XTOL", "ReachSimulations"]

CERTIFY_XTOL = 1.0e-6
"""Width of the bracket [lo, hi] of plain simulations, not extended at lo and extended at hi, that the
verification pins a* into (our choice: far below the agreement asked of IPOPT, verify_tolerance)."""

START_XTOL = CERTIFY_XTOL
"""Width of the plain-simulation bracket IPOPT starts from (our choice: the verification's own, so its
bracket costs no further run. Measured on `octo-arm optimize --target-time 0.8`, warm, three rounds
alternated with 1e-4: 0.3-1.2 s less per process (Brent's last steps cost 0.15 s each and the
verification's bracket reuses them; IPOPT takes 4 iterations from either start)."""

EPS = float(np.finfo(float).eps)


class ReachSimulations:
    """Plain simulations over [0, T*] of one :class:`ReachTarget`, each command run once.

    Parameters
    ----------
    target : the arm, the wave's shape, T* and the travelling time.
    solver_options : integrator and tolerances (duration and output step: set from T*).
    options : bounds and threshold (and the rest of the problem's settings).
    backend : 'auto' (default with a C compiler), 'compiled' or 'vm'.
    model : a prebuilt model of the target's arm to reuse.
    """

    def __init__(
        self,
        target: ReachTarget,
        *,
        solver_options: SolverOptions | None = None,
        options: AmplitudeOptions | None = None,
        backend: str | None = None,
        model: ArmModel | None = None,
    ) -> None:
        self.target = target
        check_optional_types(
            "minimal amplitude",
            ("solver_options", solver_options, SolverOptions),
            ("options", options, AmplitudeOptions),
        )
        self.options = options or AmplitudeOptions()
        self.target_time = self.target.target_time
        self.free_ac_t = self.target.free_ac_t
        ac_t = self.target.travelling_time(self.options)
        self.wave = self.target.wave.replace(ac_a=self.options.ac_a_max, ac_t=ac_t)  # validates ac_t
        if self.free_ac_t and not self.options.ac_t_min <= self.wave.ac_t <= self.options.ac_t_max:
            raise ParameterError(
                f"ac_t = {self.wave.ac_t:g} s is out of range: use a value in [ac_t_min, ac_t_max] = "
                f"[{self.options.ac_t_min:g}, {self.options.ac_t_max:g}] s"
            )
        base = solver_options or SolverOptions()
        step = min(base.output_step, self.target_time)
        self.solver_options = base.replace(duration=self.target_time, output_step=step)
        backend = backend or ("auto" if find_compiler() else "vm")
        self.simulator = Simulator(
            self.target.params, TravellingWave(self.wave), self.solver_options.replace(backend=backend), model=model
        )
        self.model = self.simulator.model
        self.x0 = self.simulator.initial_state()
        self.backend = backend
        self._runs: dict[tuple[float, float], Trajectory] = {}

    def command(self, ac_a: float, ac_t: float | None = None) -> TravellingWave:
        """The wave with the given amplitude (and travelling time)."""
        return TravellingWave(self.wave.replace(ac_a=float(ac_a), ac_t=float(ac_t or self.wave.ac_t)))

    def run(self, ac_a: float, ac_t: float | None = None) -> Trajectory:
        """The plain simulation over [0, T*] of a command; cached, so every check reuses it."""
        key = (float(ac_a), float(ac_t or self.wave.ac_t))
        if key not in self._runs:
            self._runs[key] = self.simulator.run(self.command(*key))
        return self._runs[key]

    @property
    def plain_runs(self) -> int:
        """How many plain simulations over [0, T*] this problem has run (each command once)."""
        return len(self._runs)

    def straightness(self, ac_a: float, ac_t: float | None = None) -> float:
        """S(T*) [-] of the plain simulation (the verification's measure)."""
        traj = self.run(ac_a, ac_t)
        if traj.status != "success":
            raise RuntimeError(
                f"simulation at ac_a = {ac_a:.6g}, ac_t = {ac_t or self.wave.ac_t:.6g} s failed: {traj.message}"
            )
        return float(straightness(traj)[-1])

    def extended(self, ac_a: float, ac_t: float | None = None) -> bool:
        """Whether the plain simulation is extended at T*."""
        return self.straightness(ac_a, ac_t) >= self.options.threshold

    def reach_time(self, ac_a: float, ac_t: float | None = None, horizon: float | None = None) -> float | None:
        """Extension time [s] of a plain simulation over ``horizon`` (default max(2 T*, T* + 1 s))."""
        horizon = horizon or max(2.0 * self.target_time, self.target_time + 1.0)
        sim = Simulator(
            self.model.params,
            self.command(ac_a, ac_t),
            self.simulator.options.replace(duration=horizon),
            model=self.model,
        )
        traj = sim.run()
        return extension_time(traj, self.options.threshold)

    def bisect(self, lo: float | None = None, hi: float | None = None, ac_t: float | None = None) -> float:
        """Smallest extending ac_a by bisection on plain simulations, to verify_tolerance / 2.

        Requires S(lo) < threshold <= S(hi) (default: the amplitude bounds).
        """
        lo = self.options.ac_a_min if lo is None else lo
        hi = self.options.ac_a_max if hi is None else hi
        if self.extended(lo, ac_t) or not self.extended(hi, ac_t):
            raise ValueError(f"bisection needs a bracket: ac_a = {lo:g} not extended, {hi:g} extended")
        while hi - lo > 0.5 * self.options.verify_tolerance:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if self.extended(mid, ac_t) else (mid, hi)
        return hi

    def bracket(
        self, xtol: float = CERTIFY_XTOL, ac_t: float | None = None, level: float | None = None
    ) -> tuple[float, float]:
        """(lo, hi) with hi - lo <= ``xtol`` and S(lo) < level <= S(hi) [-] on plain simulations.

        Brent's bracketing root finder (:func:`scipy.optimize.brentq`) on the log gap of S(T*; ac_a)
        minus that of ``level`` (default: the threshold), started from the tightest bracket that
        the plain runs made so far give (at least the amplitude bounds). Each value is a plain
        simulation; both ends of the returned bracket are simulated. Raises ValueError if
        the bounds do not bracket the level.
        """
        from scipy.optimize import brentq  # here: scipy.optimize costs a noticeable import

        level = self.options.threshold if level is None else float(level)
        lo, hi = self._known_bracket(level, ac_t)
        if hi - lo > xtol:
            brentq(lambda a: log_gap(self.straightness(a, ac_t)) - log_gap(level), lo, hi, xtol=xtol, rtol=4 * EPS)
            lo, hi = self._known_bracket(level, ac_t)
            while hi - lo > xtol:  # brentq's last two points bracket its root within xtol; made sure here
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if self.straightness(mid, ac_t) >= level else (mid, hi)
        return lo, hi

    def _known_bracket(self, level: float, ac_t: float | None) -> tuple[float, float]:
        """The tightest (lo, hi) with S(lo) < level <= S(hi) among the plain runs made so far (bounds included)."""
        o = self.options
        key_t = float(ac_t or self.wave.ac_t)
        if self.straightness(o.ac_a_min, ac_t) >= level or self.straightness(o.ac_a_max, ac_t) < level:
            raise ValueError(f"ac_a in [{o.ac_a_min:g}, {o.ac_a_max:g}] does not bracket S(T*) = {level:g}")
        runs = {a: self.straightness(a, ac_t) for (a, t), traj in self._runs.items() if t == key_t and traj.success}
        hi = min(a for a, S in runs.items() if S >= level)
        lo = max(a for a, S in runs.items() if S < level and a < hi)  # a sign change, also if S is not monotone
        return lo, hi
