"""## Targets: the speed targets, each with the measured value and whether it is met."""

from __future__ import annotations

from typing import Any

from .process import process_targets
from .shear import SHEAR_STANDARD


def targets(data: dict[str, Any]) -> list[str]:
    """The speed targets, each with the measured value and whether it is met."""
    c = data["cases"]
    std = c["standard_reach"]
    backend = "compiled" if "nonlinear/idas/compiled" in std else "vm"
    default = std[f"nonlinear/idas/{backend}"]
    base = std["nonlinear/baseline_rk23"]
    matched = c["matched_accuracy"]["nonlinear"]
    seg = c["segments"]
    keys = list(seg)
    out = ["| target | measured | met |", "| --- | --- | --- |"]

    def row(name: str, value: str, ok: bool) -> None:
        out.append(f"| {name} | {value} | {'yes' if ok else 'no'} |")

    # the targets as restated by the decision on resolution (docs/performance.md, "Cost against
    # resolution"): cost per step, speed-up at every resolution, and equal accuracy without the 0.25 s figure
    row(
        "... at least as accurate as the RK23 baseline",
        f"error {default['error_over_L']:.1e} L against {base['error_over_L']:.1e} L",
        default["error_over_L"] <= base["error_over_L"],
    )
    rk23 = c.get("baseline_segments", {}).get("runs", {})
    speedups = {
        key: run["rk23"]["wall_time_s"] / run["ours"]["wall_time_s"]
        for key, run in rk23.items()
        if 10 <= run["segments"] <= 80 and run["model"] == "nonlinear"  # linear muscles do not make RK23 stiff
    }
    if speedups:
        low = min(speedups, key=speedups.get)
        row(
            ">= 300x faster than RK23 at every resolution from 10 to 80 segments, default tolerances "
            "(nonlinear muscles)",
            f"{min(speedups.values()):.0f}-{max(speedups.values()):.0f}x over {len(speedups)} cases (lowest: {low})",
            min(speedups.values()) >= 300,
        )
    else:
        row(
            ">= 300x faster than RK23, default tolerances (standard reach only: no --baseline-segments run)",
            f"{default['speedup_vs_baseline']:.0f}x",
            default["speedup_vs_baseline"] >= 300,
        )
    row(
        ">= 500x faster than RK23 at equal or better accuracy (the 0.25 s figure is withdrawn)",
        f"{matched['speedup_vs_baseline']:.0f}x, {matched['wall_time_s']:.3f} s (rtol {matched['rtol']:.0e}, "
        f"atol {matched['atol']:.0e}, velocity time scale {matched['velocity_time_scale']:g} s)",
        matched["speedup_vs_baseline"] >= 500 and matched["accuracy_met"],
    )
    per_step = {
        int(n): seg[n]["nonlinear"]["wall_time_s"] / seg[n]["nonlinear"]["steps"]
        for n in keys
        if seg[n]["nonlinear"].get("steps")
    }
    doublings = [(n, 2 * n) for n in sorted(per_step) if 2 * n in per_step]
    if doublings:
        ratios = {f"{a}->{b}": per_step[b] / per_step[a] for a, b in doublings}
        row(
            "cost per step <= 2.2 x per doubling of the segments",
            ", ".join(f"{k}: {v:.2f}x" for k, v in ratios.items()),
            max(ratios.values()) <= 2.2,
        )
    if "20" in seg and "40" in seg:
        r = seg["40"]["nonlinear"]["wall_time_s"] / seg["20"]["nonlinear"]["wall_time_s"]
        paper = ""
        if "nonlinear/20" in rk23 and "nonlinear/40" in rk23:
            b = rk23["nonlinear/40"]["rk23"]["wall_time_s"] / rk23["nonlinear/20"]["rk23"]["wall_time_s"]
            paper = f"; the RK23 baseline on the same equations: {b:.2f}x"
        out.append(
            f"| 40 segments against 20, whole run (no target: the step count follows the lateral modes) | "
            f"{r:.2f}x{paper} | - |"
        )
    else:
        r = seg[keys[-1]]["nonlinear"]["wall_time_s"] / seg[keys[0]]["nonlinear"]["wall_time_s"]
        row(f"{keys[-1]} segments against {keys[0]} (quick run, no target)", f"{r:.2f}x", True)
    nl_lin = default["wall_time_s"] / std[f"linear/idas/{backend}"]["wall_time_s"]
    row("nonlinear model costs <= 3 x the linear one", f"{nl_lin:.2f}x", nl_lin <= 3)
    shear = c.get("shear_viscosity", {})
    tag = f"opt-in shear viscosity {SHEAR_STANDARD:g} N s/m^2 (a model change):"
    if f"{SHEAR_STANDARD:g}/20" in shear and f"{SHEAR_STANDARD:g}/40" in shear:
        r = shear[f"{SHEAR_STANDARD:g}/40"]["wall_time_s"] / shear[f"{SHEAR_STANDARD:g}/20"]["wall_time_s"]
        row(f"{tag} 40 segments cost <= 2.2 x 20 segments", f"{r:.2f}x", r <= 2.2)
    standard = c.get("shear_viscosity_standard", {})
    if "matched_accuracy" in standard:
        m, b = standard["matched_accuracy"], standard["baseline_rk23"]
        row(
            f"{tag} >= 500x faster than its RK23 baseline at equal or better accuracy",
            f"{m['speedup_vs_baseline']:.0f}x, {m['wall_time_s']:.3f} s (error {m['error_over_L']:.1e} L against "
            f"{b['error_over_L']:.1e} L; rtol {m['rtol']:.0e}, atol {m['atol']:.0e}, velocity time scale "
            f"{m['velocity_time_scale']:g} s)",
            m["speedup_vs_baseline"] >= 500 and m["accuracy_met"],
        )
    out += process_targets(c.get("process", {}))
    return out


def targets_section(data: dict[str, Any]) -> list[str]:
    """The targets' heading and table."""
    return [
        "## Targets",
        "",
        *targets(data),
        "",
    ]
