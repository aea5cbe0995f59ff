"""Parameters of the arm model, with units and provenance.

Every quantity of the model is a field of a frozen dataclass below. Each field carries
its unit, its source (paper equation or section, or "our choice" with the reason) and
its allowed range in ``dataclasses.field(metadata=...)``; values are validated when the
object is built, so a bad value fails where it enters, with a message that names the
parameter, the value and what is allowed.

Source abbreviations: "Y05" is Yekutieli et al., J Neurophysiol 94:1443-1458 (2005),
part I of the paper this package implements.

The default :class:`ArmParameters` is the paper's standard arm.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, TypeVar

from .constants import DEFAULT_STRAIGHTNESS_THRESHOLD, STANDARD_GRAVITY

__all__ = [
    "AmplitudeOptions",
    "ArmParameters",
    "ConstraintParameters",
    "DragParameters",
    "EnvironmentParameters",
    "GeometryParameters",
    "InitialShapeParameters",
    "LinearMuscleParameters",
    "MuscleParameters",
    "NonlinearMuscleParameters",
    "ParameterError",
    "PerturbationParameters",
    "SolverOptions",
    "WaveParameters",
    "check_optional_types",
    "describe_parameters",
    "parameters_from_dict",
]


class ParameterError(ValueError):
    """A parameter has a value outside its allowed range or of the wrong type."""


def check_optional_types(where: str, *checks: tuple[str, Any, type]) -> None:
    """Raise :class:`ParameterError` for the first (name, value, type) whose value is neither None nor of that type."""
    for name, value, kind in checks:
        if value is not None and not isinstance(value, kind):
            raise ParameterError(f"{where}: {name} = {value!r} is not allowed: use a {kind.__name__} (or None)")


def param(
    default: Any,
    unit: str,
    source: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    choices: tuple[Any, ...] | None = None,
    integer: bool = False,
    optional: bool = False,
) -> Any:
    """A dataclass field with unit, source and allowed range recorded in its metadata."""
    meta = {
        "unit": unit,
        "source": source,
        "low": low,
        "high": high,
        "low_open": low_open,
        "high_open": high_open,
        "choices": choices,
        "integer": integer,
        "optional": optional,
    }
    return field(default=default, metadata=meta)


def _allowed(meta: dict[str, Any]) -> str:
    if meta["choices"] is not None:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    lo, hi = meta["low"], meta["high"]
    kind = "an integer" if meta["integer"] else "a number"
    parts = []
    if lo is not None:
        parts.append(("> " if meta["low_open"] else ">= ") + f"{lo:g}")
    if hi is not None:
        parts.append(("< " if meta["high_open"] else "<= ") + f"{hi:g}")
    text = kind + (" " + " and ".join(parts) if parts else "")
    if meta["optional"]:
        text += " (or None, the default: in a config file, leave the key out)"
    return text


LARGEST_INTEGER = 2**31 - 1
"""The largest integer any parameter takes (a C int: CasADi's integrator options are ints)."""


def _check_field(owner: str, name: str, value: Any, meta: dict[str, Any]) -> Any:
    """Validate one field and return its normalised value."""
    label = f"{owner}.{name}"
    unit = f" {meta['unit']}" if meta["unit"] not in ("", "-", "1") else ""
    if value is None and meta["optional"]:
        return None
    if meta["choices"] is not None:
        if value not in meta["choices"]:
            raise ParameterError(f"{label} = {value!r} is not allowed: use {_allowed(meta)}")
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{label} = {value!r} is not a number: use {_allowed(meta)}")
    if isinstance(value, numbers.Integral) and abs(int(value)) > LARGEST_INTEGER:
        # beyond a C int (what CasADi's options take), and float() of hundreds of digits overflows
        shown = f"{int(value)}" if abs(int(value)) < 10**30 else f"an integer of {len(str(abs(int(value))))} digits"
        cap = "" if meta["high"] is not None and meta["high"] <= LARGEST_INTEGER else f" (at most {LARGEST_INTEGER})"
        raise ParameterError(f"{label} = {shown} is out of range: use {_allowed(meta)}{cap}")
    if not math.isfinite(value):  # before int(): int(inf) and int(nan) raise their own errors
        raise ParameterError(f"{label} = {value!r} is not finite: use {_allowed(meta)}{unit}")
    if meta["integer"]:
        if float(value) != int(value):
            raise ParameterError(f"{label} = {value!r} is not an integer: use {_allowed(meta)}")
        value = int(value)
        if abs(value) > LARGEST_INTEGER:  # a float such as 1e300 that is a whole number
            raise ParameterError(
                f"{label} = {value:g} is out of range: use {_allowed(meta)} (at most {LARGEST_INTEGER})"
            )
    else:
        value = float(value)
    lo, hi = meta["low"], meta["high"]
    bad = (lo is not None and (value < lo or (meta["low_open"] and value == lo))) or (
        hi is not None and (value > hi or (meta["high_open"] and value == hi))
    )
    if bad:
        raise ParameterError(f"{label} = {value:g}{unit} is out of range: use {_allowed(meta)}{unit}")
    return value


class _Validated:
    """Mixin: validate and normalise every field from its metadata after construction."""

    error_name: ClassVar[str | None] = None
    """The name errors give this group (default: the class name)."""

    def __post_init__(self) -> None:
        owner = self.error_name or type(self).__name__
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if "unit" not in f.metadata:
                group, value = f.default_factory, getattr(self, f.name)  # a nested parameter group
                if dataclasses.is_dataclass(group) and not isinstance(value, group):
                    raise ParameterError(
                        f"{owner}.{f.name} = {value!r} is not allowed: use a {group.__name__} "
                        "(parameters_from_dict builds one from a dict)"
                    )
                continue
            value = _check_field(owner, f.name, getattr(self, f.name), dict(f.metadata))
            object.__setattr__(self, f.name, value)
        self._check_relations()

    def _check_relations(self) -> None:
        """Checks that involve more than one field (overridden where needed)."""

    def replace(self, **changes: Any):
        """A copy with some fields changed (validated again)."""
        names = sorted(f.name for f in dataclasses.fields(self))  # type: ignore[arg-type]
        unknown = sorted(set(changes) - set(names))
        if unknown:
            raise ParameterError(
                f"{self.error_name or type(self).__name__}: unknown parameter(s) {', '.join(unknown)}; "
                f"allowed: {', '.join(names)}"
            )
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


@dataclass(frozen=True)
class GeometryParameters(_Validated):
    """Dimensions and density of the relaxed, straight arm (Y05, 'Arm properties')."""

    length: float = param(0.240, "m", "Y05 Arm properties: 240 mm", low=0.0, low_open=True)
    base_width: float = param(0.015, "m", "Y05 Arm properties: 15 mm", low=0.0, low_open=True)
    tip_width: float = param(0.001, "m", "Y05 Arm properties: 1 mm", low=0.0, low_open=True)
    n_segments: int = param(
        20,
        "-",
        "Y05 model assumption 2: 20 segments. Below 6 the long, thin tip compartment of the "
        "default reach folds for some 30 ms at its start (4 and 5 segments; the simulator "
        "warns): coarse arms serve quick checks, not results. With 2 the default initial "
        "shape folds the first compartment inside out, so 3 is the least",
        low=3,
        high=400,
        integer=True,
    )
    arm_density: float = param(1042.0, "kg/m^3", "Y05 Eq. 2: 1,042 kg/m^3", low=0.0, low_open=True)
    transverse_end_fraction: float = param(
        0.5,
        "-",
        "our choice: a transverse muscle represents the fibres of the half compartments on "
        "either side of its mass pair, so the first and last (one neighbour only) get half "
        "the cross-section A = l_r d of Y05; this conserves muscle volume and makes a "
        "uniform pressure balance a uniformly tensed straight arm. 1.0 is Y05 read literally.",
        low=0.0,
        high=1.0,
        low_open=True,
    )

    mass_area: Literal["relaxed", "target"] = param(
        "relaxed",
        "-",
        "our choice: 'relaxed' (the default, as Y05 states it) takes each compartment's mass from its relaxed "
        "(straight) volume, while its constant-area target is its area in the curled initial posture, up to "
        "4.7% smaller at the bend; 'target' scales each compartment's mass and weight by its target area over "
        "its relaxed area, so that mass = density x the volume the constraint keeps (docs/model.md)",
        choices=("relaxed", "target"),
    )
    rest_shape: Literal["straight", "initial"] = param(
        "straight",
        "-",
        "Y05: the muscles' relaxed lengths are those of the straight arm ('straight', the default), so "
        "the curled initial posture starts far from equilibrium (inner longitudinal muscles at 0.55 l0, "
        "outer ones at 1.05 l0) and part of every reach is passive recoil; 'initial' (our choice): the "
        "relaxed lengths are the muscles' lengths in the initial posture, so the unactivated nonlinear "
        "arm stays where it is without gravity (docs/model.md gives both's effect)",
        choices=("straight", "initial"),
    )

    def _check_relations(self) -> None:
        if self.tip_width > self.base_width:
            raise ParameterError(
                f"GeometryParameters.tip_width = {self.tip_width:g} m is out of range: "
                f"use a value <= base_width = {self.base_width:g} m (the arm tapers to its tip)"
            )
        if self.base_width >= self.length:
            raise ParameterError(
                f"GeometryParameters.base_width = {self.base_width:g} m is out of range: "
                f"use a value < length = {self.length:g} m"
            )


@dataclass(frozen=True)
class EnvironmentParameters(_Validated):
    """The water around the arm and gravity."""

    water_density: float = param(1022.0, "kg/m^3", "Y05 Eq. 2: seawater, 1,022 kg/m^3", low=0.0)
    gravity: float = param(STANDARD_GRAVITY, "m/s^2", "Y05 Eq. 2; 0 switches gravity and buoyancy off", low=0.0)
    kinematic_viscosity: float = param(1.0e-6, "m^2/s", "Y05 drag experiment: nu = 1e-6 m^2/s", low=0.0, low_open=True)


@dataclass(frozen=True)
class NonlinearMuscleParameters(_Validated):
    """Hill-type muscle of Y05 Eq. 10: f = A sigma_max [a F_a(l/l0) F_v(v/vmax) + F_p(l/l0)].

    F_a and F_p are fits to unpublished data in Y05 (Fig. 4A); the shapes chosen here are
    documented in ``docs/model.md`` and in :mod:`octo_casadi.model.muscles`.
    """

    max_stress: float = param(8.0e4, "N/m^2", "Y05 'Values of F_a, F_p': 8.0e4 N/m^2", low=0.0)
    max_shortening_velocity: float = param(
        10.0, "l0/s", "Y05: vmax = 10 muscle lengths per second (Zajac 1989)", low=0.0, low_open=True
    )
    active_zero_length: float = param(
        0.4,
        "l0",
        "Y05 linear-model fit: active and passive force both vanish at 0.4 l0; every F_a shape "
        "(active_curve) is zero at 1 -/+ (1 - this value), the default quartic with zero slope",
        low=0.0,
        high=1.0,
        low_open=True,
        high_open=True,
    )
    passive_slack_length: float = param(
        0.8,
        "l0",
        "Y05 footnote 6: an inactive muscle resists pulling only beyond its relaxed length "
        "(0.8 l0); F_p is exactly zero below it",
        low=0.0,
        high=2.0,
        low_open=True,
    )
    passive_unit_length: float = param(
        1.5,
        "l0",
        "our choice: F_p reaches the peak active force at 1.5 l0, the shape of Y05 Fig. 4A "
        "and of Zajac (1989); F_p(1.0) = 0.023, F_p(1.1) = 0.079",
        low=0.0,
        low_open=True,
    )
    passive_exponent: float = param(
        3.0,
        "-",
        "our choice: F_p = ((l/l0 - slack)_+ / (unit - slack))^3 is C2 at the slack length; "
        "a curve with a kink there stops the trajectory converging as tolerances tighten",
        low=2.0,
        high=8.0,
    )
    active_curve: Literal["quartic", "parabola", "gaussian"] = param(
        "quartic",
        "-",
        "our choice among shapes that peak at l0 and vanish at 0.4 l0 (Y05: the length where both forces "
        "vanish, the linear fit's rest length) and at 1.6 l0 (our choice, symmetric about l0): 'quartic' "
        "(1 - z^2)^2 (ours, zero slope at the ends), 'parabola' 1 - z^2 (ours: the simplest such "
        "polynomial), 'gaussian' (Thelen 2003's Gaussian, narrowed, shifted and rescaled to vanish at "
        "the ends); z = (l/l0 - 1) / (1 - active_zero_length)",
        choices=("quartic", "parabola", "gaussian"),
    )
    active_gaussian_width: float = param(
        0.3,
        "l0",
        "our choice: width b of the 'gaussian' F_a, exp(-((l/l0 - 1)/b)^2); 0.3 puts the ends at 2 b, "
        "where the bell has fallen to exp(-4) = 0.018 before the shift (Thelen 2003's shape factor "
        "gamma = 0.45 in exp(-(l/l0 - 1)^2 / gamma) is b = 0.67, which leaves 0.45 at 0.4 l0, where Y05 "
        "puts zero force)",
        low=0.05,
        high=1.0,
    )
    passive_curve: Literal["cubic", "exponential", "toe_linear"] = param(
        "cubic",
        "-",
        "our choice among shapes that are zero up to the relaxed length 0.8 l0 (Y05 footnote 6) and "
        "rise with zero slope from it: 'cubic' ((l/l0 - slack)/(unit - slack))^k (ours), "
        "'exponential' (adapted from Thelen 2003's exponential: onset moved to the slack length and its "
        "tangent there taken off), 'toe_linear' (ours: quadratic toe then linear, the form of tendon "
        "curves, Zajac 1989, used here for the parallel element); all equal passive_scale at "
        "passive_unit_length",
        choices=("cubic", "exponential", "toe_linear"),
    )
    passive_exponential_shape: float = param(
        4.0,
        "-",
        "Thelen (2003): k_PE = 4, the exponential shape factor of the 'exponential' F_p",
        low=0.5,
        high=20.0,
    )
    passive_toe_fraction: float = param(
        0.5,
        "-",
        "our choice: the 'toe_linear' F_p is quadratic over this fraction of [slack, unit] and "
        "linear beyond (half: no published value for the arm's parallel element)",
        low=0.05,
        high=1.0,
    )
    passive_scale: float = param(
        1.0,
        "-",
        "our choice: F_p is multiplied by this (1: F_p(passive_unit_length) = 1, the peak active "
        "force); scripts/calibrate_passive.py fits it by Y05's T_passive procedure in reverse "
        "(docs/model.md gives the fit for each curve)",
        low=0.0,
    )
    passive_damping: float = param(
        9.0,
        "N s/m^2",
        "our choice: a parallel viscous element of the linear model's alpha0 = 9 N s/m^2 "
        "(Y05 Eq. 11), force alpha0 A / l_r dl/dt. Eq. 10 damps only active muscle (through "
        "F_v), so without it the unactivated distal arm flails undamped and its motion is "
        "not reproducible between tolerances (IDAS and CVODES differ by up to 9% of the arm "
        "length, docs/modelling_choices.json); 0 gives Eq. 10 exactly",
        low=0.0,
    )
    force_velocity_smoothing: float = param(
        0.0,
        "vmax",
        "our choice: 0 is Y05's piecewise-linear F_v exactly; > 0 rounds its two corners "
        "with a softplus of this width (in units of v/vmax)",
        low=0.0,
        high=0.2,
    )

    def _check_relations(self) -> None:
        if self.passive_unit_length <= self.passive_slack_length:
            raise ParameterError(
                "NonlinearMuscleParameters.passive_unit_length = "
                f"{self.passive_unit_length:g} l0 is out of range: use a value > "
                f"passive_slack_length = {self.passive_slack_length:g} l0"
            )


@dataclass(frozen=True)
class LinearMuscleParameters(_Validated):
    """Damped linear spring of Y05 Eq. 11: f = (k0 + kmax a)(l - l_rest) + alpha dl/dt.

    k0, kmax and alpha are stiffness (stress per strain; alpha0 for alpha) times the relaxed
    cross-section over a reference length: the relaxed length (Y05's text) or l0, as
    ``stiffness_length`` says, with the longitudinal/transverse scalings of Y05.
    """

    passive_stiffness: float = param(2000.0, "N/m^2", "Y05 linear model: T_passive = 2,000 N/m^2", low=0.0)
    active_stiffness: float = param(1.32e5, "N/m^2", "Y05 linear model: T_active = 1.32e5 N/m^2", low=0.0)
    damping: float = param(9.0, "N s/m^2", "Y05 linear model: alpha0 = 9 N s/m^2", low=0.0)
    rest_length_ratio: float = param(0.4, "l0", "Y05 linear model: l_rest = 0.4 l0", low=0.0, high=1.0, low_open=True)
    stiffness_length: Literal["relaxed", "optimal"] = param(
        "relaxed",
        "-",
        "Y05's text divides stiffness x cross-section by the relaxed length l_r ('relaxed', "
        "the default); its Fig. 4C line through (0.4, 0) and (1, 1), which is where "
        "T_total = 1.34e5 N/m^2 comes from, implies dividing by l0 ('optimal'), 1/0.8 softer",
        choices=("relaxed", "optimal"),
    )


@dataclass(frozen=True)
class MuscleParameters(_Validated):
    """Which muscle model is used, and how strong the muscle groups are relative to each other."""

    model: Literal["nonlinear", "linear"] = param(
        "nonlinear", "-", "Y05 uses both; most results with the nonlinear one", choices=("nonlinear", "linear")
    )
    relaxed_length_ratio: float = param(
        0.8,
        "l0",
        "Y05: relaxed length = 0.8 l0 (Matzner & Hochner); defines l0 = l_relaxed / 0.8 for both muscle models",
        low=0.0,
        high=1.0,
        low_open=True,
    )
    nonlinear: NonlinearMuscleParameters = field(default_factory=NonlinearMuscleParameters)
    linear: LinearMuscleParameters = field(default_factory=LinearMuscleParameters)
    longitudinal_to_transverse: float = param(
        1.0,
        "-",
        "Y05 Fig. 10A varies it 0.5-2; applied as sqrt(r) on longitudinal and 1/sqrt(r) on "
        "transverse cross-sections (our choice: the ratio changes, the geometric mean does not)",
        low=0.0,
        low_open=True,
    )
    dorsal_to_ventral: float = param(
        1.0,
        "-",
        "Y05 Fig. 10B varies it 0.5-2; applied as sqrt(r) on dorsal and 1/sqrt(r) on ventral "
        "longitudinal cross-sections (our choice, as above)",
        low=0.0,
        low_open=True,
    )
    shear_viscosity: float = param(
        0.0,
        "N s/m^2",
        "our choice, off by default (Y05 has no such element): a viscous element along both "
        "diagonals of every compartment, force alpha_s A / l_d dl_d/dt (the form of Y05 Eq. 11; A "
        "the compartment's longitudinal cross-section, l_d its relaxed diagonal), standing for the "
        "passive viscosity of connective tissue and oblique muscles. It damps the lateral (shear) "
        "modes that no muscle damps to first order and that set the default simulator's step "
        "count: 9 (= alpha0) cuts the standard reach's IDAS steps about fourfold but moves the arm "
        "by up to 4% of its length mid-reach (docs/performance.md)",
        low=0.0,
        high=1.0e4,
    )


@dataclass(frozen=True)
class DragParameters(_Validated):
    """Water drag on each compartment, Y05 Eqs. 6-7."""

    model: Literal["constant", "reynolds", "off"] = param(
        "constant",
        "-",
        "Y05 uses the measured constant coefficients; 'reynolds' uses the Jordan (1992) "
        "curves c_per = 1 + 10 Re^-2/3, c_tan = 0.64 Re^-1/2 that Y05 quotes, with Re_tan on the "
        "compartment's length (our reading of Y05's 'cumulative cylinder's length')",
        choices=("constant", "reynolds", "off"),
    )
    c_per: float = param(1.013, "-", "Y05 drag experiment: 1.013 +/- 0.055", low=0.0)
    c_tan: float = param(0.0256, "-", "Y05 drag experiment: 0.0256 +/- 0.0017", low=0.0)
    sharing: Literal["compartment", "corner"] = param(
        "compartment",
        "-",
        "our choice: 'compartment' computes each compartment's drag from the mean velocity of "
        "its 4 masses and gives each a quarter, like the weight (Y05 gives the drag per segment only); "
        "'corner' gives each mass the drag of a quarter compartment at its own velocity",
        choices=("compartment", "corner"),
    )
    radius: Literal["current", "relaxed"] = param(
        "current",
        "-",
        "our choice: the radius r of the cylinder in P_a = 2 r l and S_a = 2 pi r l (Eqs. 6-7) is half "
        "the compartment's current width (the mean of its transverse muscles), kept for comparable "
        "published results; 'relaxed': half its relaxed width, the depth Y05 keeps constant ('Arm "
        "properties'), the literal and better-founded reading (docs/model.md gives the difference)",
        choices=("current", "relaxed"),
    )
    added_mass: Literal["none", "lateral"] = param(
        "none",
        "-",
        "Y05 has none ('none', the default). 'lateral' (our choice): the potential-flow added mass of a "
        "cylinder moving sideways, rho_w pi r^2 per unit length (r half the relaxed width), none along the "
        "axis, lumped like the masses (a quarter of each neighbouring compartment's on each corner) and "
        "acting across the arm, along each mass pair's transverse muscle; 0.77 of the arm's own mass",
        choices=("none", "lateral"),
    )
    reynolds_velocity_floor: float = param(
        1.0e-4,
        "m/s",
        "our choice: the Reynolds number uses sqrt(v^2 + floor^2) so that Re^-k stays finite "
        "and differentiable at rest; far below arm speeds of 0.2-0.6 m/s",
        low=0.0,
        low_open=True,
    )


@dataclass(frozen=True)
class ConstraintParameters(_Validated):
    """Drift control of the index-reduced constant-area constraints (Baumgarte 1972).

    The constraint c(q) = s(q) - s_c is imposed as c'' + velocity_gain c' + position_gain c = 0.
    The defaults are a critically damped correction with a time constant of 2 ms, short
    against the 1 s reach and long against the integrator's steps.
    """

    velocity_gain: float = param(1000.0, "1/s", "our choice: 2 omega with omega = 500 1/s", low=0.0)
    position_gain: float = param(2.5e5, "1/s^2", "our choice: omega^2 with omega = 500 1/s", low=0.0)


@dataclass(frozen=True)
class InitialShapeParameters(_Validated):
    """The pre-reach posture: curled dorsally near the base, ventral surface up, at rest.

    The centre line keeps its relaxed arc length; its tangent turns by ``curl_angle`` with a
    Gaussian curvature profile centred at ``bend_position`` (our choice: Y05 describes the
    posture, 'curled dorsally near the animal's body with its ventral surface up', not a
    formula). A negative ``curl_angle`` curls the arm ventrally (the mirror image).
    """

    curl_angle: float = param(
        math.pi,
        "rad",
        "our choice: a half turn, so the distal arm points back with its ventral side up",
        low=-2.0 * math.pi,
        high=2.0 * math.pi,
    )
    bend_position: float = param(
        0.2, "arm length", "our choice: the bend sits near the base (Y05 Fig. 6)", low=0.0, high=1.0
    )
    bend_width: float = param(
        0.1, "arm length", "our choice: standard deviation of the curvature profile", low=0.0, low_open=True
    )
    base_angle: float = param(
        0.0, "rad", "our choice: the arm leaves the clamped base along +x, gravity along -y", low=-math.pi, high=math.pi
    )


@dataclass(frozen=True)
class PerturbationParameters(_Validated):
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


@dataclass(frozen=True)
class ArmParameters(_Validated):
    """Everything that defines the arm model (not the command, not the solver)."""

    geometry: GeometryParameters = field(default_factory=GeometryParameters)
    environment: EnvironmentParameters = field(default_factory=EnvironmentParameters)
    muscle: MuscleParameters = field(default_factory=MuscleParameters)
    drag: DragParameters = field(default_factory=DragParameters)
    constraint: ConstraintParameters = field(default_factory=ConstraintParameters)
    initial_shape: InitialShapeParameters = field(default_factory=InitialShapeParameters)
    perturbation: PerturbationParameters = field(default_factory=PerturbationParameters)

    @property
    def n_segments(self) -> int:
        return self.geometry.n_segments


@dataclass(frozen=True)
class WaveParameters(_Validated):
    """The travelling activation command, Y05 Eqs. 12-13 and footnote 7.

    a(t, i) = ac_a / 2 (1 + tanh(beta (xi(t) - i + i0))) for segment i = 1..n (1 proximal),
    where xi(t) is the front's position in segments: t / tau with tau = ac_t / n for the
    constant-velocity front, n * (10 u^3 - 15 u^4 + 6 u^5), u = min(t / ac_t, 1), for the
    bell-shaped (minimum-jerk) front.
    """

    error_name: ClassVar[str] = "TravellingWave"  # what users construct (oc.TravellingWave(ac_a=...)): one name

    ac_a: float = param(0.625, "-", "Y05 Fig. 8C: ac_a = 0.625", low=0.0, high=1.0)
    ac_t: float = param(1.0, "s", "Y05 Fig. 7: 1.0 s travelling time", low=0.0, low_open=True)
    profile: Literal["constant", "bell"] = param(
        "constant", "-", "Y05 Fig. 5C: constant or bell-shaped front velocity", choices=("constant", "bell")
    )
    beta: float = param(
        1.0,
        "1/segment",
        "our choice (Y05 gives no value): the front rises from 12% to 88% over 2 segments",
        low=0.0,
        low_open=True,
    )
    i0: float = param(1.0, "segments", "Y05 Eq. 12: i0 = 1", low=-1000.0, high=1000.0)
    termination_position: float | None = param(
        None,
        "arm length",
        "Y05 Fig. 8F: where a terminated wave's amplitude reaches zero; None: no termination",
        low=0.0,
        high=1.0,
        optional=True,
    )
    termination_length: float = param(
        0.4,
        "arm length",
        "Y05 Fig. 8F: amplitude falls to zero over about 0.4 of the arm",
        low=0.0,
        high=1.0,
        low_open=True,
    )


@dataclass(frozen=True)
class SolverOptions(_Validated):
    """How the model is integrated."""

    solver: Literal["idas", "cvodes"] = param(
        "idas",
        "-",
        "IDAS integrates the index-1 DAE with the pressures as algebraic states; CVODES the "
        "ODE with the pressures eliminated",
        choices=("idas", "cvodes"),
    )
    duration: float = param(1.5, "s", "our choice: the standard reach is over by 1.5 s", low=0.0, low_open=True)
    output_step: float = param(
        0.01,
        "s",
        "our choice: 100 frames per second. The frames are equally spaced (the bend's velocity "
        "filter needs that) and end at duration: a step that does not divide the duration is "
        "shortened to duration / ceil(duration / output_step), and the simulate summary says so",
        low=0.0,
        low_open=True,
    )
    rtol: float = param(1.0e-6, "-", "our choice", low=1.0e-14, high=1.0e-1)
    atol: float = param(1.0e-8, "m", "our choice: absolute tolerance on positions (10 nm)", low=1.0e-16, high=1.0e-1)
    velocity_time_scale: float = param(
        0.1,
        "s",
        "our choice: the absolute tolerance on velocities is atol / this (1e-7 m/s by default; "
        "arm speeds are 0.1-1 m/s). Using atol itself (1e-8 m/s, a time scale of 1 s) costs a "
        "third more steps for the same accuracy in position (docs/performance.md)",
        low=1.0e-6,
        high=10.0,
    )
    restart_every: float = param(
        0.0,
        "s",
        "our choice: 0 integrates the whole run in one piece (the fastest). A positive value integrates "
        "it in pieces of about this much simulated time, each a fresh start of the integrator, so that "
        "a run can show its progress and a Ctrl-C keeps the finished pieces. Each restart costs some "
        "100-300 right-hand-side evaluations (standard reach: 4% more in 3 pieces of 0.5 s, 8% in 6 of "
        "0.25 s) and changes the step sequence, so results agree with one piece's to the integration "
        "error. The octo-arm command line's default is 0.5 s",
        low=0.0,
    )
    max_num_steps: int = param(100000, "-", "our choice", low=1, integer=True)
    max_order: int = param(5, "-", "BDF order limit of SUNDIALS", low=1, high=5, integer=True)
    linear_solver: Literal["auto", "csparse", "qr", "lapacklu"] = param(
        "auto",
        "-",
        "our choice: 'auto' takes CasADi's sparse LU (csparse) with the nested-dissection state_order "
        "at every resolution (at 80 segments 0.82 of the sparse QR's instructions per step), and, in the "
        "model's state order, the sparse QR (qr) from 60 segments on, where the LU's factors fill in "
        "(docs/performance.md). 'lapacklu' is the dense LU",
        choices=("auto", "csparse", "qr", "lapacklu"),
    )
    state_order: Literal["nested_dissection", "model"] = param(
        "nested_dissection",
        "-",
        "our choice: the order in which the integrator sees the state (octo_casadi.integration.ordering). The "
        "sparse LU factors in the order given; nested dissection of the mass pairs (each half of the "
        "arm before the pair between them) leaves 15% fewer nonzeros in its factors at 20 segments and "
        "47% fewer at 80, and an IDAS step executes 10%, 23% and 40% fewer instructions at 20, 40 and 80 "
        "segments (docs/performance.md). 'model': base to tip, as x = (q, v) is stored. Only the "
        "roundoff differs, and with it the step sequence: results agree to the integration error",
        choices=("nested_dissection", "model"),
    )
    backend: Literal["vm", "compiled", "auto"] = param(
        "vm",
        "-",
        "'vm': CasADi's SX virtual machine, no compiler needed; 'compiled': the equations and "
        "their Jacobian as C, compiled once per model and cached on disk (about 3 times faster "
        "runs, seconds to minutes to compile a new model); 'auto': the compiled model if it is "
        "cached, else the virtual machine while the model compiles in the background for later "
        "runs (the default of octo-arm simulate). Our choice: 'vm' by default in "
        "the API, so that a library call never starts a compiler or another process",
        choices=("vm", "compiled", "auto"),
    )

    def _check_relations(self) -> None:
        if self.output_step > self.duration:
            raise ParameterError(
                f"SolverOptions.duration = {self.duration:g} s is out of range for output_step = "
                f"{self.output_step:g} s: use a duration >= output_step, or a smaller output_step"
            )
        frames = self.duration / self.output_step
        if frames > MAX_OUTPUT_TIMES:
            raise ParameterError(
                f"SolverOptions.output_step = {self.output_step:g} s is out of range for duration = "
                f"{self.duration:g} s: it asks for {frames:.3g} output times, more than the {MAX_OUTPUT_TIMES:,} "
                "a run keeps (some 100 bytes each per segment): use a larger output_step or a shorter duration"
            )


MAX_OUTPUT_TIMES = 1_000_000
"""The most output times a run keeps (our choice: 100 s at 0.1 ms; at 20 segments some 2 GB of
trajectory; checked before anything is built, where arrays that cannot be allocated would fail
after minutes)."""


@dataclass(frozen=True)
class AmplitudeOptions(_Validated):
    """How the optimal-control problems (minimal amplitude, free form) are posed, solved and verified."""

    threshold: float = param(
        DEFAULT_STRAIGHTNESS_THRESHOLD,
        "-",
        "our choice, as the reach metrics' default: straightness (base-to-tip over centre-line length) >= 0.95",
        low=0.0,
        high=1.0,
        low_open=True,
        high_open=True,
    )
    ac_t_ratio: float = param(
        1.0,
        "-",
        "our choice: without a given ac_t, ac_t = ratio * T*, i.e. the wave's front reaches the tip at the "
        "target time (the kinematic plan); the arm then straightens by T* only if the amplitude suffices",
        low=0.0,
        low_open=True,
        high=10.0,
    )
    ac_a_min: float = param(0.0, "-", "Y05 Eq. 12: activations lie in [0, 1]", low=0.0, high=1.0)
    ac_a_max: float = param(1.0, "-", "Y05 Eq. 12: activations lie in [0, 1]", low=0.0, high=1.0, low_open=True)
    ac_t_min: float = param(
        0.2, "s", "our choice: bounds of ac_t when it is a decision variable", low=0.0, low_open=True
    )
    ac_t_max: float = param(
        3.0, "s", "our choice: bounds of ac_t when it is a decision variable", low=0.0, low_open=True
    )
    constraint_margin: float = param(
        1.0e-5,
        "-",
        "our choice: IPOPT asks for S >= threshold + margin, above the integration error of S (~1e-6 at "
        "rtol 1e-6), so that the plain simulation at a* is extended",
        low=0.0,
        high=0.01,
    )
    tol: float = param(1.0e-6, "-", "our choice: IPOPT's convergence tolerance", low=1e-12, high=1e-1)
    max_iter: int = param(60, "-", "our choice: IPOPT iteration limit", low=1, high=10000, integer=True)
    verify_tolerance: float = param(
        2.0e-3,
        "-",
        "our choice: bisection on plain simulations and IPOPT must agree on ac_a to this (absolute)",
        low=1e-6,
        high=0.5,
    )
    margin: float = param(
        5.0e-3,
        "-",
        "our choice: a* - margin must not extend the arm by T* (the minimality check)",
        low=1e-6,
        high=0.5,
    )

    def _check_relations(self) -> None:
        if self.ac_a_min >= self.ac_a_max:
            raise ParameterError(
                f"AmplitudeOptions.ac_a_min = {self.ac_a_min:g} is out of range: use a value < ac_a_max = "
                f"{self.ac_a_max:g}"
            )
        if self.ac_t_min >= self.ac_t_max:
            raise ParameterError(
                f"AmplitudeOptions.ac_t_min = {self.ac_t_min:g} s is out of range: use a value < ac_t_max = "
                f"{self.ac_t_max:g} s"
            )


_T = TypeVar("_T")


ADDED_LATER: dict[str, Any] = {
    "drag.radius": "current",
    "solver.state_order": "model",
    "solver.restart_every": 0.0,
    "geometry.rest_shape": "straight",
    "geometry.mass_area": "relaxed",
    "muscle.nonlinear.active_curve": "quartic",
    "muscle.nonlinear.active_gaussian_width": 0.3,
    "muscle.nonlinear.passive_curve": "cubic",
    "muscle.nonlinear.passive_exponential_shape": 4.0,
    "muscle.nonlinear.passive_toe_fraction": 0.5,
    "muscle.nonlinear.passive_scale": 1.0,
    "drag.added_mass": "none",
}
"""Parameters added after result files were first written, each with the value that reproduces
what files written before it computed: a stored configuration without the key means that value
(which may differ from today's default, as for the state order)."""


def with_added_later(sections: dict[str, Any]) -> dict[str, Any]:
    """A copy of a stored configuration (a mapping of sections such as 'drag' or 'solver' to their
    parameters) in which every :data:`ADDED_LATER` key it lacks holds its earlier value."""
    out = copy.deepcopy(dict(sections))
    for dotted, value in ADDED_LATER.items():
        *path, key = dotted.split(".")  # a section, or a nested table such as muscle.nonlinear
        table: Any = out
        for name in path:
            table = table.get(name) if isinstance(table, dict) else None
        if isinstance(table, dict):
            table.setdefault(key, value)
    return out


def parameters_from_dict(cls: type[_T], data: dict[str, Any] | None, where: str = "") -> _T:
    """Build a (nested) parameter dataclass from a plain dict, rejecting unknown keys.

    Parameters
    ----------
    cls : the dataclass type, e.g. :class:`ArmParameters`.
    data : mapping of field names to values; nested dataclasses take nested mappings.
    where : dotted name of this table in error messages (e.g. 'geometry'); nested tables
        extend it ('muscle.linear').
    """
    if data is not None and not isinstance(data, dict):
        raise ParameterError(f"{where or cls.__name__} must be a table of parameters, got {data!r}")
    data = dict(data or {})
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    prefix = where or cls.__name__
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ParameterError(
            f"{prefix}: unknown parameter(s) {', '.join(unknown)}; allowed: {', '.join(sorted(fields))}"
        )
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        ftype = fields[name].default_factory  # nested dataclasses use default_factory
        if dataclasses.is_dataclass(ftype):
            if not isinstance(value, dict):
                raise ParameterError(f"{prefix}.{name} must be a table of parameters, got {value!r}")
            kwargs[name] = parameters_from_dict(ftype, value, f"{where}.{name}" if where else name)  # type: ignore[arg-type]
        else:
            kwargs[name] = value
    try:
        return cls(**kwargs)
    except TypeError as exc:  # wrong kind of value for a nested field
        raise ParameterError(f"{prefix}: {exc}") from None


def describe_parameters(obj: Any, prefix: str = "") -> list[dict[str, Any]]:
    """Flatten a parameter dataclass into rows (name, value, unit, source) for tables and cards."""
    rows: list[dict[str, Any]] = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        name = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            rows.extend(describe_parameters(value, name + "."))
        else:
            rows.append(
                {
                    "name": name,
                    "value": value,
                    "unit": f.metadata.get("unit", ""),
                    "source": f.metadata.get("source", ""),
                }
            )
    return rows
