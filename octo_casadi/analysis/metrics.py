"""All metrics of one run as a dict, and the Psi difference between two runs (Y05 Fig. 9)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..model.arm import ArmModel
from ..trajectory import Trajectory
from .bend import bend_point
from .dynamics import drag_work, model_for, muscle_lengths
from .errors import AnalysisError
from .reach import DEFAULT_STRAIGHTNESS_THRESHOLD, centreline_length, extension_time, final_length, straightness

__all__ = ["METRIC_UNITS", "metrics_summary", "psi", "reach_metrics"]


def psi(trajectory: Trajectory, standard: Trajectory) -> float:
    """Y05's difference measure against a standard run, ``Psi = ln(1 + sum_t sum_i |q_i(t) - q_i*(t)|^2)``.

    The sum runs over all output times and all 2(n+1) masses (the clamped base pair adds nothing),
    positions in metres (so Psi depends on the unit and the output grid; compare runs on one grid).
    0 for identical runs, growing with the difference. Both runs must have the same number of
    segments and the same output times; raises :class:`AnalysisError` otherwise.
    """
    if trajectory.n_segments != standard.n_segments:
        raise AnalysisError(
            f"psi needs runs of the same arm: {trajectory.n_segments} against {standard.n_segments} segments"
        )
    if trajectory.t.shape != standard.t.shape or not np.allclose(trajectory.t, standard.t, rtol=0.0, atol=1e-9):
        raise AnalysisError(
            f"psi needs both runs on the same output grid: {len(trajectory.t)} times up to "
            f"{trajectory.t[-1]:g} s against {len(standard.t)} up to {standard.t[-1]:g} s "
            "(same duration and output_step; a failed run stops early)"
        )
    return float(np.log1p(np.sum((trajectory.points - standard.points) ** 2)))


METRIC_UNITS = {
    "status": "-",
    "duration": "s",
    "n_segments": "-",
    "extension_time": "s",
    "straightness_final": "-",
    "final_length": "m",
    "initial_length": "m",
    "bend_start_fraction": "arm length",
    "bend_end_fraction": "arm length",
    "bend_peak_velocity": "m/s",
    "bend_peak_velocity_time": "s",
    "bend_disappear_time": "s",
    "bend_path_deviation": "chord",
    "bend_peak_curvature": "1/m",
    "bend_curvature_threshold": "1/m",
    "bend_velocity_window": "samples",
    "drag_work_perpendicular": "J",
    "drag_work_tangential": "J",
    "drag_force_integral_perpendicular": "N s",
    "drag_force_integral_tangential": "N s",
    "muscle_length_range": "l0",
    "area_drift": "-",
}
"""Unit of every key of :func:`reach_metrics`."""


def _num(x) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _clean(value):
    """JSON-ready: non-finite floats become None, NumPy scalars Python ones."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (bool, str, int)) or value is None:
        return value
    return _num(value)


