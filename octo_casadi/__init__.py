"""octo_casadi: the dynamic model of the octopus arm (Yekutieli et al. 2005) in CasADi.

The pipeline, one module a step::

    parameters -> geometry -> model (symbolic) -> formulation (DAE or ODE)
               -> simulate (IDAS / CVODES) -> Trajectory -> analysis, plotting

Quick start::

    import octo_casadi as oc
    traj = oc.simulate()                       # the paper's standard reach
    print(oc.extension_time(traj), traj.area_drift())
    print(oc.reach_metrics(traj))              # bend point, drag work, muscle lengths, ...
    traj.save("reach.npz")

``__all__`` lists what a user calls; the building blocks (geometry, formulations, the arm model's
layout, the drag experiment) live in their subpackages (``octo_casadi.geometry``,
``octo_casadi.formulation``, ``octo_casadi.model``, ``octo_casadi.drag_experiment``, ...), and
their old names here keep working. Only the run pipeline is imported with the package; analysis,
optimal control and the drag experiment are imported when one of their names is first used
(PEP 562), so that a script or a sweep worker does not pay for what it does not call.
"""

from __future__ import annotations

from . import import_guard  # first: Ctrl-C during the imports below is one line, status 130
from ._version import __version__  # noqa: F401  (package metadata)

# the run pipeline, imported with the package (and the functions named like their modules,
# simulate and export, must win over the modules, as they always have)
from .export import ExportedSimulator as ExportedSimulator  # the type load_exported returns
from .export import ExportResult, export_model, load_exported
from .export import export as export  # export_model's old name
from .lazy import lazy_names
from .model import ExpressionActivation, PiecewiseConstantActivation, TravellingWave, build_arm_model
from .parameters import (
    AmplitudeOptions,
    ArmParameters,
    ConstraintParameters,
    DragParameters,
    EnvironmentParameters,
    GeometryParameters,
    InitialShapeParameters,
    LinearMuscleParameters,
    MuscleParameters,
    NonlinearMuscleParameters,
    ParameterError,
    PerturbationParameters,
    SolverOptions,
    WaveParameters,
)
from .simulate import SimulationError, SimulationInterrupted, Simulator, rerun, simulate
from .trajectory import Trajectory, TrajectoryFileError

_LAZY = {
    "analysis": (
        "bend_point",
        "centreline_length",
        "drag_work",
        "extension_time",
        "muscle_lengths",
        "psi",
        "reach_metrics",
        "straightness",
    ),
    "optimal_control": ("AmplitudeResult", "ReachTarget", "amplitude_curve", "minimal_amplitude"),
    "formulation": ("build_dae", "Formulation", "build_formulation", "build_ode", "consistent_state"),
    # building blocks, no longer in __all__; the names keep working
    "drag_experiment": (
        "DragCoefficients",
        "SlopeFit",
        "drag_coefficients",
        "fall_drag_force",
        "fit_drag_slope",
        "segment_radius",
    ),
    "geometry": ("ArmGeometry", "build_geometry", "initial_points", "straight_points"),
    "model": ("Activation", "ArmLayout", "ArmModel", "activation_from_metadata"),
    "bibliography": ("citations",),
}
_SUBMODULES = ("plotting",)  # octo_casadi.plotting without an import of its own (it loads matplotlib)

__all__ = [
    # parameters and options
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
    # activations
    "ExpressionActivation",
    "PiecewiseConstantActivation",
    "TravellingWave",
    # running
    "SimulationError",
    "SimulationInterrupted",
    "Simulator",
    "Trajectory",
    "TrajectoryFileError",
    "rerun",
    "simulate",
    # analysis
    "bend_point",
    "centreline_length",
    "drag_work",
    "extension_time",
    "muscle_lengths",
    "psi",
    "reach_metrics",
    "straightness",
    # optimal control
    "AmplitudeResult",
    "ReachTarget",
    "amplitude_curve",
    "minimal_amplitude",
    # export
    "ExportResult",
    "export_model",
    "load_exported",
    # the symbolic model itself
    "build_arm_model",
    "build_dae",
    # what to cite
    "citations",
]


__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals(), _SUBMODULES)


import_guard.done()
