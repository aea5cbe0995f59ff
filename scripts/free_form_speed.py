"""How fast is a certified free-form solve? One ``solve_task`` run, timed part by part.

By default the CI hold task by single shooting (4 segments, T* = 0.2 s, hold 0.05 s, 2 control
intervals, 1 mesh interval each, the exact model only): the three starts (wave, pulse, zero),
each verified by a plain simulation at rtol 1e-8, then the reduced Hessian of the kept start and
the mesh check by doubling. Issue #16's target for 4 segments: certified within a minute on a
2-core machine. Other problems from the command line, e.g. the 8-segment one:

    python scripts/free_form_speed.py
    python scripts/free_form_speed.py --segments 8 --target-time 0.5 --hold 0.125 --intervals 4 --mesh 3
    python scripts/free_form_speed.py --method multiple-shooting
    python scripts/free_form_speed.py --workers 2      # the three starts on two processes

Writes a JSON (default docs/optimal_control/free_form_speed[_<method>_<segments>].json): the NLP's size
(variables, constraints, Jacobian nonzeros), iterations and Hessians per start, seconds per
iteration, where the wall time went, the total wall and CPU time, whether the answer is certified
and its effort, and the load average before and after (the machine is shared: compare runs of the
same minutes only). Prints the numbers as a markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from pathlib import Path
from typing import Any

import octo_casadi as oc
from octo_casadi.cli import positive_int, run_guarded
from octo_casadi.files import atomic_write, check_output_file, software_versions
from octo_casadi.optimal_control import ControlGrid, Task, solve_task
from octo_casadi.optimal_control.free_form_task import METHODS, TaskResult
from octo_casadi.parameters import ParameterError
from octo_casadi.trajectory import json_clean

OUT = Path(__file__).resolve().parents[1] / "docs" / "optimal_control"


def _smoothing(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma list of numbers, e.g. 0.05,0") from None
    if not values or any(not 0.0 <= v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is out of range: use values in [0, 1], e.g. 0.05,0")
    return values


def _seconds(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def summary(result: TaskResult, wall: float, cpu: float, load: tuple[list[float], list[float]]) -> dict[str, Any]:
    """The benchmark's numbers from one solve (what the JSON holds)."""
    cert = result.certification
    doubled = cert.get("mesh_doubled") or {}
    timing = dict(getattr(result, "timing", {}) or {})
    starts = [
        {
            "start": r["start"],
            "status": r["status"],
            "effort": r.get("effort"),
            "iterations": r.get("iterations"),
            "hessians": r.get("hessians"),
            "hessian_time": r.get("hessian_time"),
            "verify_time": r.get("verify_time"),
            "wall_time": r.get("wall_time"),
            "time_per_iteration": (r["wall_time"] / r["iterations"]) if r.get("iterations") else None,
        }
        for r in result.starts
    ]
    iterations = sum(int(s["iterations"] or 0) for s in starts) + int(doubled.get("iterations") or 0)
    hessians = sum(int(s["hessians"] or 0) for s in starts) + int(doubled.get("hessians") or 0)
    hessians += 1 if "reduced_hessian" in timing else 0
    hessian_time = sum(float(s["hessian_time"] or 0.0) for s in starts) + float(doubled.get("hessian_time") or 0.0)
    return {
        "method": result.method,
        "segments": result.arm.get("n_segments"),
        "task": result.task,
        "mesh": None,
        "variables": result.size.get("variables"),
        "constraints": result.size.get("constraints"),
        "jacobian_nonzeros": result.size.get("jacobian_nonzeros"),
        "iterations_per_start": {s["start"]: s["iterations"] for s in starts},
        "mesh_check": doubled,
        "iterations": iterations,
        "hessian_calls": hessians,
        "hessian_time": hessian_time,
        "time_per_iteration": wall / max(iterations, 1),
        "timing": timing,
        "starts": starts,
        "wall_time": wall,
        "cpu_time": cpu,
        "certified": bool(cert.get("certified")),
        "status": result.status,
        "effort": result.effort,
        "wave_effort": result.wave_effort,
        "mesh_change": result.mesh_change,
        "reduced_hessian_min_eig": result.reduced_hessian_min_eig,
        "load_average_start": load[0],
        "load_average_end": load[1],
    }


