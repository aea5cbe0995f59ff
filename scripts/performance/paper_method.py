"""### The paper's method against resolution (``--baseline-segments``, a run of its own, about 40
minutes): RK23 on the NumPy model and the default simulator at 10-80 segments."""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any

from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.codegen import find_compiler
from octo_casadi.trajectory import atomic_write

from .common import arm, error_over_length, machine, rk23_baseline

BASELINE_SEGMENTS = {"nonlinear": (10, 20, 40, 80), "linear": (10, 20, 40, 80)}
"""Resolutions at which ``--baseline-segments`` times the RK23 baseline and the default simulator."""


def baseline_segments(
    path: Path, repeats: int, cases: list[tuple[str, int]] | None = None, duration: float = 1.5
) -> None:
    """``--baseline-segments``: the paper's method (RK23 on the NumPy model) and the default simulator
    at each (muscle model, segments) of ``cases`` (default BASELINE_SEGMENTS), the standard reach
    (``duration`` [s] simulated) at default tolerances, into ``path``. Saved after every case, so an
    interrupted run keeps what it measured; a new run of the full benchmark keeps it."""
    data = json.loads(path.read_text())
    if cases is None:  # the whole measurement: start the section afresh
        data["cases"].pop("baseline_segments", None)
    section = data["cases"].setdefault("baseline_segments", {})
    section["machine"] = machine()
    runs = section.setdefault("runs", {})
    wave = oc.TravellingWave(ac_t=1.0)
    backend = "compiled" if find_compiler() else "vm"
    if cases is None:
        cases = [(model, n) for model, ns in BASELINE_SEGMENTS.items() for n in ns]
    for model, n in tqdm(cases, desc="RK23 against resolution", unit="case"):
        params = arm(model, n)
        ref = oc.simulate(params, wave, oc.SolverOptions(duration=duration, rtol=1e-10, atol=1e-12))
        sim = oc.Simulator(params, wave, oc.SolverOptions(duration=duration, backend=backend))
        walls = []
        for _ in range(repeats):
            traj = sim.run()
            walls.append(traj.stats["wall_time"])
        ours = {
            "wall_time_s": statistics.median(walls),
            "wall_times_s": walls,
            "steps": traj.stats["steps"],
            "rhs_evaluations": traj.stats["rhs_evaluations"],
            "error_over_L": error_over_length(traj.points, ref),
            "backend": backend,
        }
        runs[f"{model}/{n}"] = {
            "model": model,
            "segments": n,
            "rk23": rk23_baseline(params, wave, ref),
            "ours": ours,
            "date": machine()["date"],
        }
        atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(data, indent=2, default=float)))


def _date_range(runs: dict[str, Any], section: dict[str, Any]) -> str:
    dates = sorted({run.get("date", section["machine"]["date"]) for run in runs.values()})
    return dates[0] if len(dates) == 1 else f"{dates[0]} to {dates[-1]}"


def baseline_segments_section(data: dict[str, Any]) -> list[str]:
    """The table of ``--baseline-segments``, if it was run."""
    section = data["cases"].get("baseline_segments", {})
    runs = section.get("runs")
    if not runs:
        return []
    lines = [
        "",
        "### The paper's method against resolution",
        "",
        "`python scripts/benchmark.py --baseline-segments` times the RK23 baseline (the NumPy model, the "
        "paper's ode23 pair) and the default simulator at each resolution in one run, standard reach, rtol "
        f"1e-6, atol 1e-8; measured {_date_range(runs, section)}. Cost / previous row: the ratio of wall "
        "times to the row above. The paper's 'approximately twice as long' for 40 against 20 segments "
        "(Y05, 'Number of segments') is the one resolution figure it gives:",
        "",
        "| model | segments | RK23 [s] | rhs evals | cost / previous row | error / L | ours [s] | steps | "
        "cost / previous row | error / L | speed-up |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    prev: dict[str, tuple[float, float]] = {}
    for run in sorted(runs.values(), key=lambda r: (list(BASELINE_SEGMENTS).index(r["model"]), r["segments"])):
        model, b, o = run["model"], run["rk23"], run["ours"]
        last = prev.get(model)
        b_ratio = "" if last is None else f"{b['wall_time_s'] / last[0]:.2f}"
        o_ratio = "" if last is None else f"{o['wall_time_s'] / last[1]:.2f}"
        lines.append(
            f"| {model} | {run['segments']} | {b['wall_time_s']:.1f} | {b['rhs_evaluations']} | {b_ratio} | "
            f"{b['error_over_L']:.1e} | {o['wall_time_s']:.3f} | {o['steps']} | {o_ratio} | "
            f"{o['error_over_L']:.1e} | {b['wall_time_s'] / o['wall_time_s']:.0f}x |"
        )
        prev[model] = (b["wall_time_s"], o["wall_time_s"])
    if "nonlinear/20" in runs and "nonlinear/40" in runs:
        b20, b40 = runs["nonlinear/20"]["rk23"], runs["nonlinear/40"]["rk23"]
        o20, o40 = runs["nonlinear/20"]["ours"], runs["nonlinear/40"]["ours"]
        rk23_ratio, ours_ratio = b40["wall_time_s"] / b20["wall_time_s"], o40["wall_time_s"] / o20["wall_time_s"]
        speedups = {
            model: [r["rk23"]["wall_time_s"] / r["ours"]["wall_time_s"] for r in runs.values() if r["model"] == model]
            for model in BASELINE_SEGMENTS
        }
        faster = "; ".join(
            f"{min(v):.0f} to {max(v):.0f} times with the {model} muscles" for model, v in speedups.items() if v
        )
        lines += [
            "",
            f"On the same equations the paper's method costs {rk23_ratio:.2f} times as much at 40 segments as "
            f"at 20 ({b40['rhs_evaluations'] / b20['rhs_evaluations']:.2f} times the evaluations; the paper: "
            f"'approximately twice'), with an error that goes from {b20['error_over_L']:.1e} to "
            f"{b40['error_over_L']:.1e} L. The default simulator's cost grows {ours_ratio:.2f}-fold "
            f"({o40['steps'] / o20['steps']:.2f} times the steps, {ours_ratio * o20['steps'] / o40['steps']:.2f} "
            f"times the cost per step). It is faster than RK23 at every resolution above: {faster}.",
        ]
    return lines
