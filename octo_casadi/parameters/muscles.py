"""The muscle parameters: which muscle model, its constants (Y05 Eqs. 10-11), and the relative
strengths of the muscle groups."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from .fields import ParameterError, Validated, param

__all__ = ["LinearMuscleParameters", "MuscleParameters", "NonlinearMuscleParameters"]


@dataclass(frozen=True)
class NonlinearMuscleParameters(Validated):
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
class LinearMuscleParameters(Validated):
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
class MuscleParameters(Validated):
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