def reach_metrics(
    trajectory: Trajectory,
    *,
    model: ArmModel | None = None,
    straightness_threshold: float = DEFAULT_STRAIGHTNESS_THRESHOLD,
    **bend_options: Any,
) -> dict[str, Any]:
    """Every metric of a run as a plain dict (JSON-ready: floats, ints, strings, None); units in :data:`METRIC_UNITS`.

    * ``extension_time`` [s] (None if never; :func:`extension_time` at ``straightness_threshold``),
      ``straightness_final``, ``final_length`` and ``initial_length`` [m] (centre line);
    * the bend point (:func:`bend_point`, options ``bend_options``): ``bend_start_fraction`` and
      ``bend_end_fraction`` (where along the arm it is first and last seen), ``bend_peak_velocity``
      [m/s] and its time, ``bend_disappear_time`` [s] (None if it never goes), ``bend_path_deviation``
      (largest distance of its path from the chord, per chord length), ``bend_peak_curvature`` [1/m],
      and the settings used: ``bend_curvature_threshold`` [1/m], ``bend_velocity_window`` [samples];
    * drag (:func:`drag_work`): ``drag_work_perpendicular`` and ``drag_work_tangential`` [J], the work
      over the run, negative (dissipated); ``drag_force_integral_*`` [N s], the time integrals of the
      summed force magnitudes;
    * ``muscle_length_range``: per muscle group the min, 5th and 95th percentiles and max of l / l0
      over the run (:func:`muscle_lengths`);
    * ``status``, ``duration`` (last output time) [s], ``n_segments``, ``area_drift``.

    The model-based measures rebuild the model from the trajectory's metadata unless ``model`` is given.
    """
    model = model_for(trajectory, model)
    bend = bend_point(trajectory, **bend_options)
    drag = drag_work(trajectory, model)
    lengths = centreline_length(trajectory)
    k = bend.curvature[bend.present]
    return _clean(
        {
            "status": trajectory.status,
            "duration": float(trajectory.t[-1]),
            "n_segments": int(trajectory.n_segments),
            "extension_time": extension_time(trajectory, straightness_threshold),
            "straightness_final": float(straightness(trajectory)[-1]),
            "final_length": final_length(trajectory),
            "initial_length": float(lengths[0]),
            "bend_start_fraction": _num(bend.start_fraction),
            "bend_end_fraction": _num(bend.end_fraction),
            "bend_peak_velocity": _num(bend.peak_velocity),
            "bend_peak_velocity_time": _num(bend.peak_velocity_time),
            "bend_disappear_time": bend.disappear_time,
            "bend_path_deviation": _num(bend.path_deviation()),
            "bend_peak_curvature": _num(k.max()) if k.size else None,
            "bend_curvature_threshold": bend.threshold,
            "bend_velocity_window": bend.window,
            "drag_work_perpendicular": drag.total_perpendicular,
            "drag_work_tangential": drag.total_tangential,
            "drag_force_integral_perpendicular": drag.force_integral("perpendicular"),
            "drag_force_integral_tangential": drag.force_integral("tangential"),
            "muscle_length_range": muscle_lengths(trajectory, model).ranges(),
            "area_drift": trajectory.area_drift(),
        }
    )


def metrics_summary(metrics: dict[str, Any]) -> str:
    """The lines ``octo-arm analyze`` prints of a :func:`reach_metrics` dict: extension, bend point
    and its velocity, drag dissipated, muscle length ranges, area drift."""
    m = metrics
    lines: list[str] = []
    lines.append(f"  extension time      {_fmt(m['extension_time'], '.3f', ' s')} (straightness >= 0.95)")
    lines.append(f"  final straightness  {m['straightness_final']:.4f}")
    lines.append(f"  final length        {m['final_length']:.4f} m (initial {m['initial_length']:.4f} m)")
    if m["bend_start_fraction"] is None:
        lines.append(f"  bend point          none (curvature never >= {m['bend_curvature_threshold']:.3g} 1/m)")
    else:
        lines.append(
            f"  bend point          from {m['bend_start_fraction']:.2f} to {m['bend_end_fraction']:.2f} of the arm, "
            f"gone at {_fmt(m['bend_disappear_time'], '.3f', ' s')} (curvature < {m['bend_curvature_threshold']:.3g}"
            f" 1/m); peak curvature {m['bend_peak_curvature']:.3g} 1/m"
        )
        lines.append(
            f"  bend peak V_tan     {_fmt(m['bend_peak_velocity'], '.3f', ' m/s', 'n/a')} at "
            f"{_fmt(m['bend_peak_velocity_time'], '.3f', ' s', 'n/a')} (Savitzky-Golay, "
            f"{m['bend_velocity_window']} samples)"
        )
        dev = m["bend_path_deviation"]
        dev = _fmt(None if dev is None else 100 * dev, ".1f", "%", "n/a")
        lines.append(f"  bend path           at most {dev} of its chord off it")
    per, tan = 0.0 - m["drag_work_perpendicular"], 0.0 - m["drag_work_tangential"]  # no "-0" for a still arm
    lines.append(
        f"  drag dissipated     perpendicular {1e3 * per:.4g} mJ, tangential {1e3 * tan:.4g} mJ"
        f"{f' (ratio {per / tan:.2f})' if tan > 0 else ''}; the work is minus this"
    )
    lines.append(
        f"  drag force integral perpendicular {m['drag_force_integral_perpendicular']:.4g} N s, "
        f"tangential {m['drag_force_integral_tangential']:.4g} N s"
    )
    for group, r in m["muscle_length_range"].items():
        lines.append(f"  l/l0 {group:<21s}5-95% {r['p5']:.3f}-{r['p95']:.3f}, min {r['min']:.3f}, max {r['max']:.3f}")
    lines.append(f"  max area drift      {m['area_drift']:.2e} (relative)")
    return "\n".join(lines)


def _fmt(value, spec: str, unit: str = "", none: str = "never") -> str:
    return none if value is None else f"{value:{spec}}{unit}"
