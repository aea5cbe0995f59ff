"""Optimal control with the arm model (Y05 part II): minimal activation amplitudes, the
amplitude-time curve and free-form activation fields, solved with IPOPT through the
integrator's exact sensitivities. The physics is the model of :mod:`octo_casadi.model`."""

from ..parameters import AmplitudeOptions  # its one home; amplitude.py only uses it
from .amplitude import AmplitudeProblem, AmplitudeResult, minimal_amplitude
from .curve import CurveFileError, amplitude_curve, load_curve
from .freeform import FreeFormResult, effort, front_times, solve_free_form, wave_field
from .measure import straightness_function
from .sensitivity import ForwardReach, reach_function, sensitivity_options
from .target import ReachTarget
from .task import ControlGrid, Objective, Task, field_effort, load_field, resample_segments, save_field, status_of


def solve_task(*args, **kwargs):
    """Least-effort free-form field for a :class:`Task` (:func:`.free_form_task.solve_task`)."""
    from .free_form_task import solve_task as _solve

    return _solve(*args, **kwargs)


__all__ = [
    "AmplitudeOptions",
    "AmplitudeProblem",
    "AmplitudeResult",
    "ControlGrid",
    "ReachTarget",
    "Objective",
    "Task",
    "field_effort",
    "load_field",
    "resample_segments",
    "save_field",
    "solve_task",
    "status_of",
    "CurveFileError",
    "ForwardReach",
    "FreeFormResult",
    "amplitude_curve",
    "effort",
    "front_times",
    "solve_free_form",
    "wave_field",
    "load_curve",
    "minimal_amplitude",
    "reach_function",
    "sensitivity_options",
    "straightness_function",
]
