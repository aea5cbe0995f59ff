"""A trajectory as a CSV table, for R, Excel or pandas (``Trajectory.to_csv``, ``octo-arm export-csv``).

Two layouts, both with a header row whose column names carry the unit (``x_m`` is metres):

* ``wide`` (default): one row per output time: ``t_s``, the tip (the mean of the last mass
  pair), the bend point (:func:`~octo_casadi.analysis.bend_point`; empty cells while there is
  none), the straightness, then every mass's position (``ventral_0_x_m`` ... ``dorsal_n_y_m``,
  0 = base) and every segment's activation (``activation_1`` ... ``activation_n``, 1 = base).
* ``long`` (tidy): one row per output time and point: ``t_s, point, index, x_m, y_m, vx_m_s,
  vy_m_s``, where ``point`` is ``ventral``, ``dorsal``, ``tip`` or ``bend`` (the bend's velocity
  columns are empty; rows only while it exists).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .trajectory import Trajectory

__all__ = ["CSV_LAYOUTS", "trajectory_rows", "write_csv"]

CSV_LAYOUTS = ("wide", "long")


def _cell(value: float) -> str:
    return "" if not np.isfinite(value) else repr(float(value))


def trajectory_rows(trajectory: Trajectory, layout: str = "wide") -> tuple[list[str], list[list[str]]]:
    """The header and rows of ``trajectory`` in ``layout`` ('wide' or 'long'), as strings."""
    from .analysis import bend_point, straightness
    from .parameters import ParameterError

    if layout not in CSV_LAYOUTS:
        raise ParameterError(f"layout = {layout!r} is not allowed: use one of {', '.join(CSV_LAYOUTS)}")
    tr = trajectory
    tip = 0.5 * (tr.ventral[:, -1] + tr.dorsal[:, -1])
    tip_v = 0.5 * (tr.ventral_velocity[:, -1] + tr.dorsal_velocity[:, -1])
    bend = bend_point(tr) if len(tr.t) > 2 else None
    bend_xy = bend.position if bend is not None else np.full((len(tr.t), 2), np.nan)
    bend_frac = bend.fraction if bend is not None else np.full(len(tr.t), np.nan)
    present = bend.present if bend is not None else np.zeros(len(tr.t), bool)
    n1 = tr.ventral.shape[1]
    if layout == "wide":
        header = ["t_s", "tip_x_m", "tip_y_m", "bend_present", "bend_x_m", "bend_y_m", "bend_fraction"]
        header += ["straightness"]
        header += [f"{side}_{k}_{c}_m" for side in ("ventral", "dorsal") for k in range(n1) for c in "xy"]
        header += [f"activation_{i}" for i in range(1, n1)]
        s = straightness(tr)
        rows = []
        for i, t in enumerate(tr.t):
            row = [_cell(t), _cell(tip[i, 0]), _cell(tip[i, 1]), str(int(present[i]))]
            row += [_cell(bend_xy[i, 0]), _cell(bend_xy[i, 1]), _cell(bend_frac[i]), _cell(s[i])]
            row += [_cell(v) for side in (tr.ventral, tr.dorsal) for v in side[i].ravel()]
            row += [_cell(a) for a in tr.activation[i]]
            rows.append(row)
        return header, rows
    header = ["t_s", "point", "index", "x_m", "y_m", "vx_m_s", "vy_m_s"]
    rows = []
    for i, t in enumerate(tr.t):
        ts = _cell(t)
        for side, pos, vel in (("ventral", tr.ventral, tr.ventral_velocity), ("dorsal", tr.dorsal, tr.dorsal_velocity)):
            for k in range(n1):
                rows.append([ts, side, str(k), *(_cell(v) for v in (*pos[i, k], *vel[i, k]))])
        rows.append([ts, "tip", str(n1 - 1), *(_cell(v) for v in (*tip[i], *tip_v[i]))])
        if present[i]:
            rows.append([ts, "bend", str(int(bend.node[i])), _cell(bend_xy[i, 0]), _cell(bend_xy[i, 1]), "", ""])
    return header, rows


def write_csv(trajectory: Trajectory, path: str | os.PathLike, layout: str = "wide") -> Path:
    """Write ``trajectory`` as CSV (``layout`` 'wide' or 'long', see the module docstring), atomically."""
    from .trajectory import atomic_write

    header, rows = trajectory_rows(trajectory, layout)

    def write(tmp: str) -> None:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(rows)

    return atomic_write(path, write)
