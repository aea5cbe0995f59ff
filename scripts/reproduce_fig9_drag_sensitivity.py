"""Y05 Fig. 9: the difference measure Psi over (c_per, c_tan) from 0 to 4 times the measured values.

Standard reach (20 segments, 1.5 s) on a 9 x 9 grid of factors 0, 0.5, ..., 4 of c_per = 1.013 and
c_tan = 0.0256 (--quick: 16 segments, 1.2 s, factors 0, 1, 4), through
:func:`octo_casadi.sweep.run_sweep` (out/reproduction/fig9_*). Psi (``octo_casadi.analysis.psi``)
against the run with the measured coefficients. Arm-shape sequences for the paper's 7
combinations (standard; both 0; c_tan 0; c_per 0; c_tan 4x; c_per 4x; both 4x).

Sensitivity ratio (c_tan over c_per), two ways, both in units of the measured coefficients:
* ``gradient``: mean |dPsi/d(c_tan factor)| over mean |dPsi/d(c_per factor)| over the grid;
* ``valley``: the low-Psi region (Psi below the median of the grid) is an elongated valley; the
  ratio of its extent along c_per to its extent along c_tan (square root of the ratio of the
  second moments of the region's grid points about the standard point).

Overshoot: how far the base-to-tip direction swings past its final value, against the sense it
turns in [deg]. Tip oscillations: reversals of the last segment's angular velocity (ignoring
|omega| < 1 rad/s). Writes docs/reproduction/fig9_drag_sensitivity.json and
docs/figures/reproduction/fig9_psi.png, fig9_shapes.png.
"""

from __future__ import annotations

import sys

import _repro
import matplotlib.pyplot as plt
import numpy as np

from octo_casadi.analysis import psi, reach_metrics, straightness
from octo_casadi.cli import run_guarded

C_PER, C_TAN = 1.013, 0.0256
FACTORS = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]
QUICK_FACTORS = [0.0, 1.0, 4.0]
COMBOS = {
    "standard": (1, 1),
    "c_per=0, c_tan=0": (0, 0),
    "c_tan=0": (1, 0),
    "c_per=0": (0, 1),
    "c_tan=4x": (1, 4),
    "c_per=4x": (4, 1),
    "c_per=4x, c_tan=4x": (4, 4),
}
PAPER = {
    "both_low": "tip overshoots; movement very different from the standard",
    "c_tan_low": "distal arm wiggles, straighter at the end; tip oscillations only when c_tan is low",
    "c_per_low": "smaller bend radius, straighter at the end, small overshoot",
    "c_tan_high": "arm more curved toward the end",
    "c_per_high": "much smaller effect",
    "sensitivity_ratio_tan_over_per": 2.5,
}


def chord_angle(traj) -> np.ndarray:
    c = traj.centreline
    d = c[:, -1] - c[:, 0]
    return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))


def overshoot_deg(traj) -> float:
    a = chord_angle(traj)
    sense = np.sign(a[0] - a[-1]) or 1.0
    return float(np.degrees(max(0.0, np.max(sense * (a[-1] - a)))))


def tip_reversals(traj, floor: float = 1.0) -> int:
    w = np.gradient(_repro.tip_angle(traj), traj.t)
    s = np.sign(w[np.abs(w) >= floor])
    return int(np.sum(s[1:] != s[:-1]))


def sensitivity(factors: list[float], surface: np.ndarray) -> dict:
    f = np.asarray(factors)
    d_per, d_tan = np.gradient(surface, f, f)  # axis 0: c_per factor, axis 1: c_tan factor
    grad = float(np.mean(np.abs(d_tan)) / np.mean(np.abs(d_per)))

    def grad_where(keep: np.ndarray) -> float | None:
        """The gradient ratio on the sub-grid of the factors that pass ``keep`` (differences
        taken within it, so that no difference reaches across to a left-out edge)."""
        if keep.sum() < 2:
            return None
        sub_per, sub_tan = np.gradient(surface[np.ix_(keep, keep)], f[keep], f[keep])
        return float(np.mean(np.abs(sub_tan)) / np.mean(np.abs(sub_per)))

    low = surface <= np.median(surface)
    xp, xt = np.meshgrid(f, f, indexing="ij")
    m_per = float(np.mean((xp[low] - 1.0) ** 2))
    m_tan = float(np.mean((xt[low] - 1.0) ** 2))
    valley = float(np.sqrt(m_per / m_tan)) if m_tan > 0 else None
    cov = np.cov(np.vstack([xp[low], xt[low]]))
    w, v = np.linalg.eigh(cov)
    major = v[:, int(np.argmax(w))]
    angle = float(np.degrees(np.arctan2(abs(major[1]), abs(major[0]))))
    return {
        "gradient_ratio": grad,
        # the edges where a coefficient is zero dominate the mean: the ratio without them, and near the standard
        "gradient_ratio_without_zero_factors": grad_where(f > 0.0),
        "gradient_ratio_factors_ge_1": grad_where(f >= 1.0),
        "valley_extent_ratio": valley,
        "valley_major_axis_angle_deg_from_c_per_axis": angle,
        "mean_abs_dpsi_dcper_factor": float(np.mean(np.abs(d_per))),
        "mean_abs_dpsi_dctan_factor": float(np.mean(np.abs(d_tan))),
    }


