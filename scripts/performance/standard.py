"""## Standard reach: the paper's method (RK23 on the NumPy model) and our IDAS and CVODES paths, on
the SX virtual machine and compiled, for both muscle models."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .common import arm

if TYPE_CHECKING:
    from .runner import Run


def jobs(run: Run) -> list[tuple]:
    """The standard reach's cases, in the order they are measured."""
    out = []
    for model in ("nonlinear", "linear"):
        out.append(("baseline", model, 1e-6, 1e-8))
        if not run.quick:  # RK23 is stability-bound: a looser tolerance barely lowers its cost
            out.append(("baseline", model, 1e-3, 1e-5))
        for solver in ("idas", "cvodes"):
            for backend in run.backends:
                out.append(("ours", model, solver, backend))
    return out


def measure(run: Run, jobs: list[tuple]) -> None:
    """Time every job of :func:`jobs`, then each one's speed-up against the baseline of its muscle model."""
    rec = run.rec
    for job in jobs:
        model = job[1]
        params = arm(model, run.n_std)
        if job[0] == "baseline":
            suffix = "" if job[2] == 1e-6 else f"_rtol{job[2]:.0e}"
            rec.put("standard_reach", f"{model}/baseline_rk23{suffix}", run.baseline(params, job[2], job[3]))
        else:
            _, model, solver, backend = job
            rec.put(
                "standard_reach",
                f"{model}/{solver}/{backend}",
                run.ours(params, run.opts(solver=solver, backend=backend)),
            )
        run.bar.update()

    # ratios against the baseline
    std = rec.data["cases"]["standard_reach"]
    for model in ("nonlinear", "linear"):
        base = std[f"{model}/baseline_rk23"]
        for key, value in std.items():
            if key.startswith(model + "/") and key != f"{model}/baseline_rk23":
                value["speedup_vs_baseline"] = base["wall_time_s"] / value["wall_time_s"]


def standard_section(data: dict[str, Any]) -> list[str]:
    """The standard reach's table."""
    std = data["cases"]["standard_reach"]
    lines = [
        "## Standard reach",
        "",
        "| model | method | wall [s] | speed-up | steps | rhs evals | Jacobians | error / L | build [s] |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for key, r in std.items():
        model, method = key.split("/", 1)
        steps = "-" if r["steps"] is None else r["steps"]
        build = r.get("compile_time_s") or r.get("build_time_s", 0.0)
        lines.append(
            f"| {model} | {method} | {r['wall_time_s']:.3f} | {r.get('speedup_vs_baseline', 1.0):.0f}x | {steps} | "
            f"{r['rhs_evaluations']} | {r['jacobian_evaluations']} | {r['error_over_L']:.1e} | {build:.2f} |"
        )
    return lines
