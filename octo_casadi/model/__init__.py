"""The symbolic physics of the arm (CasADi SX)."""

from .activation import (
    Activation,
    ExpressionActivation,
    PiecewiseConstantActivation,
    TravellingWave,
    activation_from_metadata,
)
from .arm import ArmModel, build_arm_model
from .layout import ArmLayout

__all__ = [
    "Activation",
    "ArmLayout",
    "ArmModel",
    "ExpressionActivation",
    "PiecewiseConstantActivation",
    "TravellingWave",
    "activation_from_metadata",
    "build_arm_model",
]
