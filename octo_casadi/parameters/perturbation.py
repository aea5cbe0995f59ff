"""An external perturbation of the arm (Y05 part II): a force pulse or a water current."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from .fields import ParameterError, Validated, param

__all__ = ["PerturbationParameters"]


@dataclass(frozen=True)
class PerturbationParameters(Validated):
    """An external perturbation of the arm (Y05 part II: activation resists perturbations).

    Y05 part II (J Neurophysiol 94:1459-1468) perturbs the reaching arm from outside and asks
    whether stronger activation keeps the kinematics; the form of the perturbation is our
    choice. ``kind`` selects it:

    * ``"pulse"``: a force ``window(t) (force_x, force_y) / m`` on each of the m masses of the
      mass pairs in the region (the total force is (force_x, force_y) while the window is 1);
    * ``"current"``: the water around the masses of the region moves at
      ``window(t) (velocity_x, velocity_y)``; the drag of Y05 Eqs. 6-7 then acts on the velocity
      relative to the water;
    * ``"none"``: no perturbation (the default; the model is then exactly the unperturbed one).

    ``window(t)`` rises from 0 at ``start`` to 1 at ``start + ramp`` and falls back to 0 at
    ``start + duration``, with a C2 smoothstep ``10 x^3 - 15 x^4 + 6 x^5`` on each ramp
    (docs/model.md), so a pulse's impulse is ``force * (duration - ramp)``.

    The vectors are stored as scalar components (our choice, not (x, y) tuples): every field
    then round-trips unchanged through TOML, JSON trajectory metadata and sweeps, and a sweep
    can vary one component (``perturbation.force_y``).
    """

    kind: Literal["none", "pulse", "current"] = param(
        "none",
        "-",
        "our choice: Y05 part II perturbs the arm from outside; a force pulse on a region of the arm, "
        "or a water current seen by the drag; 'none' leaves the model unchanged",
        choices=("none", "pulse", "current"),
    )
    force_x: float = param(
        0.0,
        "N",
        "our choice: x of the total force of a pulse, shared equally by the masses it acts on (for scale: "
        "the arm weighs 0.2 N in air and 4 mN in water, a base muscle pulls up to about 9 N)",
    )
    force_y: float = param(0.0, "N", "our choice: y of the total force of a pulse (the arm's lateral direction)")
    velocity_x: float = param(
        0.0, "m/s", "our choice: x of the velocity of a uniform water current (the reach moves at 0.2-0.6 m/s)"
    )
    velocity_y: float = param(0.0, "m/s", "our choice: y of the velocity of a uniform water current")
    start: float = param(0.1, "s", "our choice: when the window starts to rise", low=0.0)
    duration: float = param(
        0.05, "s", "our choice: from the start of the rise to the end of the fall", low=0.0, low_open=True
    )
    ramp: float = param(
        0.005,
        "s",
        "our choice: 5 ms C2 smoothstep rise and fall; a smooth window keeps the integrator's error control "
        "and the sensitivities well behaved without switching times in the grid; 0 is a rectangular window",
        low=0.0,
    )
    region_start: float | None = param(
        None,
        "arm length",
        "our choice: the perturbed mass pairs are those with rest position i/n in [region_start, region_end] "
        "(the clamped base pair never takes a pulse); None: 0.5 for a pulse (the distal half, where a push "
        "bends the arm most), 0 for a current (the whole arm meets it)",
        low=0.0,
        high=1.0,
        optional=True,
    )
    region_end: float = param(1.0, "arm length", "our choice: the tip (see region_start)", low=0.0, high=1.0)

    def _check_relations(self) -> None:
        if self.ramp > 0.5 * self.duration:
            raise ParameterError(
                f"PerturbationParameters.ramp = {self.ramp:g} s is out of range: use a value <= duration / 2 = "
                f"{0.5 * self.duration:g} s (rise and fall must not overlap)"
            )
        lo = self.region[0]
        if not lo < self.region_end:
            raise ParameterError(
                f"PerturbationParameters.region_end = {self.region_end:g} arm length is out of range: use a value "
                f"> region_start = {lo:g} (0 <= region_start < region_end <= 1, fractions of the arm length)"
            )

    @property
    def region(self) -> tuple[float, float]:
        """(from, to) [arm length]: region_start (or the kind's default) and region_end."""
        if self.region_start is not None:
            return (self.region_start, self.region_end)
        return (0.0 if self.kind == "current" else 0.5, self.region_end)

    @property
    def force(self) -> tuple[float, float]:
        """(force_x, force_y) [N]."""
        return (self.force_x, self.force_y)

    @property
    def velocity(self) -> tuple[float, float]:
        """(velocity_x, velocity_y) [m/s]."""
        return (self.velocity_x, self.velocity_y)
