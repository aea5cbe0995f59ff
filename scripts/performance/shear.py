"""## Opt-in: shear viscosity (``MuscleParameters.shear_viscosity``, a model change): its cost at every
resolution timed beside the faithful model, how far it moves the arm, the paper's reach measures
with and without it, and its own RK23 baseline and matched-accuracy run."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

import octo_casadi as oc
from octo_casadi.analysis import reach_metrics

from .common import arm, error_over_length, with_shear
from .matched import matched

if TYPE_CHECKING:
    from .runner import Run

SHEAR_VALUES = [3.0, 9.0]
"""Shear viscosities alpha_s [N s/m^2] whose cost against resolution is measured (opt-in model change)."""
SHEAR_VALUES_QUICK = [9.0]
SHEAR_STANDARD = 9.0
"""alpha_s of the standard reach's own baseline and matched-accuracy run (= alpha0 of Y05 Eq. 11)."""

METRICS = {
    "extension_time": ("extension time", "s", "{:.2f}"),
    "bend_peak_velocity": ("bend point's peak velocity", "m/s", "{:.3f}"),
    "bend_peak_velocity_time": ("... reached at", "s", "{:.2f}"),
    "bend_disappear_time": ("bend gone at", "s", "{:.2f}"),
    "bend_path_deviation": ("bend path's deviation from its chord", "chord", "{:.3f}"),
    "bend_peak_curvature": ("bend's peak curvature", "1/m", "{:.1f}"),
    "drag_work_perpendicular": ("perpendicular drag work", "mJ", "{:.2f}"),
    "drag_work_tangential": ("tangential drag work", "mJ", "{:.2f}"),
}
"""Reach measures (octo_casadi.analysis.reach_metrics) compared with and without the shear viscosity."""


def metric_subset(traj: oc.Trajectory) -> dict[str, Any]:
    m = reach_metrics(traj)
    return {k: m.get(k) for k in METRICS}


def measure(run: Run) -> None:
    rec, quick, segments, opts, ref_for = run.rec, run.quick, run.segments, run.opts, run.ref_for
    ours_interleaved, baseline, default_backend = run.ours_interleaved, run.baseline, run.default_backend
    p0 = arm("nonlinear", run.n_std)
    # 5. the opt-in shear viscosity (a model change): what it buys and how far it moves the arm
    for alpha_s in SHEAR_VALUES_QUICK if quick else SHEAR_VALUES:
        for n in segments:
            faithful = ref_for(arm("nonlinear", n))
            params = with_shear(arm("nonlinear", n), alpha_s)
            plain, result = ours_interleaved([arm("nonlinear", n), params], opts(backend=default_backend))
            result["faithful_wall_time_s"] = plain["wall_time_s"]
            result["faithful_steps"] = plain["steps"]
            own = ref_for(params)
            result["model_change_max_over_L"] = error_over_length(own.points, faithful)
            result["model_change_final_over_L"] = float(
                np.max(np.linalg.norm(own.points[-1] - faithful.points[-1], axis=-1)) / params.geometry.length
            )
            rec.put("shear_viscosity", f"{alpha_s:g}/{n}", result)
        # what the model change does to the paper's measures of the standard reach
        rec.put("shear_viscosity_metrics", f"{alpha_s:g}", metric_subset(ref_for(with_shear(p0, alpha_s))))
        run.bar.update()
    rec.put("shear_viscosity_metrics", "0", metric_subset(ref_for(p0)))
    params = with_shear(p0, SHEAR_STANDARD)
    base = baseline(params)
    rec.put("shear_viscosity_standard", "baseline_rk23", base)
    result, screened = matched(run, params, base)
    rec.put("shear_viscosity_standard", "matched_accuracy", result)
    rec.put("shear_viscosity_standard", "matched_accuracy_grid", screened)
    run.bar.update()


