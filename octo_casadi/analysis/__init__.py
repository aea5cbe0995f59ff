"""Analysis of any :class:`~octo_casadi.trajectory.Trajectory`, fresh or loaded from a file.

* :mod:`.reach`: centre-line length, straightness, extension time, final length;
* :mod:`.bend`: curvature of the centre line, the bend point (position along the arm, path in
  the plane, tangential velocity, disappearance; Y05 Figs. 7-8);
* :mod:`.dynamics`: what needs the model, rebuilt from the trajectory's metadata: drag forces
  and their work, energies, the shear viscosity's work, muscle lengths as fractions of l0;
* :mod:`.modes`: the linearised arm's oscillatory modes at a state of a run (what sets the
  integrator's step size);
* :mod:`.metrics`: everything as one dict (:func:`reach_metrics`) and Y05's difference measure
  Psi between two runs (:func:`psi`).

Definitions, thresholds and their reasons: ``docs/analysis.md``.
"""

from .bend import (
    DEFAULT_BEND_CURVATURE_THRESHOLD,
    DEFAULT_PEAK_FRACTION,
    DEFAULT_VELOCITY_POLYORDER,
    DEFAULT_VELOCITY_WINDOW,
    BendPoint,
    arc_length,
    bend_point,
    curvature,
    curvature_arc_length,
    tangential_velocity,
    turning_angles,
)
from .dynamics import (
    MUSCLE_GROUPS,
    DragWork,
    MuscleLengths,
    ShearWork,
    arm_model,
    drag_work,
    mechanical_energy,
    muscle_lengths,
    shear_work,
    state_arrays,
)
from .errors import AnalysisError
from .metrics import METRIC_UNITS, psi, reach_metrics
from .reach import DEFAULT_STRAIGHTNESS_THRESHOLD, centreline_length, extension_time, final_length, straightness

__all__ = [
    "DEFAULT_BEND_CURVATURE_THRESHOLD",
    "DEFAULT_PEAK_FRACTION",
    "DEFAULT_STRAIGHTNESS_THRESHOLD",
    "DEFAULT_VELOCITY_POLYORDER",
    "DEFAULT_VELOCITY_WINDOW",
    "METRIC_UNITS",
    "MUSCLE_GROUPS",
    "AnalysisError",
    "BendPoint",
    "DragWork",
    "MuscleLengths",
    "ShearWork",
    "arc_length",
    "arm_model",
    "bend_point",
    "centreline_length",
    "curvature",
    "curvature_arc_length",
    "drag_work",
    "extension_time",
    "final_length",
    "mechanical_energy",
    "muscle_lengths",
    "psi",
    "reach_metrics",
    "shear_work",
    "state_arrays",
    "straightness",
    "tangential_velocity",
    "turning_angles",
]
