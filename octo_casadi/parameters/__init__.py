"""Parameters of the arm model, with units and provenance.

Every quantity of the model is a field of a frozen dataclass below. Each field carries
its unit, its source (paper equation or section, or "our choice" with the reason) and
its allowed range in ``dataclasses.field(metadata=...)``; values are validated when the
object is built, so a bad value fails where it enters, with a message that names the
parameter, the value and what is allowed.

Source abbreviations: "Y05" is Yekutieli et al., J Neurophysiol 94:1443-1458 (2005),
part I of the paper this package implements.

The default :class:`ArmParameters` is the paper's standard arm.

The package's rooms: :mod:`.fields` (:func:`param`, the validation, :class:`ParameterError`),
:mod:`.arm` (the arm's groups and :class:`ArmParameters`), :mod:`.muscles`,
:mod:`.perturbation`, :mod:`.options` (the activation command, the solver's and the
optimal-control problems' options) and :mod:`.stored` (from and to plain data, and
:data:`ADDED_LATER`). Every name is imported from here: ``from octo_casadi.parameters import X``.
"""

from __future__ import annotations

from .arm import (
    ArmParameters,
    ConstraintParameters,
    DragParameters,
    EnvironmentParameters,
    GeometryParameters,
    InitialShapeParameters,
)
from .fields import LARGEST_INTEGER, ParameterError, Validated, check_field, check_optional_types, param
from .muscles import LinearMuscleParameters, MuscleParameters, NonlinearMuscleParameters
from .options import MAX_OUTPUT_TIMES, AmplitudeOptions, SolverOptions, WaveParameters
from .perturbation import PerturbationParameters
from .stored import ADDED_LATER, describe_parameters, parameters_from_dict, with_added_later

__all__ = [
    "ADDED_LATER",
    "LARGEST_INTEGER",
    "MAX_OUTPUT_TIMES",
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
    "Validated",
    "WaveParameters",
    "check_field",
    "check_optional_types",
    "describe_parameters",
    "param",
    "parameters_from_dict",
    "with_added_later",
]