def shear_section(data: dict[str, Any]) -> list[str]:
    """The opt-in shear viscosity's tables (``MuscleParameters.shear_viscosity``)."""
    c = data["cases"]
    shear = c.get("shear_viscosity")
    if not shear:
        return []
    seg = c["segments"]
    lines = [
        "",
        "## Opt-in: shear viscosity",
        "",
        "`muscle.shear_viscosity = alpha_s` adds a dashpot along both diagonals of every compartment "
        "(docs/model.md, 'Shear viscosity'): it damps the lateral modes above at first order. It is a model "
        "change, off by default. The default simulator at default tolerances, each row timed with its runs "
        "interleaved with the faithful model's at the same resolution (so that both see the same machine "
        "load); error against the changed model's own reference; model change: distance of its reference "
        "from the faithful model's, the largest over the reach and at the end:",
        "",
        "| alpha_s [N s/m^2] | segments | wall [s] | steps | cost / previous row | faithful model [s] | "
        "speed-up over faithful | error / L | model change, largest / L | model change, at the end / L |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    prev: dict[str, float] = {}
    for key, r in shear.items():
        alpha_s, n = key.split("/")
        faithful = r.get("faithful_wall_time_s", seg[n]["nonlinear"]["wall_time_s"])
        ratio = f"{r['wall_time_s'] / prev[alpha_s]:.2f}" if alpha_s in prev else ""
        lines.append(
            f"| {alpha_s} | {n} | {r['wall_time_s']:.3f} | {r['steps']} | {ratio} | {faithful:.3f} | "
            f"{faithful / r['wall_time_s']:.1f}x | {r['error_over_L']:.1e} | {r['model_change_max_over_L']:.1e} | "
            f"{r['model_change_final_over_L']:.1e} |"
        )
        prev[alpha_s] = r["wall_time_s"]
    metrics = c.get("shear_viscosity_metrics", {})
    if metrics:
        values = sorted(metrics, key=float)
        lines += [
            "",
            "The paper's measures of the standard reach (`octo_casadi.analysis.reach_metrics`, on each model's "
            "reference run):",
            "",
            "| measure | unit | " + " | ".join("faithful" if v == "0" else f"alpha_s = {v}" for v in values) + " |",
            "| --- | --- | " + " | ".join("---:" for _ in values) + " |",
        ]
        for key, (label, unit, fmt) in METRICS.items():
            scale = 1e3 if unit == "mJ" else 1.0
            cells = ["-" if metrics[v].get(key) is None else fmt.format(scale * metrics[v][key]) for v in values]
            lines.append(f"| {label} | {unit} | " + " | ".join(cells) + " |")
    standard = c.get("shear_viscosity_standard", {})
    if "matched_accuracy" in standard:
        m, b = standard["matched_accuracy"], standard["baseline_rk23"]
        lines += [
            "",
            f"Standard reach with alpha_s = {SHEAR_STANDARD:g} N s/m^2 against its own RK23 baseline (the NumPy "
            "oracle has the same element), at the cheapest screened tolerances at least as accurate as that "
            "baseline (same screen as 'At matched accuracy'):",
            "",
            "| method | rtol | atol [m] | velocity time scale [s] | wall [s] | steps | rhs evals | error / L | "
            "speed-up |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
            f"| baseline_rk23 | 1e-06 | 1e-08 | - | {b['wall_time_s']:.3f} | - | {b['rhs_evaluations']} | "
            f"{b['error_over_L']:.1e} | 1x |",
            f"| idas ({m['settings_meeting_accuracy']} of {m['settings_screened']} settings accurate enough) | "
            f"{m['rtol']:.0e} | {m['atol']:.0e} | {m['velocity_time_scale']:g} | {m['wall_time_s']:.3f} | "
            f"{m['steps']} | {m['rhs_evaluations']} | {m['error_over_L']:.1e} | {m['speedup_vs_baseline']:.0f}x |",
        ]
    return lines
