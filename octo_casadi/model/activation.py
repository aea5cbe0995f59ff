"""Activation commands: per-segment activation a_i(t) in [0, 1] as CasADi expressions.

An activation source turns time t, a parameter vector theta (the integrator's ``p``,
constant over a run, differentiable) and a control vector u (the integrator's ``u``,
piecewise constant on the integration grid) into the n segment activations. The model
itself only sees the activations, so every command reuses the same physics.

* :class:`TravellingWave`: the sigmoid wave of Y05 Eqs. 12-13 with a constant-velocity or
  bell-shaped (minimum-jerk, footnote 7) front, optionally terminated (Fig. 8F);
  theta = (ac_a, ac_t).
* :class:`PiecewiseConstantActivation`: values on a time grid; u = the n activations.
* :class:`ExpressionActivation`: any CasADi function of t returning n activations.
"""

from __future__ import annotations

import base64
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import casadi as ca
import numpy as np

from ..parameters import ParameterError, WaveParameters, parameters_from_dict

__all__ = [
    "Activation",
    "ExpressionActivation",
    "PiecewiseConstantActivation",
    "TravellingWave",
    "activation_from_metadata",
    "minimum_jerk_position",
    "termination_envelope",
]


class Activation(ABC):
    """A command: how segment activations depend on time, parameters and controls."""

    n_parameters: int = 0
    n_controls: int = 0
    parameter_names: tuple[str, ...] = ()

    @abstractmethod
    def expression(self, t: ca.SX, theta: ca.SX, u: ca.SX, n_segments: int) -> ca.SX:
        """Segment activations (n_segments x 1), an expression in t [s], theta and u."""

    def parameter_values(self) -> np.ndarray:
        """Numeric value of theta for this command."""
        return np.zeros(0)

    def switch_times(self) -> np.ndarray:
        """Times [s] at which u changes; the integrator's grid must contain them."""
        return np.zeros(0)

    def control_values(self, interval_starts: np.ndarray, n_segments: int) -> np.ndarray:
        """u on each integration interval, shape (n_controls, len(interval_starts))."""
        return np.zeros((0, len(interval_starts)))

    @abstractmethod
    def metadata(self) -> dict[str, Any]:
        """A JSON-serialisable description from which :func:`activation_from_metadata` rebuilds it."""

    def structure(self) -> Any:
        """What the built expression depends on besides theta and u (a hashable key).

        Two commands with equal structure can share one integrator and differ only in
        their parameter values and controls.
        """
        return type(self).__name__

    def check(self, n_segments: int) -> None:  # noqa: B027 (optional hook, no-op by default)
        """Raise :class:`ParameterError` if the command does not fit an arm of n segments."""

    def check_range(self, times: np.ndarray) -> None:  # noqa: B027 (optional hook, no-op by default)
        """Raise :class:`ParameterError` if an activation leaves [0, 1] at one of ``times`` [s].

        For commands whose values are not checked when they are made (expressions).
        """


def minimum_jerk_position(u):
    """Fraction of the path covered by a minimum-jerk movement at normalised time u in [0, 1].

    The integral of Y05 footnote 7's velocity, 10 u^3 - 15 u^4 + 6 u^5; its velocity and
    acceleration vanish at both ends, so clamping u to [0, 1] keeps it twice differentiable.
    """
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def termination_envelope(n_segments: int, wave: WaveParameters) -> np.ndarray:
    """Amplitude factor of each segment for a terminated wave (Y05 Fig. 8F).

    1 up to ``termination_position - termination_length`` (fractions of the arm), falling
    linearly to 0 at ``termination_position`` (evaluated at each segment's centre), 0 beyond.
    All ones if the wave is not terminated.
    """
    if wave.termination_position is None:
        return np.ones(n_segments)
    centre = (np.arange(n_segments) + 0.5) / n_segments
    return np.clip((wave.termination_position - centre) / wave.termination_length, 0.0, 1.0)


class TravellingWave(Activation):
    """Sigmoid stiffening wave travelling from base to tip (Y05 Eqs. 12-13, Fig. 5).

    a(t, i) = ac_a / 2 [1 + tanh(beta (xi(t) - i + i0))] e_i, for i = 1..n, where xi is the
    front's position in segments and e_i the termination envelope. theta = (ac_a, ac_t).
    """

    n_parameters = 2
    parameter_names = ("ac_a", "ac_t")

    def __init__(self, wave: WaveParameters | None = None, **changes: Any) -> None:
        wave = wave or WaveParameters()
        self.wave = wave.replace(**changes) if changes else wave

    def front_position(self, t, ac_t, n_segments: int):
        """Front position xi(t) in segments (constant velocity or minimum jerk)."""
        if self.wave.profile == "constant":
            return n_segments * t / ac_t
        return n_segments * minimum_jerk_position(ca.fmin(ca.fmax(t / ac_t, 0.0), 1.0))

    def expression(self, t, theta, u, n_segments):
        ac_a, ac_t = theta[0], theta[1]
        xi = self.front_position(t, ac_t, n_segments)
        i = ca.DM(np.arange(1, n_segments + 1))
        envelope = ca.DM(termination_envelope(n_segments, self.wave))
        return 0.5 * ac_a * (1.0 + ca.tanh(self.wave.beta * (xi - i + self.wave.i0))) * envelope

    def parameter_values(self) -> np.ndarray:
        return np.array([self.wave.ac_a, self.wave.ac_t])

    def structure(self) -> Any:
        fixed = asdict(self.wave)
        del fixed["ac_a"], fixed["ac_t"]
        return ("TravellingWave", tuple(sorted(fixed.items())))

    def metadata(self) -> dict[str, Any]:
        return {"kind": "travelling_wave", "wave": asdict(self.wave)}


