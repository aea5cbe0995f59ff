"""## The process as a user feels it (``--process``, a run of its own): fresh processes, whole wall
time: import, cached and cold ``octo-arm simulate``, a sweep's throughput, optimize and an
amplitude curve, against the targets of issue 20."""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.codegen import find_compiler

from .common import ROOT, arm, machine, put_case

OCTO_ARM = [sys.executable, "-m", "octo_casadi.cli"]
"""``octo-arm`` as a fresh process (the console script runs the same ``main``)."""
PROCESS_SEGMENTS = (20, 40)
PROCESS_SEGMENTS_QUICK = (4,)
SWEEP_POINTS, SWEEP_POINTS_QUICK = 64, 8
PROCESS_TARGETS = {
    "import_ratio": 3.0,
    "cached_overhead_s": 1.0,
    "cold_s": 6.0,
    "cold_over_vm_s": 2.0,
    "sweep_efficiency": 0.7,
    "optimize_cold_s": 30.0,
    "optimize_warm_s": 5.0,
    "curve_warm_s": 60.0,
}
"""Issue targets of the process section (seconds, or ratios)."""


def _timed(cmd: list[str], env: dict[str, str], timeout: float = 3600.0) -> tuple[float, str]:
    """Wall time [s] of a fresh process, and its stdout (it must succeed)."""
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr[-1500:]}")
    return wall, proc.stdout + proc.stderr


def _integration_time(output: str) -> float:
    """The 'wall time' line of ``octo-arm simulate`` (integration only) [s]."""
    for line in output.splitlines():
        if line.strip().startswith("wall time"):
            return float(line.split()[2])
    raise RuntimeError(f"no wall time in the output of octo-arm simulate:\n{output[-1500:]}")


def _wait_for_library(cache: Path, deadline_s: float) -> float:
    """Seconds until a background build's record appears in ``cache`` (inf if it does not)."""
    start = time.perf_counter()
    while not list(cache.glob("*.json")):
        if time.perf_counter() - start > deadline_s:
            return float("inf")
        time.sleep(0.5)
    while list(cache.glob(".job-*")):  # the builder removes its job when the library is in place
        time.sleep(0.2)
    return time.perf_counter() - start


