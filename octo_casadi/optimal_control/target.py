"""What the minimal-amplitude problem must reach: :class:`ReachTarget`.

A reach target is the question of Y05 part II, apart from how it is solved: the arm, the
shape of the travelling wave (Y05 Eqs. 12-13: profile, beta, i0, termination), the target
time T* and the travelling time ac_t (given, the default ratio of T*, or a second decision
variable). How it is solved (integrator and tolerances: :class:`SolverOptions`; bounds,
threshold, IPOPT and verification settings: :class:`AmplitudeOptions`; the backend) is given
beside it, to :class:`~octo_casadi.optimal_control.amplitude.AmplitudeProblem`,
:func:`~octo_casadi.optimal_control.amplitude.minimal_amplitude` and
:func:`~octo_casadi.optimal_control.curve.amplitude_curve`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Any

from ..model.activation import TravellingWave
from ..parameters import AmplitudeOptions, ArmParameters, ParameterError, WaveParameters

__all__ = ["MAX_TARGET_TIME", "ReachTarget"]

MAX_TARGET_TIME = 60.0
"""The latest target time [s] (our choice: the paper's reaches last about a second)."""


def _positive_time(name: str, value: Any, high: float | None = None) -> float:
    allowed = f"a number > 0{f' and <= {high:g}' if high is not None else ''} s"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"ReachTarget.{name} = {value!r} is not a number: use {allowed}")
    value = float(value)
    if not math.isfinite(value) or value <= 0 or (high is not None and value > high):
        raise ParameterError(f"ReachTarget.{name} = {value:g} s is out of range: use {allowed}")
    return value


@dataclass(frozen=True)
class ReachTarget:
    """The arm, the wave's shape, T* and the travelling time of one minimal-amplitude problem.

    Parameters
    ----------
    target_time : T* [s], in (0, 60]: the time by which the arm must be extended.
    params : the arm (default: the paper's).
    wave : the wave's shape (profile, beta, i0, termination), as :class:`WaveParameters` or a
        :class:`TravellingWave`; its ac_a and ac_t are not used (the problem sets them).
    ac_t : the travelling time [s], > 0; None (default): ``AmplitudeOptions.ac_t_ratio * T*``.
        With ``free_ac_t`` it is the initial guess.
    free_ac_t : make ac_t a second decision variable in [ac_t_min, ac_t_max] of the options.

    Values are validated on construction; an error names the field, the value and what is
    allowed. "Extended" means straightness S(T*) >= ``AmplitudeOptions.threshold``.
    """

    target_time: float
    params: ArmParameters = field(default_factory=ArmParameters)
    wave: WaveParameters = field(default_factory=WaveParameters)
    ac_t: float | None = None
    free_ac_t: bool = False

    def __post_init__(self) -> None:
        set_field = object.__setattr__.__get__(self)
        set_field("target_time", _positive_time("target_time", self.target_time, MAX_TARGET_TIME))
        if self.params is None:
            set_field("params", ArmParameters())
        if self.wave is None:
            set_field("wave", WaveParameters())
        if isinstance(self.wave, TravellingWave):  # the command simulate() takes: its shape is what matters
            set_field("wave", self.wave.wave)
        for name, kind in (("params", ArmParameters), ("wave", WaveParameters)):
            if not isinstance(getattr(self, name), kind):
                raise ParameterError(
                    f"ReachTarget.{name} = {getattr(self, name)!r} is not allowed: use a {kind.__name__} (or None)"
                )
        if self.ac_t is not None:
            set_field("ac_t", _positive_time("ac_t", self.ac_t))
        if not isinstance(self.free_ac_t, bool):
            raise ParameterError(f"ReachTarget.free_ac_t = {self.free_ac_t!r} is not allowed: use True or False")

    @classmethod
    def of(
        cls,
        target: ReachTarget | float | None = None,
        params: ArmParameters | None = None,
        wave: WaveParameters | TravellingWave | None = None,
        *,
        target_time: float | None = None,
        ac_t: float | None = None,
        free_ac_t: bool = False,
    ) -> ReachTarget:
        """A target from a :class:`ReachTarget`, or from the separate arguments of earlier releases
        (``minimal_amplitude(0.8, arm, wave, ac_t=..., free_ac_t=...)``); not both."""
        if isinstance(target, ReachTarget):
            beside = {"params": params, "wave": wave, "target_time": target_time, "ac_t": ac_t}
            given = [n for n, v in beside.items() if v is not None] + (["free_ac_t"] if free_ac_t else [])
            if given:
                raise TypeError(f"give {', '.join(given)} in the ReachTarget, not beside it")
            return target
        if target is not None and target_time is not None:
            raise TypeError("target_time is given twice (first argument and keyword)")
        return cls(target if target is not None else target_time, params, wave, ac_t, free_ac_t)  # type: ignore[arg-type]

    def replace(self, **changes: Any) -> ReachTarget:
        """A copy with some fields changed (validated again), e.g. another target time."""
        return dataclasses.replace(self, **changes)

    def travelling_time(self, options: AmplitudeOptions) -> float:
        """ac_t [s]: the given one, or ``options.ac_t_ratio * T*``."""
        return options.ac_t_ratio * self.target_time if self.ac_t is None else self.ac_t