def main(argv=None) -> dict:
    args = _repro.parser(__doc__.splitlines()[0]).parse_args(argv)
    n, duration, factors = (16, 1.2, QUICK_FACTORS) if args.quick else (20, 1.5, FACTORS)
    base = _repro.run_config(n, duration)
    points = [{"drag.c_per": C_PER * a, "drag.c_tan": C_TAN * b} for a in factors for b in factors]
    runs = _repro.sweep(args, "fig9", base, points)
    by_factor = {}
    for (a, b), (_, row, tr) in zip(((a, b) for a in factors for b in factors), runs, strict=True):
        by_factor[(a, b)] = (row, tr)
    standard = by_factor[(1.0, 1.0)][1]
    surface = np.full((len(factors), len(factors)), np.nan)
    grid_rows = []
    for i, a in enumerate(factors):
        for j, b in enumerate(factors):
            row, tr = by_factor[(a, b)]
            ok = tr is not None and len(tr.t) == len(standard.t)
            surface[i, j] = psi(tr, standard) if ok else np.nan
            grid_rows.append(
                {
                    "c_per_factor": a,
                    "c_tan_factor": b,
                    "status": row.get("status"),
                    "psi": surface[i, j],
                    "straightness_final": row.get("straightness_final"),
                    "extension_time": row.get("extension_time"),
                    "overshoot_deg": overshoot_deg(tr) if tr is not None else None,
                    "tip_reversals": tip_reversals(tr) if tr is not None else None,
                }
            )
    combos = {}
    t_ext = by_factor[(1.0, 1.0)][0].get("extension_time")
    for name, (a, b) in COMBOS.items():
        row, tr = by_factor[(float(a), float(b))]
        metrics = reach_metrics(tr)
        s = straightness(tr)
        combos[name] = {
            "c_per_factor": a,
            "c_tan_factor": b,
            "psi": surface[factors.index(a), factors.index(b)],
            "straightness_final": row.get("straightness_final"),
            "extension_time": row.get("extension_time"),
            "overshoot_deg": overshoot_deg(tr),
            "tip_reversals": tip_reversals(tr),
            # the bend's radius (Y05: smaller without c_per) and the shape during the reach (more curved with 4x c_tan)
            "bend_peak_curvature": metrics.get("bend_peak_curvature"),
            "bend_disappear_time": metrics.get("bend_disappear_time"),
            "straightness_at_0.6s": float(np.interp(0.6, tr.t, s)),
            "straightness_at_standard_extension": None if t_ext is None else float(np.interp(t_ext, tr.t, s)),
        }
    # Psi surface
    fig, ax = plt.subplots(figsize=(6.5, 5), layout="constrained")
    im = ax.pcolormesh(np.array(factors) * C_PER, np.array(factors) * C_TAN, surface.T, cmap="jet", shading="nearest")
    ax.plot([C_PER], [C_TAN], "w*", ms=12, mec="k", label="measured (standard)")
    fig.colorbar(im, ax=ax, label="$\\Psi$")
    ax.set(xlabel="$c_{per}$", ylabel="$c_{tan}$", title=f"Fig. 9: $\\Psi(c_{{per}}, c_{{tan}})$ ({n} segments)")
    ax.legend(fontsize=8)
    fig_psi = _repro.save(fig, args.fig_dir, "fig9_psi", args.quick)
    # shapes
    fig, axes = plt.subplots(
        1, len(COMBOS), figsize=(2.6 * len(COMBOS), 2.4), sharex=True, sharey=True, layout="constrained"
    )
    for axk, (name, (a, b)) in zip(axes, COMBOS.items(), strict=True):
        tr = by_factor[(float(a), float(b))][1]
        idx = np.arange(0, len(tr.t), max(1, int(round(0.1 / (tr.t[1] - tr.t[0])))))
        cmap = plt.get_cmap("viridis")
        for k, i in enumerate(idx):
            c = tr.centreline[i]
            axk.plot(c[:, 0], c[:, 1], color=cmap(k / max(len(idx) - 1, 1)), lw=1)
        axk.set_title(name, fontsize=8)
        axk.set_aspect("equal")
    fig.suptitle("Centre line every 0.1 s (dark: early)", fontsize=9)
    fig_shapes = _repro.save(fig, args.fig_dir, "fig9_shapes", args.quick)
    sens = sensitivity(factors, surface)
    low_tan = [r["tip_reversals"] for r in grid_rows if r["c_tan_factor"] == 0.0]
    other = [r["tip_reversals"] for r in grid_rows if r["c_tan_factor"] >= 1.0]
    ours = {
        "factors": factors,
        "psi_surface_rows_c_per_cols_c_tan": surface,
        "grid": grid_rows,
        "combinations": combos,
        "sensitivity": sens,
        "tip_reversals_c_tan_zero_mean": float(np.mean(low_tan)),
        "tip_reversals_c_tan_ge_1_mean": float(np.mean(other)),
        "figures": {"psi": fig_psi, "shapes": fig_shapes},
    }
    data = {"paper": PAPER, "settings": {"n_segments": n, "duration": duration, "c_per": C_PER, "c_tan": C_TAN}}
    data["ours"] = ours
    path = _repro.write_json(args.json_dir, "fig9_drag_sensitivity", data, args.quick)
    print(
        f"sensitivity c_tan/c_per: gradient {sens['gradient_ratio']:.2f}, valley "
        f"{'n/a' if sens['valley_extent_ratio'] is None else format(sens['valley_extent_ratio'], '.3g')}; "
        f"-> {path}"
    )
    return data


if __name__ == "__main__":
    sys.exit(run_guarded("reproduce_fig9_drag_sensitivity", lambda: main(sys.argv[1:])))
