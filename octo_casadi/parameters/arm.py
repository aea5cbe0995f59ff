"""The arm's parameter groups (geometry, environment, drag, constraints, initial shape) and
:class:`ArmParameters`, which holds them with the muscles' and the perturbation's."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from ..constants import STANDARD_GRAVITY
from .fields import ParameterError, Validated, param
from .muscles import MuscleParameters
from .perturbation import PerturbationParameters

__all__ = [
    "ArmParameters",
    "ConstraintParameters",
    "DragParameters",
    "EnvironmentParameters",
    "GeometryParameters",
    "InitialShapeParameters",
]


@dataclass(frozen=True)
class GeometryParameters(Validated):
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
class EnvironmentParameters(Validated):
    """The water around the arm and gravity."""

    water_density: float = param(1022.0, "kg/m^3", "Y05 Eq. 2: seawater, 1,022 kg/m^3", low=0.0)
    gravity: float = param(STANDARD_GRAVITY, "m/s^2", "Y05 Eq. 2; 0 switches gravity and buoyancy off", low=0.0)
    kinematic_viscosity: float = param(1.0e-6, "m^2/s", "Y05 drag experiment: nu = 1e-6 m^2/s", low=0.0, low_open=True)


@dataclass(frozen=True)
class DragParameters(Validated):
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
class ConstraintParameters(Validated):
    """Drift control of the index-reduced constant-area constraints (Baumgarte 1972).

    The constraint c(q) = s(q) - s_c is imposed as c'' + velocity_gain c' + position_gain c = 0.
    The defaults are a critically damped correction with a time constant of 2 ms, short
    against the 1 s reach and long against the integrator's steps.
    """

    velocity_gain: float = param(1000.0, "1/s", "our choice: 2 omega with omega = 500 1/s", low=0.0)
    position_gain: float = param(2.5e5, "1/s^2", "our choice: omega^2 with omega = 500 1/s", low=0.0)


@dataclass(frozen=True)
class InitialShapeParameters(Validated):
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
class ArmParameters(Validated):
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