def table(data: dict[str, Any]) -> str:
    """The numbers as a markdown table (one row per start, the mesh check, the whole solve)."""
    rows = [
        "| part | iterations | Hessians | Hessian time [s] | wall [s] | s / iteration |",
        "|---|---|---|---|---|---|",
    ]
    for s in data["starts"]:
        tpi = "-" if s["time_per_iteration"] is None else f"{s['time_per_iteration']:.2f}"
        rows.append(
            f"| start {s['start']} ({s['status']}) | {s['iterations']} | {s['hessians']} | "
            f"{_seconds(s['hessian_time'])} | {_seconds(s['wall_time'])} | {tpi} |"
        )
    m = data["mesh_check"]
    if m:
        its = int(m.get("iterations") or 0)
        tpi = f"{m['wall_time'] / its:.2f}" if its and m.get("wall_time") else "-"
        rows.append(
            f"| mesh check (M = {m['mesh']}, {m['ipopt_status']}) | {its} | {m.get('hessians', '-')} | "
            f"{_seconds(m.get('hessian_time'))} | {_seconds(m.get('wall_time'))} | {tpi} |"
        )
    t = data["timing"]
    waves = t.get("wave_simulations", "-")
    rows.append(f"| least wave ({waves} plain simulations) | | | | {_seconds(t.get('wave_reference'))} | |")
    if "reduced_hessian" in t:
        rows.append(f"| reduced Hessian | | 1 | | {_seconds(t['reduced_hessian'])} | |")
    rows.append(
        f"| **total** (CPU {data['cpu_time']:.1f} s) | {data['iterations']} | {data['hessian_calls']} | "
        f"{data['hessian_time']:.1f} | {data['wall_time']:.1f} | {data['time_per_iteration']:.2f} |"
    )
    change = "-" if data["mesh_change"] is None else f"{data['mesh_change']:.2g}"
    head = (
        f"{data['method']}, {data['segments']} segments: {data['variables']} variables, {data['constraints']} "
        f"constraints, {data['jacobian_nonzeros']} Jacobian nonzeros; {data['status']}, certified "
        f"{data['certified']}, effort {data['effort']:.7g} s, mesh change {change}; "
        f"{data.get('workers', 1)} worker process(es) for the starts; load average "
        f"{data['load_average_start'][0]:.2f} -> {data['load_average_end'][0]:.2f}"
    )
    return head + "\n\n" + "\n".join(rows)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--method", choices=METHODS, default="single-shooting", help="transcription (default single-shooting)"
    )
    p.add_argument("--segments", type=int, default=4, help="number of segments (default 4)")
    p.add_argument("--target-time", type=float, default=0.2, help="T* [s] (default 0.2)")
    p.add_argument("--hold", type=float, default=0.05, help="hold window after T* [s] (default 0.05)")
    p.add_argument("--report-extra", type=float, default=0.0, help="plain simulation beyond the window [s] (default 0)")
    p.add_argument("--intervals", type=positive_int, default=2, help="control intervals on [0, T*] (default 2)")
    p.add_argument("--mesh", type=positive_int, default=1, help="mesh intervals per control interval (default 1)")
    p.add_argument("--smoothing", type=_smoothing, default=(0.0,), help="force-velocity smoothing stages (default 0)")
    p.add_argument("--max-iter", type=positive_int, default=60, help="IPOPT iterations per stage (default 60)")
    p.add_argument(
        "--workers", type=positive_int, default=1, help="processes the starts run on (default 1: one after the other)"
    )
    p.add_argument(
        "--json", type=Path, help="output JSON (default docs/optimal_control/free_form_speed[_METHOD_N][_wW].json)"
    )
    args = p.parse_args()
    if args.segments < 3:
        raise ParameterError(f"--segments = {args.segments} is out of range: use an integer >= 3")
    default = args.segments == 4 and args.method == "single-shooting"
    name = "free_form_speed" + ("" if default else f"_{args.method}_{args.segments}")
    name += "" if args.workers == 1 else f"_w{args.workers}"
    out = args.json or OUT / f"{name}.json"
    check_output_file(out, "--json")
    task = Task("hold", args.target_time, hold=args.hold, report_extra=args.report_extra)
    arm = oc.ArmParameters()
    arm = arm.replace(geometry=arm.geometry.replace(n_segments=args.segments))
    load_start = list(os.getloadavg())
    print(f"{args.method}, {args.segments} segments, {task.describe()}; load average {load_start[0]:.2f}", flush=True)
    wall, cpu = time.perf_counter(), time.process_time()
    cpu_children = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = solve_task(
        task,
        arm,
        method=args.method,
        grid=ControlGrid(args.intervals),
        mesh=args.mesh,
        smoothing=args.smoothing,
        max_iter=args.max_iter,
        progress=True,
        workers=args.workers,
    )
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the pool's workers, ended and waited for
    cpu += (after.ru_utime + after.ru_stime) - (cpu_children.ru_utime + cpu_children.ru_stime)
    data = summary(result, wall, cpu, (load_start, list(os.getloadavg())))
    data["mesh"] = args.mesh
    data["intervals"] = args.intervals
    data["workers"] = args.workers
    data["smoothing"] = list(args.smoothing)
    data["versions"] = software_versions()
    data["command"] = " ".join(["python", "scripts/free_form_speed.py", *sys.argv[1:]])
    body = json.dumps(json_clean(data), indent=1)
    atomic_write(out, lambda tmp: Path(tmp).write_text(body))
    print(result.summary())
    print()
    print(table(data))
    print(f"\nwritten {out}")


if __name__ == "__main__":
    sys.exit(run_guarded("free_form_speed", main))
