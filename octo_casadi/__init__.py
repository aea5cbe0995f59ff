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
"""

from . import _import_interrupt  # first: Ctrl-C during the imports below is one line, status 130
from .analysis import (
    bend_point,
    centreline_length,
    drag_work,
    extension_time,
    muscle_lengths,
    psi,
    reach_metrics,
    straightness,
)
from .drag_experiment import (
    DragCoefficients,
    SlopeFit,
    drag_coefficients,
    fall_drag_force,
    fit_drag_slope,
    segment_radius,
)
from .export import ExportedSimulator, ExportResult, export, export_model, load_exported
from .formulation import Formulation, build_dae, build_formulation, build_ode, consistent_state
from .geometry import ArmGeometry, build_geometry, initial_points, straight_points
from .model import (
    Activation,
    ArmLayout,
    ArmModel,
    ExpressionActivation,
    PiecewiseConstantActivation,
    TravellingWave,
    activation_from_metadata,
    build_arm_model,
)
from .optimal_control import AmplitudeOptions, AmplitudeResult, amplitude_curve, minimal_amplitude
from .parameters import (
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

__all__ = [
    "DragCoefficients",
    "SlopeFit",
    "drag_coefficients",
    "fall_drag_force",
    "fit_drag_slope",
    "segment_radius",
    "Activation",
    "ArmGeometry",
    "ArmLayout",
    "ArmModel",
    "ArmParameters",
    "ConstraintParameters",
    "DragParameters",
    "EnvironmentParameters",
    "ExpressionActivation",
    "ExportResult",
    "ExportedSimulator",
    "Formulation",
    "GeometryParameters",
    "InitialShapeParameters",
    "LinearMuscleParameters",
    "MuscleParameters",
    "NonlinearMuscleParameters",
    "ParameterError",
    "PerturbationParameters",
    "AmplitudeOptions",
    "AmplitudeResult",
    "amplitude_curve",
    "minimal_amplitude",
    "PiecewiseConstantActivation",
    "SimulationError",
    "SimulationInterrupted",
    "Simulator",
    "SolverOptions",
    "Trajectory",
    "TrajectoryFileError",
    "TravellingWave",
    "WaveParameters",
    "activation_from_metadata",
    "bend_point",
    "build_arm_model",
    "build_dae",
    "build_formulation",
    "build_geometry",
    "build_ode",
    "centreline_length",
    "consistent_state",
    "drag_work",
    "export",
    "export_model",
    "extension_time",
    "initial_points",
    "load_exported",
    "muscle_lengths",
    "psi",
    "reach_metrics",
    "rerun",
    "simulate",
    "straight_points",
    "straightness",
]

_import_interrupt.done()
