"""Several runs side by side: one figure overlaying their bend paths, bend velocity profiles and
straightness over time, and a table of their reach metrics (:func:`~octo_casadi.analysis.reach_metrics`);
and a sweep's metric against its swept parameter (``octo-arm compare``, ``octo-arm sweep-plot``).
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .trajectory import Trajectory

__all__ = [
    "TABLE_METRICS",
    "metrics_table",
    "plot_comparison",
    "plot_sweep_metric",
    "read_sweep_summary",
    "run_names",
    "table_csv",
    "table_text",
]

TABLE_METRICS = (
    "status",
    "n_segments",
    "duration",
    "extension_time",
    "straightness_final",
    "final_length",
    "bend_peak_velocity",
    "bend_peak_velocity_time",
    "bend_disappear_time",
    "bend_path_deviation",
    "bend_peak_curvature",
    "drag_work_perpendicular",
    "drag_work_tangential",
    "area_drift",
)
"""The reach metrics compared (units in :data:`octo_casadi.analysis.METRIC_UNITS`)."""


def run_names(paths: list[str]) -> list[str]:
    """Short, distinct names for runs: the file stems, or the whole paths where stems repeat."""
    stems = [Path(p).stem for p in paths]
    names = [s if stems.count(s) == 1 else str(p) for s, p in zip(stems, paths, strict=True)]
    return [n if names.count(n) == 1 else f"{n} #{names[:k].count(n) + 1}" for k, n in enumerate(names)]


def metrics_table(trajectories: list[Trajectory], names: list[str]) -> list[dict[str, Any]]:
    """One row per metric of :data:`TABLE_METRICS`: ``metric``, ``unit`` and one value per run name."""
    from .analysis import reach_metrics
    from .analysis.metrics import METRIC_UNITS

    metrics = [reach_metrics(t) for t in trajectories]
    rows = []
    for key in TABLE_METRICS:
        values = {n: m.get(key) for n, m in zip(names, metrics, strict=True)}
        rows.append({"metric": key, "unit": METRIC_UNITS.get(key, "-"), **values})
    return rows


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def table_text(rows: list[dict[str, Any]], names: list[str]) -> str:
    """The table as aligned text columns (metric, unit, one column per run)."""
    header = ["metric", "unit", *names]
    body = [[r["metric"], r["unit"], *(_fmt(r[n]) for n in names)] for r in rows]
    widths = [max(len(row[i]) for row in [header, *body]) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in [header, *body]]
    return "\n".join(lines)


def table_csv(rows: list[dict[str, Any]], names: list[str]) -> str:
    """The table as CSV text (empty cells for missing values)."""
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["metric", "unit", *names])
    for r in rows:
        writer.writerow([r["metric"], r["unit"], *("" if r[n] is None else r[n] for n in names)])
    return buf.getvalue()


def table_json(rows: list[dict[str, Any]], names: list[str]) -> str:
    """The table as JSON: ``{run name: {metric: value}}`` plus the units."""
    data = {"units": {r["metric"]: r["unit"] for r in rows}}
    data["runs"] = {n: {r["metric"]: r[n] for r in rows} for n in names}
    return json.dumps(data, indent=2) + "\n"


def plot_comparison(trajectories: list[Trajectory], names: list[str]) -> Figure:
    """Bend paths in the plane, V_tan over time and straightness over time, one colour per run."""
    import matplotlib.pyplot as plt

    from .analysis import bend_point, straightness

    bends = [bend_point(traj) for traj in trajectories]
    drawn = np.vstack(
        [traj.centreline[0] for traj in trajectories] + [b.position[b.present] for b in bends if b.present.any()]
    )
    span = np.ptp(drawn, axis=0) * 1.1
    # the path panel (equal axes, about 10 in wide) only as tall as its data: no empty band under it
    path_height = float(np.clip(10.0 * span[1] / max(span[0], 1e-9), 1.2, 5.0)) + 0.9
    fig = plt.figure(figsize=(11, path_height + 3.6), layout="constrained")
    mosaic = fig.subplot_mosaic([["path", "path"], ["velocity", "straightness"]], height_ratios=(path_height, 3.6))
    axes = [mosaic["path"], mosaic["velocity"], mosaic["straightness"]]
    for k, (traj, name, bend) in enumerate(zip(trajectories, names, bends, strict=True)):
        colour = f"C{k % 10}"
        path = bend.position[bend.present]
        centre = traj.centreline
        axes[0].plot(centre[0, :, 0], centre[0, :, 1], ":", color=colour, lw=0.8)
        if len(path):
            axes[0].plot(path[:, 0], path[:, 1], "-", color=colour, label=name)
            axes[0].plot(*path[0], "o", color=colour, ms=4)
        else:
            axes[0].plot([], [], "-", color=colour, label=f"{name} (no bend)")
        axes[1].plot(bend.t[bend.present], bend.velocity[bend.present], color=colour, label=name)
        if bend.peak_velocity is not None:
            axes[1].plot([bend.peak_velocity_time], [bend.peak_velocity], "o", color=colour, ms=5)
        axes[2].plot(traj.t, straightness(traj), color=colour, label=name)
    axes[0].set(xlabel="x [m]", ylabel="y [m]", title="bend point paths (dotted: arm at t = 0)", aspect="equal")
    axes[1].set(xlabel="t [s]", ylabel="$V_{tan}$ [m/s]", title="bend point tangential velocity (dot: peak)")
    axes[1].set_ylim(bottom=0.0)
    axes[2].axhline(0.95, color="0.6", ls=":", lw=1)
    axes[2].set(xlabel="t [s]", ylabel="straightness [-]", title="straightness (0.95: extended)")
    axes[0].legend(fontsize=8, loc="best")
    return fig


# --- sweeps ------------------------------------------------------------------------------------


def read_sweep_summary(directory: str | os.PathLike) -> tuple[list[str], list[str], list[dict[str, str]]]:
    """The swept parameter names, the metric names and the rows of a sweep's ``summary.csv``.

    Raises :class:`~octo_casadi.parameters.ParameterError` if ``directory`` holds no sweep summary."""
    from .parameters import ParameterError
    from .sweep import SUMMARY_FIELDS

    path = Path(directory) / "summary.csv"
    if not path.is_file():
        raise ParameterError(
            f"{os.fspath(directory)!r} holds no sweep summary (summary.csv): give the --out folder of octo-arm sweep"
        )
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        header = list(reader.fieldnames or [])
        rows = list(reader)
    if "key" not in header or "status" not in header:
        raise ParameterError(f"{str(path)!r} is not a sweep summary: it lacks the key and status columns")
    swept = header[header.index("key") + 1 : header.index("status")]
    metrics = [c for c in header if c in SUMMARY_FIELDS and c != "status"]
    return swept, metrics, rows


def _number(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return float("nan")


def plot_sweep_metric(directory: str | os.PathLike, metric: str, parameter: str | None = None) -> Figure:
    """A sweep's ``metric`` against the swept ``parameter`` (one line per value of any other swept
    parameter); failed points as crosses on the axis. Units from the metric's name."""
    import matplotlib.pyplot as plt

    from .parameters import ParameterError

    swept, metrics, rows = read_sweep_summary(directory)
    if metric not in metrics:
        raise ParameterError(f"--metric = {metric!r} is not in this sweep's summary: use one of {', '.join(metrics)}")
    if not swept:
        raise ParameterError(f"{os.fspath(directory)!r}: the summary names no swept parameter")
    parameter = parameter or swept[0]
    if parameter not in swept:
        raise ParameterError(f"--parameter = {parameter!r} was not swept: use one of {', '.join(swept)}")
    others = [s for s in swept if s != parameter]
    groups: dict[tuple, list[dict[str, str]]] = {}
    for r in rows:
        groups.setdefault(tuple(r[o] for o in others), []).append(r)
    units = {"extension_time": "s", "final_length": "m", "wall_time": "s", "steps": "-"}
    fig, ax = plt.subplots(figsize=(6.5, 4.2), layout="constrained")
    for key, group in groups.items():
        group.sort(key=lambda r: _number(r[parameter]))
        x = np.array([_number(r[parameter]) for r in group])
        y = np.array([_number(r[metric]) for r in group])
        label = ", ".join(f"{o} = {v}" for o, v in zip(others, key, strict=True)) or None
        ax.plot(x, y, "o-", label=label)
        failed = [xi for xi, r in zip(x, group, strict=True) if r["status"] != "success"]
        if failed:
            ax.plot(failed, [0.0] * len(failed), "x", color="C3", transform=ax.get_xaxis_transform())
    ax.set_xlabel(f"{parameter} [{_parameter_unit(parameter)}]")
    ax.set_ylabel(f"{metric.replace('_', ' ')} [{units.get(metric, '-')}]")
    ax.set_title(f"{metric.replace('_', ' ')} against {parameter} ({len(rows)} points)")
    if len(groups) > 1:
        ax.legend(fontsize=8)
    return fig


def _parameter_unit(dotted: str) -> str:
    """The unit of a swept parameter (``"activation.ac_t"`` -> 's'), from the parameter dataclasses."""
    import dataclasses

    from . import parameters as p

    section, _, name = dotted.partition(".")
    classes = {
        "activation": p.WaveParameters,
        "wave": p.WaveParameters,
        "geometry": p.GeometryParameters,
        "drag": p.DragParameters,
        "muscle": p.MuscleParameters,
        "solver": p.SolverOptions,
        "environment": p.EnvironmentParameters,
    }
    cls = classes.get(section)
    if cls is None or not dataclasses.is_dataclass(cls):
        return "-"
    for f in dataclasses.fields(cls):
        if f.name == name:
            return str(f.metadata.get("unit", "-")) or "-"
    return "-"
