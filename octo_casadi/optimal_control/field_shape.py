"""The shape of a piecewise-constant activation field: is it a proximal-to-distal wave?

Part II's question of a free-form optimum is whether the least-effort command is a wave that
travels from base to tip. A field (K x n, constant on the intervals of ``t_grid``) is described
segment by segment, each by its own maximum (a segment's activation level is not compared with
another's):

* ``onset`` [s]: the midpoint of the first interval in which the segment reaches half its own
  maximum (NaN for a segment never above 1e-3);
* ``peak_time`` [s]: the midpoint of the interval of its maximum (the first, on ties);
* ``active_time`` [s]: how long it stays at or above half its maximum, all intervals summed;
* ``front_speed`` [segments/s] and ``front_correlation``: the least-squares slope of segment
  index against onset and their Pearson correlation (at least three active segments with
  distinct onsets; else None);
* ``ordered_pairs``: the fraction of neighbouring active segments whose onsets do not go
  backwards (1 for a front that never moves tipwards-to-base).

Half the segment's own maximum is our choice: the paper's sigmoid wave (Y05 Eqs. 12-13) is at half
its amplitude in segment i when its front xi(t) reaches i - i0, so a sampled wave's onsets lie on
its front line. The intervals are coarse (K of them), so onsets and
durations are resolved only to one interval; the result says how many intervals there were.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["ACTIVE_FLOOR", "field_shape"]

ACTIVE_FLOOR = 1e-3
"""A segment whose activation never exceeds this (dimensionless) counts as never active."""


def field_shape(t_grid: np.ndarray, activation: np.ndarray, *, target_time: float | None = None) -> dict[str, Any]:
    """The field's front, segment by segment (module docstring); ``target_time`` [s], if given,
    adds ``wave_front_speed`` = n / T*, the speed of the wave's front with ac_t = T*."""
    t = np.asarray(t_grid, dtype=float).ravel()
    a = np.asarray(activation, dtype=float)
    if a.ndim != 2 or a.shape[0] != len(t) - 1:
        raise ValueError(f"activation has shape {a.shape}: use (len(t_grid) - 1, n) = ({len(t) - 1}, n)")
    mid = 0.5 * (t[:-1] + t[1:])
    dt = np.diff(t)
    n = a.shape[1]
    onset = np.full(n, np.nan)
    peak = np.full(n, np.nan)
    active = np.zeros(n)
    for i in range(n):
        col = a[:, i]
        top = col.max(initial=0.0)
        if top <= ACTIVE_FLOOR:
            continue
        on = col >= 0.5 * top
        onset[i] = mid[np.argmax(on)]
        peak[i] = mid[np.argmax(col)]
        active[i] = float(dt[on].sum())
    good = np.isfinite(onset)
    seg = np.arange(1, n + 1)
    speed = corr = None
    if good.sum() >= 3 and np.ptp(onset[good]) > 0:
        speed = float(np.polyfit(onset[good], seg[good], 1)[0])
        corr = float(np.corrcoef(onset[good], seg[good])[0, 1])
    steps = np.diff(onset[good])
    out: dict[str, Any] = {
        "onset": onset.tolist(),
        "peak_time": peak.tolist(),
        "active_time": active.tolist(),
        "front_speed": speed,
        "front_correlation": corr,
        "ordered_pairs": float(np.mean(steps >= 0)) if steps.size else None,
        "active_segments": int(good.sum()),
        "intervals": int(len(dt)),
    }
    if target_time is not None:
        out["wave_front_speed"] = n / float(target_time)
    return out
