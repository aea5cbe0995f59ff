"""## Compile time (``--compile``, a run of its own): the generated C's parts and flags compiled one by
one, the library as the cache builds it, and what the Jacobian's flags cost at run time."""

from __future__ import annotations

import os
import statistics
import subprocess
import time
from pathlib import Path
from typing import Any

import casadi as ca
from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.codegen import find_compiler

from .common import arm, machine, put_case

COMPILE_SEGMENTS = (20, 40, 80)
COMPILE_SEGMENTS_QUICK = (4,)


def _dynamics(n: int) -> ca.Function:
    """The default simulator's equations at ``n`` segments, as the compiled backend generates them."""
    from octo_casadi.codegen import dynamics_function
    from octo_casadi.integration.ordering import reorder

    sim = oc.Simulator(arm("nonlinear", n), oc.TravellingWave(), oc.SolverOptions(duration=0.01))
    return dynamics_function(reorder(sim.formulation.dae, sim.state_order), f"octo_arm_dae_{n}")


def _cc(source: str, flags: tuple[str, ...], scratch: Path, timeout: float) -> float:
    """Seconds to compile one C unit (inf past ``timeout``)."""
    src = scratch / "unit.c"
    src.write_text(source)
    start = time.perf_counter()
    try:
        subprocess.run(
            [find_compiler(), "-c", "-fPIC", *flags, str(src), "-o", str(scratch / "unit.o")],
            check=True,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        return float("inf")
    return time.perf_counter() - start


def compile_costs(path: Path | None, quick: bool, timeout: float = 900.0, repeats: int = 5) -> dict[str, Any]:
    """``--compile``: the generated C's parts and flags, compiled one by one, then as the cache builds it."""
    import tempfile

    from octo_casadi import codegen

    out: dict[str, Any] = {"machine": machine(), "quick": quick, "timeout_s": timeout}
    segments = COMPILE_SEGMENTS_QUICK if quick else COMPILE_SEGMENTS
    with tempfile.TemporaryDirectory(prefix="octo-compile-") as tmp:
        scratch = Path(tmp)
        for n in tqdm(segments, desc="compile time", unit="resolution"):
            fn = _dynamics(n)
            start = time.perf_counter()
            jac = fn.jacobian()
            row: dict[str, Any] = {"jacobian_symbolic_s": time.perf_counter() - start}
            for part, f in (("equations", fn), ("jacobian", jac)):
                start = time.perf_counter()
                src = codegen.generate_source([f], f.name())
                row[part] = {
                    "instructions": f.n_instructions(),
                    "source_MB": len(src) / 1e6,
                    "generate_s": time.perf_counter() - start,
                    **{flag: _cc(src, (flag,), scratch, timeout) for flag in ("-O0", "-O1")},
                }
            row["before_s"] = (
                row["equations"]["generate_s"]
                + row["jacobian"]["generate_s"]
                + row["equations"]["-O1"]
                + row["jacobian"]["-O1"]
                + row["jacobian_symbolic_s"]
            )
            start = time.perf_counter()
            codegen.compile_function(fn, directory=scratch / f"cache-{n}", progress=False)
            row["after_s"] = time.perf_counter() - start
            out[str(n)] = row
            put_case(path, "compile", out)
        # what the Jacobian's flags cost at run time: the standard reach on each library, runs interleaved
        out["run_time"] = flag_run_cost(segments[0], scratch, quick, repeats)
        put_case(path, "compile", out)
    return out


def flag_run_cost(n: int, scratch: Path, quick: bool, repeats: int) -> dict[str, Any]:
    """The standard reach at ``n`` segments on libraries whose Jacobian is compiled -O0 (ours) and -O1:
    median wall time and CPU time inside the residual and Jacobian calls (IDAS's statistics)."""
    from octo_casadi.codegen import compiling  # the module whose JACOBIAN_FLAGS a build reads

    sims = {}
    os.environ["OCTO_CASADI_CACHE"] = str(scratch / f"run-{n}")
    for label, flags in (("jacobian -O0 (ours)", ("-O0",)), ("jacobian -O1", ("-O1",))):
        compiling.JACOBIAN_FLAGS = flags
        try:
            opts = oc.SolverOptions(backend="compiled", duration=0.6 if quick else 1.5)
            sims[label] = oc.Simulator(arm("nonlinear", n), oc.TravellingWave(), opts)
        finally:
            compiling.JACOBIAN_FLAGS = ("-O0",)
    stats: dict[str, list[dict[str, Any]]] = {label: [] for label in sims}
    for _ in range(repeats):
        for label, sim in sims.items():
            stats[label].append(sim.run().stats)
    runs = {
        label: {
            "wall_time_s": statistics.median(r["wall_time"] for r in rs),
            "jacobian_cpu_s": statistics.median(r.get("jacobian_cpu_time", float("nan")) for r in rs),
            "residual_cpu_s": statistics.median(r.get("residual_cpu_time", float("nan")) for r in rs),
            "jacobian_evaluations": rs[0]["jacobian_evaluations"],
            "rhs_evaluations": rs[0]["rhs_evaluations"],
        }
        for label, rs in stats.items()
    }
    return {"segments": n, "repeats": repeats, "runs": runs}


def compile_section(data: dict[str, Any]) -> list[str]:
    """The table of ``--compile``, if it was run."""
    c = data["cases"].get("compile")
    if not c:
        return []

    def s(x: float) -> str:
        return f"> {c['timeout_s']:.0f}" if x == float("inf") else f"{x:.1f}"

    lines = [
        "## Compile time",
        "",
        f"Measured by `python scripts/benchmark.py --compile{' --quick' if c['quick'] else ''}` "
        f"({c['machine']['date']}). Each part of the generated C compiled alone, one after the other (seconds); "
        "before: the whole C as one unit at -O1 (the sum of its parts, as it was built); after: the library as "
        "the cache now builds it (equations at -O1 and Jacobian at -O0, two units compiled in parallel).",
        "",
        "| segments | equations: ops, C | -O0 | -O1 | Jacobian: ops, C | -O0 | -O1 | before [s] | after [s] |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for key in sorted((k for k in c if k.isdigit()), key=int):
        r = c[key]
        e, j = r["equations"], r["jacobian"]
        lines.append(
            f"| {key} | {e['instructions'] / 1e3:.0f}k, {e['source_MB']:.2f} MB | {s(e['-O0'])} | {s(e['-O1'])} | "
            f"{j['instructions'] / 1e3:.0f}k, {j['source_MB']:.2f} MB | {s(j['-O0'])} | {s(j['-O1'])} | "
            f"{s(r['before_s'])} | {s(r['after_s'])} |"
        )
    rt = c.get("run_time")
    if rt:
        lines += ["", f"Run-time cost of the Jacobian's flags ({rt['segments']} segments, integration, median):", ""]
        lines += [
            "| library | wall [s] | CPU in Jacobian calls [s] | CPU in residual calls [s] | Jacobians | residuals |",
            "| --- | ---: | ---: | ---: | ---: | ---: |",
        ]
        for label, r in rt["runs"].items():
            lines.append(
                f"| {label} | {r['wall_time_s']:.3f} | {r.get('jacobian_cpu_s', float('nan')):.4f} | "
                f"{r.get('residual_cpu_s', float('nan')):.4f} | {r['jacobian_evaluations']} | {r['rhs_evaluations']} |"
            )
        ours, opt = rt["runs"].get("jacobian -O0 (ours)"), rt["runs"].get("jacobian -O1")
        row = c.get(str(rt["segments"]))
        if ours and opt and row and "jacobian_cpu_s" in ours:
            extra = ours["jacobian_cpu_s"] - opt["jacobian_cpu_s"]
            lines += [
                "",
                f"The Jacobian at -O0 costs {ours['jacobian_cpu_s'] / opt['jacobian_cpu_s']:.2f} times the CPU time "
                f"inside Jacobian calls at -O1 ({extra:+.3f} s per run, {extra / opt['wall_time_s']:.0%} of the run's "
                f"wall time; wall times themselves scatter more than that on this machine) and compiles "
                f"{row['jacobian']['-O1'] / row['jacobian']['-O0']:.1f} times faster: it is evaluated only when "
                "IDAS refreshes its Newton matrix, the residual at every step. The equations stay at -O1 (their "
                "calls are the larger share of the run).",
            ]
    return lines
