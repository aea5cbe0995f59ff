"""### Instructions per step (``--instructions``, a run of its own, about 15 minutes): what the standard
reach executes inside IDAS, counted by valgrind, for each state order and linear solver."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.trajectory import atomic_write

from .common import STATE_ORDERS, arm, machine

INSTRUCTION_CASES = [
    *((n, order, "csparse") for n in (10, 20, 40) for order in STATE_ORDERS),
    *((80, order, solver) for solver in ("csparse", "qr") for order in STATE_ORDERS),
]
"""(segments, state order, linear solver) whose instructions are counted by ``--instructions``."""

_COUNTED_RUN = """
import json, sys
import octo_casadi as oc
n, order, solver = int(sys.argv[1]), sys.argv[2], sys.argv[3]
params = oc.ArmParameters()
params = params.replace(geometry=params.geometry.replace(n_segments=n))
options = oc.SolverOptions(backend="compiled", state_order=order, linear_solver=solver)
traj = oc.Simulator(params, oc.TravellingWave(), options).run()
print(json.dumps({k: traj.stats[k] for k in ("steps", "rhs_evaluations", "jacobian_evaluations")}))
"""


def count_instructions(n: int, order: str, solver: str) -> dict[str, Any]:
    """Instructions the standard reach executes inside IDAS (IDACalcIC and IDASolve), counted by
    valgrind's callgrind: unlike wall time on a shared machine, the same for the same binaries
    and inputs whatever else runs."""
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            "valgrind", "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=IDASolve",
            "--toggle-collect=IDACalcIC", f"--callgrind-out-file={tmp}/callgrind.out",
            sys.executable, "-c", _COUNTED_RUN, str(n), order, solver,
        ]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
    collected = [line for line in proc.stderr.splitlines() if "Collected :" in line]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["instructions"] = int(collected[-1].split(":")[1].strip())
    return {"segments": n, "state_order": order, "linear_solver": solver, **result}


def instructions(path: Path) -> None:
    """``--instructions``: count every INSTRUCTION_CASES run (two at a time) and add them to ``path``."""
    import shutil
    from concurrent.futures import ThreadPoolExecutor

    if shutil.which("valgrind") is None:
        raise SystemExit("--instructions needs valgrind (e.g. the Debian package valgrind)")
    for n, order, solver in INSTRUCTION_CASES:  # compile (and cache) each model outside valgrind
        options = oc.SolverOptions(backend="compiled", state_order=order, linear_solver=solver, duration=0.01)
        oc.Simulator(arm("nonlinear", n), oc.TravellingWave(), options)
    with ThreadPoolExecutor(max_workers=2) as pool:
        rows = list(
            tqdm(pool.map(lambda case: count_instructions(*case), INSTRUCTION_CASES), total=len(INSTRUCTION_CASES))
        )
    data = json.loads(path.read_text())
    data["cases"]["instructions"] = {"machine": machine(), "runs": rows}
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(data, indent=2, default=float)))


def instruction_section(data: dict[str, Any]) -> list[str]:
    """The table of ``--instructions`` (the state order and the linear solver), if it was run."""
    counted = data["cases"].get("instructions")
    if not counted:
        return []
    runs = {(r["segments"], r["state_order"], r["linear_solver"]): r for r in counted["runs"]}
    lines = [
        "",
        "### Instructions per step",
        "",
        "Wall times on this shared machine scatter by 20-30% between runs of the same case, more than "
        "the effects in the two tables above. `python scripts/benchmark.py --instructions` counts instead "
        "what the standard reach executes inside IDAS (`valgrind --tool=callgrind`, counting from "
        "`IDACalcIC` and `IDASolve` on), which repeats exactly whatever else the machine does; measured "
        f"{counted['machine']['date']}. Compiled backend:",
        "",
        "| segments | linear solver | model order: steps | instructions per step | nested dissection: steps | "
        "instructions per step | nested / model |",
        "| ---: | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for n, order, solver in INSTRUCTION_CASES:
        if order != "model" or (n, "nested_dissection", solver) not in runs:
            continue
        mo, nd = runs[n, "model", solver], runs[n, "nested_dissection", solver]
        per_m, per_n = mo["instructions"] / mo["steps"], nd["instructions"] / nd["steps"]
        lines.append(
            f"| {n} | {solver} | {mo['steps']} | {per_m / 1e3:.0f}k | {nd['steps']} | {per_n / 1e3:.0f}k | "
            f"{per_n / per_m:.2f} |"
        )
    return lines