def process_costs(path: Path | None, quick: bool, repeats: int = 3) -> dict[str, Any]:
    """``--process``: what a user waits for, whole processes included (issue 20's targets)."""
    import shutil
    import tempfile

    segments = PROCESS_SEGMENTS_QUICK if quick else PROCESS_SEGMENTS
    out: dict[str, Any] = {"machine": machine(), "quick": quick, "repeats": repeats}
    scratch = Path(tempfile.mkdtemp(prefix="octo-bench-"))
    env = {**os.environ, "OCTO_CASADI_CACHE": str(scratch / "warm")}
    # byte code cached as an installed package has it (PYTHONDONTWRITEBYTECODE made every process compile ~60 modules)
    env = {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = str(scratch / "pyc")
    try:
        # import time, interleaved so that the machine's load hits both alike
        oc_t, ca_t = [], []
        for _ in range(max(repeats, 3) + 2):
            oc_t.append(_timed([sys.executable, "-c", "import octo_casadi"], env)[0])
            ca_t.append(_timed([sys.executable, "-c", "import casadi"], env)[0])
        out["import"] = {
            "octo_casadi_s": min(oc_t),
            "casadi_s": min(ca_t),
            "ratio": min(oc_t) / min(ca_t),
            "command": 'python -c "import octo_casadi" against python -c "import casadi" (minimum of each)',
        }
        for n in tqdm(segments, desc="process: simulate", unit="resolution"):
            base = [*OCTO_ARM, "simulate", "--segments", str(n), "--no-progress"]
            row: dict[str, Any] = {}
            _timed([*base, "--backend", "compiled"], env)  # warm the cache
            cached = [_timed(base, env) for _ in range(repeats)]
            walls = [w for w, _ in cached]
            integ = [_integration_time(o) for _, o in cached]
            k = int(np.argsort(walls)[len(walls) // 2])
            row["cached"] = {"whole_s": walls[k], "integration_s": integ[k], "overhead_s": walls[k] - integ[k]}
            row["vm_whole_s"] = statistics.median(_timed([*base, "--backend", "vm"], env)[0] for _ in range(repeats))
            cold_env = {**env, "OCTO_CASADI_CACHE": str(scratch / f"cold-{n}")}
            wall, output = _timed(base, cold_env)
            row["cold"] = {"whole_s": wall, "ran_on": "vm" if "; vm)" in output else "compiled"}
            row["cold"]["library_ready_after_s"] = _wait_for_library(scratch / f"cold-{n}", 1800)
            wall, output = _timed(base, cold_env)
            row["cold"]["next_run_whole_s"] = wall
            row["cold"]["next_run_from_cache"] = "from cache" in output
            eager_env = {**env, "OCTO_CASADI_CACHE": str(scratch / f"eager-{n}")}
            row["eager_compiled_cold_s"] = _timed([*base, "--backend", "compiled"], eager_env)[0]
            out[f"simulate/{n}"] = row
            put_case(path, "process", out)
        out["sweep"] = sweep_throughput(segments[0], SWEEP_POINTS_QUICK if quick else SWEEP_POINTS, scratch, env)
        put_case(path, "process", out)
        if not quick:
            opt = [*OCTO_ARM, "optimize", "--target-time", "0.8"]
            cold_env = {**env, "OCTO_CASADI_CACHE": str(scratch / "optimize")}
            cold_s = _timed(opt, cold_env)[0]
            # 'auto' ran the cold process on the virtual machine and left the libraries building: warm means built
            ready_s = _wait_for_library(scratch / "optimize", 1800)
            warm = [_timed(opt, cold_env)[0] for _ in range(repeats)]  # the median: one run is at the host's mercy
            out["optimize"] = {
                "cold_s": cold_s,
                "libraries_ready_after_s": ready_s,
                "warm_s": statistics.median(warm),
                "warm_runs_s": warm,
            }
            curve = [*OCTO_ARM, "amplitude-curve", "--from", "0.6", "--to", "1.4", "--points", "12"]
            curve += ["--no-progress", "--out", str(scratch / "curve.csv")]
            out["amplitude_curve"] = {"points": 12, "warm_s": _timed(curve, cold_env)[0]}
            put_case(path, "process", out)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return out


SWEEP_DRIVER = (
    "import json, sys\n"
    "sys.path.insert(0, {scripts!r})\n"
    "from performance.process import sweep_here\n"
    "print(json.dumps(sweep_here({n}, {points}, {out!r})))\n"
)
"""The sweep's driver process: ``python -c``, whose workers import octo_casadi and nothing else, as those
of ``octo-arm sweep`` do (spawned workers import the driver's main script: this benchmark's would add its
own imports, SciPy's integrators among them, about 1 s of CPU, to every worker's start)."""


def sweep_throughput(n: int, points: int, scratch: Path, env: dict[str, str]) -> dict[str, Any]:
    """Runs per second of a ``points``-point sweep on all cores against cores / one run's integration
    time, both measured in one fresh driver process (:data:`SWEEP_DRIVER`)."""
    code = SWEEP_DRIVER.format(scripts=str(ROOT / "scripts"), n=n, points=points, out=str(scratch / f"sweep-{n}"))
    _, output = _timed([sys.executable, "-c", code], env)
    return json.loads(next(line for line in reversed(output.splitlines()) if line.startswith("{")))


def sweep_here(n: int, points: int, out: str) -> dict[str, Any]:
    """:func:`sweep_throughput` in this process (its driver)."""
    from octo_casadi.config import RunConfig
    from octo_casadi.sweep import SweepPoint, SweepSpec, run_sweep

    params = arm("nonlinear", n)
    options = oc.SolverOptions(backend="compiled" if find_compiler() else "vm")
    sim = oc.Simulator(params, oc.TravellingWave(), options)
    single = statistics.median(sim.run().stats["wall_time"] for _ in range(3))
    cores = os.cpu_count() or 1
    values = np.linspace(0.55, 0.7, points)
    spec = SweepSpec(
        base=RunConfig(arm=params, solver=options),
        points=tuple(SweepPoint.from_dict({"activation.ac_a": float(v)}) for v in values),
        output_dir=Path(out),
        save_trajectories=False,
        backend=options.backend,
    )
    began, start = time.time(), time.perf_counter()
    run_sweep(spec, workers=cores, progress=False)
    wall = time.perf_counter() - start
    ideal = cores / single
    return {
        **_sweep_timeline(Path(out) / "runs", began),
        "segments": n,
        "points": points,
        "cores": cores,
        "single_integration_s": single,
        "sweep_wall_s": wall,
        "runs_per_s": points / wall,
        "ideal_runs_per_s": ideal,
        "efficiency": points / wall / ideal,
        "driver": "python -c (a fresh process)",
    }


def _sweep_timeline(runs: Path, began: float) -> dict[str, float]:
    """From a sweep's run records: the median integration time of a point in a worker [s] (against the
    single run's: what running all cores at once costs each run) and the longest worker start [s]
    (its first record's time after the sweep began, less that point's integration)."""
    first: dict[int, tuple[float, float]] = {}  # by worker: (its first record's time, that point's integration)
    integration = []
    for path in runs.glob("*.json"):
        record = json.loads(path.read_text())
        integration.append(record["row"]["wall_time"])
        end, pid = path.stat().st_mtime, record["worker"]["pid"]
        if pid not in first or end < first[pid][0]:
            first[pid] = (end, record["row"]["wall_time"])
    start = max(end - began - integrated for end, integrated in first.values())
    return {"worker_integration_s": statistics.median(integration), "worker_start_s": start}


def process_targets(p: dict[str, Any]) -> list[str]:
    """Target rows of the process section, if it was measured."""
    if not p:
        return []
    t = PROCESS_TARGETS
    rows = []

    def row(name: str, value: str, ok: bool) -> None:
        rows.append(f"| {name} | {value} | {'yes' if ok else 'no'} |")

    imp = p["import"]
    row(
        f"`import octo_casadi` <= {t['import_ratio']:g} x `import casadi`",
        f"{imp['ratio']:.2f}x ({imp['octo_casadi_s']:.2f} s against {imp['casadi_s']:.2f} s)",
        imp["ratio"] <= t["import_ratio"],
    )
    for key in sorted((k for k in p if k.startswith("simulate/")), key=lambda k: int(k.split("/")[1])):
        n, r = key.split("/")[1], p[key]
        c = r["cached"]
        row(
            f"cached `octo-arm simulate`, {n} segments: whole process <= integration + {t['cached_overhead_s']:g} s",
            f"{c['whole_s']:.2f} s = {c['integration_s']:.2f} s + {c['overhead_s']:.2f} s",
            c["overhead_s"] <= t["cached_overhead_s"],
        )
        cold = r["cold"]
        limit = min(t["cold_s"], r["vm_whole_s"] + t["cold_over_vm_s"])
        row(
            f"cold first run (empty cache), {n} segments: <= {t['cold_s']:g} s and <= the VM's "
            f"+ {t['cold_over_vm_s']:g} s",
            f"{cold['whole_s']:.2f} s (VM {r['vm_whole_s']:.2f} s; eager compile {r['eager_compiled_cold_s']:.1f} s)",
            cold["whole_s"] <= limit,
        )
    sw = p.get("sweep")
    if sw:
        row(
            f"{sw['points']}-point sweep on {sw['cores']} cores >= {t['sweep_efficiency']:.0%} of cores / one run",
            f"{sw['efficiency']:.0%} ({sw['runs_per_s']:.2f} against {sw['ideal_runs_per_s']:.2f} runs/s, "
            f"{sw['segments']} segments{_sweep_detail(sw)})",
            sw["efficiency"] >= t["sweep_efficiency"],
        )
    if "optimize" in p:
        o = p["optimize"]
        row(
            f"`octo-arm optimize --target-time 0.8` cold <= {t['optimize_cold_s']:g} s",
            f"{o['cold_s']:.1f} s",
            o["cold_s"] <= t["optimize_cold_s"],
        )
        runs = len(o.get("warm_runs_s", ()))
        row(
            f"... warm <= {t['optimize_warm_s']:g} s" + (f" (median of {runs})" if runs > 1 else ""),
            f"{o['warm_s']:.1f} s",
            o["warm_s"] <= t["optimize_warm_s"],
        )
    if "amplitude_curve" in p:
        a = p["amplitude_curve"]
        row(
            f"{a['points']}-point amplitude curve, warm <= {t['curve_warm_s']:g} s",
            f"{a['warm_s']:.1f} s",
            a["warm_s"] <= t["curve_warm_s"],
        )
    return rows


def _sweep_detail(sw: dict[str, Any]) -> str:
    """Where a sweep's time went beyond its runs, if measured: a run's integration in a worker against
    the single run's, and the workers' start."""
    if "worker_integration_s" not in sw:
        return ""
    return (
        f"; a point integrates in {sw['worker_integration_s']:.2f} s in a worker against "
        f"{sw['single_integration_s']:.2f} s alone, the workers start in {sw['worker_start_s']:.1f} s"
    )


def process_section(data: dict[str, Any]) -> list[str]:
    """The tables of ``--process``, if it was run."""
    p = data["cases"].get("process")
    if not p:
        return []
    lines = [
        "",
        "## The process as a user feels it",
        "",
        f"Measured by `python scripts/benchmark.py --process{' --quick' if p['quick'] else ''}` "
        f"({p['machine']['date']}): fresh processes, whole wall time, imports and model building included. "
        "Cold: an empty `OCTO_CASADI_CACHE`, the default backend 'auto' (the run uses the virtual machine while "
        "the library compiles in the background); eager: `--backend compiled` with an empty cache (the "
        "command line's default before 'auto'). Library ready: seconds after the cold run ended until the "
        f"background build's library was in the cache. Load: `import casadi` took {p['import']['casadi_s']:.2f} s "
        "in this run (0.17 s on the idle machine of issue 20), a measure of how fast the host ran: the "
        "absolute times move with it; the ratios are measured in the same run.",
        "",
        "| segments | cached: whole [s] | integration [s] | VM whole [s] | cold whole [s] | library ready [s] "
        "| next run [s] | eager compile, whole [s] |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for key in sorted((k for k in p if k.startswith("simulate/")), key=lambda k: int(k.split("/")[1])):
        r = p[key]
        c = r["cold"]
        lines.append(
            f"| {key.split('/')[1]} | {r['cached']['whole_s']:.2f} | {r['cached']['integration_s']:.2f} | "
            f"{r['vm_whole_s']:.2f} | {c['whole_s']:.2f} ({c['ran_on']}) | {c['library_ready_after_s']:.0f} | "
            f"{c['next_run_whole_s']:.2f}{' (from cache)' if c['next_run_from_cache'] else ''} | "
            f"{r['eager_compiled_cold_s']:.1f} |"
        )
    lines += ["", f"Import: {p['import']['command']}.", ""]
    return lines
