"""## At matched accuracy: the default simulator at the cheapest screened tolerances whose error is
at most the baseline's, and the screen's cost-accuracy front."""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING, Any

import octo_casadi as oc

from .common import arm

if TYPE_CHECKING:
    from .runner import Run

MATCHED_GRID = {
    "rtol": [1e-8, 2e-8, 3e-8, 5e-8, 1e-7, 3e-7, 1e-6],
    "atol": [1e-10, 3e-10, 1e-9, 3e-9, 1e-8],
    "velocity_time_scale": [0.1, 0.3, 1.0],
}
"""Tolerances screened for the matched-accuracy row (rtol, position atol [m], velocity time scale [s])."""
MATCHED_GRID_QUICK = {"rtol": [1e-8, 1e-7, 1e-6], "atol": [1e-10, 1e-9, 1e-8], "velocity_time_scale": [0.1, 1.0]}


def matched(run: Run, params: oc.ArmParameters, base: dict[str, Any]) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The cheapest screened tolerances at least as accurate as ``base``, timed; and the screen.

    Matched accuracy: screen a grid of tolerances once each (steps, evaluations and error are
    deterministic), keep the settings at least as accurate as the baseline, take the cheapest
    (fewest right-hand-side evaluations: each is one residual and one linear solve, the bulk of
    a step's cost; then fewest steps), and time that one like every other case."""
    grid = MATCHED_GRID_QUICK if run.quick else MATCHED_GRID
    default_backend, opts, ours = run.default_backend, run.opts, run.ours
    screened = []
    for rtol, atol, vts in itertools.product(grid["rtol"], grid["atol"], grid["velocity_time_scale"]):
        r = ours(params, opts(backend=default_backend, rtol=rtol, atol=atol, velocity_time_scale=vts), runs=1)
        screened.append(
            {
                "rtol": rtol,
                "atol": atol,
                "velocity_time_scale": vts,
                "steps": r["steps"],
                "rhs_evaluations": r["rhs_evaluations"],
                "jacobian_evaluations": r["jacobian_evaluations"],
                "error_over_L": r["error_over_L"],
                "status": r["status"],
            }
        )
    ok = [c for c in screened if c["status"] == "success" and c["error_over_L"] <= base["error_over_L"]]
    best = (
        min(ok, key=lambda c: (c["rhs_evaluations"], c["steps"]))
        if ok
        else min(screened, key=lambda c: c["error_over_L"])
    )
    setting = {k: best[k] for k in ("rtol", "atol", "velocity_time_scale")}
    result = ours(params, opts(backend=default_backend, **setting))
    result = dict(
        result,
        **setting,
        accuracy_met=bool(ok),
        settings_screened=len(screened),
        settings_meeting_accuracy=len(ok),
        speedup_vs_baseline=base["wall_time_s"] / result["wall_time_s"],
    )
    return result, screened


def measure(run: Run) -> None:
    std = run.rec.data["cases"]["standard_reach"]
    for model in ("nonlinear", "linear"):
        result, screened = matched(run, arm(model, run.n_std), std[f"{model}/baseline_rk23"])
        run.rec.put("matched_accuracy", model, result)
        run.rec.put("matched_accuracy_grid", model, screened)
        run.bar.update()


def matched_section(data: dict[str, Any]) -> list[str]:
    """The matched-accuracy table and the nonlinear model's cost-accuracy front."""
    c = data["cases"]
    st = data["settings"]
    std = c["standard_reach"]
    grid = MATCHED_GRID_QUICK if st["quick"] else MATCHED_GRID
    lines = [
        "",
        "## At matched accuracy",
        "",
        "The default simulator (IDAS) at the cheapest tolerances whose error is at most the baseline's. "
        f"Screened once each: every combination of rtol {', '.join(f'{v:.0e}' for v in grid['rtol'])}; "
        f"atol {', '.join(f'{v:.0e}' for v in grid['atol'])} m; velocity time scale "
        f"{', '.join(f'{v:g}' for v in grid['velocity_time_scale'])} s. Of those at least as accurate as "
        "the baseline, the one with the fewest right-hand-side evaluations (each a residual and a linear "
        "solve) is timed like every other case:",
        "",
        "| model | rtol | atol [m] | velocity time scale [s] | wall [s] | steps | error / L | "
        "baseline error / L | speed-up | settings accurate enough |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for model, r in c["matched_accuracy"].items():
        base = std[f"{model}/baseline_rk23"]
        lines.append(
            f"| {model} | {r['rtol']:.0e} | {r['atol']:.0e} | {r['velocity_time_scale']:g} | "
            f"{r['wall_time_s']:.3f} | {r['steps']} | {r['error_over_L']:.1e} | {base['error_over_L']:.1e} | "
            f"{r['speedup_vs_baseline']:.0f}x | {r['settings_meeting_accuracy']} of {r['settings_screened']} |"
        )
    front = sorted(
        (g for g in c.get("matched_accuracy_grid", {}).get("nonlinear", []) if g["status"] == "success"),
        key=lambda g: g["rhs_evaluations"],
    )
    base_err = std["nonlinear/baseline_rk23"]["error_over_L"]
    pareto, best_err = [], float("inf")
    for g in front:  # cheapest first: keep each setting more accurate than every cheaper one
        if g["error_over_L"] < best_err:
            pareto.append(g)
            best_err = g["error_over_L"]
    lines += [
        "",
        "Nonlinear model, the screened settings on the cost-accuracy front (each more accurate than every "
        "cheaper one):",
        "",
        "| rtol | atol [m] | velocity time scale [s] | steps | rhs evals | error / L | <= baseline |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for g in pareto:
        lines.append(
            f"| {g['rtol']:.0e} | {g['atol']:.0e} | {g['velocity_time_scale']:g} | {g['steps']} | "
            f"{g['rhs_evaluations']} | {g['error_over_L']:.1e} | {'yes' if g['error_over_L'] <= base_err else 'no'} |"
        )
    return lines