class PiecewiseConstantActivation(Activation):
    """Segment activations held constant between grid times.

    Parameters
    ----------
    times : increasing start times of the pieces [s], shape (K,); the first piece also
        holds before times[0], the last one until the end of the run.
    values : activations of each piece, shape (K, n_segments), in [0, 1].
    """

    def __init__(self, times, values) -> None:
        try:
            self.times = np.asarray(times, dtype=float).ravel()
        except (TypeError, ValueError):
            raise ParameterError(
                f"PiecewiseConstantActivation.times = {times!r} is not a sequence of numbers [s]"
            ) from None
        try:
            self.values = np.atleast_2d(np.asarray(values, dtype=float))
        except (TypeError, ValueError):
            raise ParameterError(
                f"PiecewiseConstantActivation.values = {values!r} is not an array of numbers in [0, 1]"
            ) from None
        if self.values.shape[0] != self.times.size:
            raise ParameterError(
                f"PiecewiseConstantActivation.values has {self.values.shape[0]} rows: use one per "
                f"entry of times ({self.times.size})"
            )
        if self.times.size == 0 or np.any(np.diff(self.times) <= 0):
            raise ParameterError("PiecewiseConstantActivation.times must be a non-empty increasing sequence [s]")
        if np.any(~np.isfinite(self.values)) or np.any(self.values < 0) or np.any(self.values > 1):
            bad = self.values[~((self.values >= 0) & (self.values <= 1))]
            raise ParameterError(
                f"PiecewiseConstantActivation.values contains {bad.flat[0]!r}: activations must lie in [0, 1]"
            )
        self.n_controls = self.values.shape[1]

    def check(self, n_segments: int) -> None:
        if self.n_controls != n_segments:
            raise ParameterError(
                f"PiecewiseConstantActivation.values has {self.n_controls} columns: use one per segment ({n_segments})"
            )

    def expression(self, t, theta, u, n_segments):
        return u

    def switch_times(self) -> np.ndarray:
        return self.times

    def structure(self) -> Any:
        return ("PiecewiseConstantActivation", tuple(self.times.tolist()), self.n_controls)

    def control_values(self, interval_starts, n_segments):
        idx = np.searchsorted(self.times, np.asarray(interval_starts) + 1e-12, side="right") - 1
        return self.values[np.clip(idx, 0, self.times.size - 1)].T

    def metadata(self) -> dict[str, Any]:
        return {"kind": "piecewise_constant", "times": self.times.tolist(), "values": self.values.tolist()}


class ExpressionActivation(Activation):
    """Activations given by a CasADi expression of time.

    Parameters
    ----------
    function : a ``casadi.Function`` of one scalar input t [s] returning n activations, or a
        Python callable taking a scalar ``casadi.SX`` t and returning an SX expression of n
        entries (it is traced once into a Function).
    """

    def __init__(self, function: ca.Function | Callable[[ca.SX], Any], n_segments: int | None = None) -> None:
        if not isinstance(function, ca.Function):
            if not callable(function):
                raise ParameterError(
                    f"ExpressionActivation.function = {function!r} is not allowed: use a casadi.Function of t or a "
                    "callable t -> n activations"
                )
            t = ca.SX.sym("t")
            value = function(t)
            if isinstance(value, (list, tuple)):  # a plain list of n expressions
                value = ca.vertcat(*value)
            function = ca.Function("activation", [t], [ca.vec(ca.SX(value))], ["t"], ["a"])
        if function.n_in() != 1 or function.size1_in(0) * function.size2_in(0) != 1:
            raise ParameterError("ExpressionActivation.function must take exactly one scalar input t [s]")
        self.function = function

    def check(self, n_segments: int) -> None:
        n_out = self.function.size1_out(0) * self.function.size2_out(0)
        if n_out != n_segments:
            raise ParameterError(
                f"ExpressionActivation.function returns {n_out} activations: use one per segment ({n_segments})"
            )

    def check_range(self, times: np.ndarray) -> None:
        times = np.asarray(times, dtype=float)
        values = np.asarray(self.function.map(len(times))(times[None, :]))  # (n, len(times))
        bad = (values < -1e-12) | (values > 1.0 + 1e-12) | ~np.isfinite(values)
        if bad.any():
            seg, k = np.argwhere(bad)[0]
            raise ParameterError(
                f"ExpressionActivation: the activation of segment {seg + 1} is {values[seg, k]:.6g} at t = "
                f"{times[k]:.6g} s, out of range: activations must lie in [0, 1] at all times"
            )

    def expression(self, t, theta, u, n_segments):
        return ca.vec(self.function(t))

    def structure(self) -> Any:
        return ("ExpressionActivation", self.function.serialize())

    def metadata(self) -> dict[str, Any]:
        blob = self.function.serialize()
        return {"kind": "expression", "function": base64.b64encode(blob.encode()).decode()}


def activation_from_metadata(data: dict[str, Any]) -> Activation:
    """Rebuild an activation command from :meth:`Activation.metadata`."""
    kind = data.get("kind")
    if kind == "travelling_wave":
        return TravellingWave(parameters_from_dict(WaveParameters, data["wave"], "activation.wave"))
    if kind == "piecewise_constant":
        return PiecewiseConstantActivation(data["times"], data["values"])
    if kind == "expression":
        return ExpressionActivation(ca.Function.deserialize(base64.b64decode(data["function"]).decode()))
    raise ParameterError(
        f"activation.kind = {kind!r} is not allowed: use travelling_wave, piecewise_constant or expression"
    )
