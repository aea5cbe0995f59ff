"""Analysis of any :class:`~octo_casadi.trajectory.Trajectory`, fresh or loaded from a file.

* :mod:`.reach`: centre-line length, straightness, extension time, final length;
* :mod:`.centreline`: arc length, turning angles and curvature of the centre line;
* :mod:`.bend`: the bend point (position along the arm, path in the plane, tangential velocity,
  disappearance; Y05 Figs. 7-8);
* :mod:`.dynamics`: what needs the model, rebuilt from the trajectory's metadata: drag forces
  and their work, energies, the shear viscosity's work, muscle lengths as fractions of l0;
* :mod:`.modes`: the linearised arm's oscillatory modes at a state of a run (what sets the
  integrator's step size);
* :mod:`.metrics`: everything as one dict (:func:`reach_metrics`) and Y05's difference measure
  Psi between two runs (:func:`psi`).

Definitions, thresholds and their reasons: ``docs/analysis.md``.
"""

from __future__ import annotations

from ..lazy import lazy_names

# PEP 562: a name's module is imported when the name is first used, so that ``import octo_casadi``
# and the command line do not pay for scipy.signal and scipy.interpolate (1.5 s) unless a bend
# point is asked for.
_HOMES = {
    "bend": (
        "DEFAULT_BEND_CURVATURE_THRESHOLD",
        "DEFAULT_PEAK_FRACTION",
        "DEFAULT_VELOCITY_POLYORDER",
        "DEFAULT_VELOCITY_WINDOW",
        "BendPoint",
        "bend_point",
        "tangential_velocity",
        "velocity_profile_difference",
    ),
    "centreline": ("arc_length", "curvature", "curvature_arc_length", "turning_angles"),
    "dynamics": (
        "MUSCLE_GROUPS",
        "DragWork",
        "MuscleLengths",
        "ShearWork",
        "arm_model",
        "drag_work",
        "mechanical_energy",
        "muscle_lengths",
        "shear_work",
        "state_arrays",
    ),
    "errors": ("AnalysisError",),
    "metrics": ("METRIC_UNITS", "metrics_summary", "psi", "reach_metrics"),
    "reach": ("DEFAULT_STRAIGHTNESS_THRESHOLD", "centreline_length", "extension_time", "final_length", "straightness"),
}
__all__ = sorted(name for names in _HOMES.values() for name in names)
__getattr__, __dir__ = lazy_names(__name__, _HOMES, globals())
