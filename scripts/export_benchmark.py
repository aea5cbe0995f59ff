"""Does the exported, compiled C right-hand side speed up the forward simulation? (docs/export.md)

Runs the standard reach (20 segments, 1.5 s, IDAS at rtol 1e-6 / atol 1e-8 by default) with
the same integrator options on:

* ``vm``: the live SX model in CasADi's virtual machine (``octo_casadi.simulate``'s default);
* ``export .casadi``: :func:`octo_casadi.load_exported` on the ``.casadi`` files (also the VM);
* ``export C -O1`` / ``-O2``: the generated C (right-hand side and Jacobian), compiled by the
  loader and loaded with ``casadi.external``;
* ``casadi jit``: the integrator's own ``jit`` option,
  ``{'jit': True, 'compiler': 'shell', 'jit_options': {'flags': ['-O1']}}``.

Compile times are measured into a fresh, temporary ``$OCTO_CASADI_CACHE`` (so they are real
compiles), followed by the time to load the same library again from the cache. Wall times are
medians of ``--repeats`` runs of the integration alone. Single process; prints a Markdown table
(and writes JSON with ``--json``)::

    python scripts/export_benchmark.py [--segments 20] [--repeats 5] [--solver idas|cvodes] [--json FILE]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import casadi as ca
import numpy as np
from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.cli import positive_int, run_guarded
from octo_casadi.codegen import find_compiler
from octo_casadi.export import load_exported
from octo_casadi.integration.interrupt import kept_on_interrupt
from octo_casadi.trajectory import atomic_write, check_output_file

JIT = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O1"]}}


def _median_run(run, repeats: int) -> tuple[float, object]:
    walls, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = run()
        walls.append(time.perf_counter() - start)
    return statistics.median(walls), result


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.linalg.norm(a - b, axis=-1)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, default=20)
    ap.add_argument("--repeats", type=positive_int, default=5)
    ap.add_argument("--solver", choices=("idas", "cvodes"), default="idas")
    ap.add_argument("--json", metavar="FILE", help="also write the numbers here")
    args = ap.parse_args(argv)
    if args.json:
        check_output_file(args.json, "--json")
    if find_compiler() is None:
        print("export_benchmark: no C compiler found", file=sys.stderr)
        return 1

    params = oc.ArmParameters().replace(geometry=oc.GeometryParameters(n_segments=args.segments))
    options = oc.SolverOptions(solver=args.solver)
    wave = oc.TravellingWave()
    length = params.geometry.length
    rows = []
    bar = tqdm(total=5, desc="variants", unit="variant")

    def add(row: dict) -> None:
        rows.append(row)
        bar.update()

    kept = kept_on_interrupt(Path(args.json), rows, "variants' rows") if args.json else contextlib.nullcontext()
    with kept, tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        os.environ["OCTO_CASADI_CACHE"] = str(tmp / "cache")

        start = time.perf_counter()
        sim = oc.Simulator(params, wave, options)
        build = time.perf_counter() - start
        wall, ref = _median_run(sim.run, args.repeats)
        add(
            {"variant": "vm (live SX model)", "build": build, "compile": 0.0, "reload": None, "wall": wall,
             "steps": ref.stats["steps"], "distance": 0.0}
        )  # fmt: skip

        start = time.perf_counter()
        result = oc.export_model(params, wave, tmp / "export", options=options)
        export_time = time.perf_counter() - start

        start = time.perf_counter()
        loaded = load_exported(result.directory, backend="casadi")
        build = time.perf_counter() - start
        wall, traj = _median_run(loaded.run, args.repeats)
        add(
            {"variant": "export .casadi (VM)", "build": build, "compile": 0.0, "reload": None, "wall": wall,
             "steps": traj.stats["steps"], "distance": _distance(traj.points, ref.points) / length}
        )  # fmt: skip

        for flags in (("-O1",), ("-O2",)):
            start = time.perf_counter()
            loaded = load_exported(result.directory, backend="c", flags=flags)
            build = time.perf_counter() - start
            compile_time = loaded.compile_time
            start = time.perf_counter()
            again = load_exported(result.directory, backend="c", flags=flags)
            reload = time.perf_counter() - start
            assert again.compile_time == 0.0
            wall, traj = _median_run(loaded.run, args.repeats)
            add(
                {"variant": f"export C {' '.join(flags)}", "build": build, "compile": compile_time,
                 "reload": reload, "wall": wall, "steps": traj.stats["steps"],
                 "distance": _distance(traj.points, ref.points) / length}
            )  # fmt: skip

        # CasADi's own jit: the integrator compiles what it needs when it is built (in a scratch cwd)
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            start = time.perf_counter()
            integ = ca.integrator(
                "arm", args.solver, sim.formulation.dae, 0.0, sim.grid[1:], {**sim.integrator_options, **JIT}
            )
            build = time.perf_counter() - start
            start = time.perf_counter()
            second = ca.integrator(
                "arm", args.solver, sim.formulation.dae, 0.0, sim.grid[1:], {**sim.integrator_options, **JIT}
            )
            del second
            rebuild = time.perf_counter() - start
        finally:
            os.chdir(cwd)
        x0 = sim.initial_state()
        call = {"x0": x0, "p": wave.parameter_values(), "u": np.zeros((0, len(sim.grid) - 1))}
        if args.solver == "idas":
            call["z0"] = np.asarray(sim.formulation.pressure(0.0, x0, wave.parameter_values(), np.zeros((0, 1))))
        wall, out = _median_run(partial(integ, **call), args.repeats)
        X = np.hstack([x0[:, None], np.asarray(out["xf"])])[:, sim.output_index]
        q = X[: 4 * args.segments].T
        px, py = sim.model.points(q)
        add(
            {"variant": "casadi jit (-O1)", "build": build, "compile": build, "reload": rebuild, "wall": wall,
             "steps": int(integ.stats()["nsteps"]),
             "distance": _distance(np.stack([px, py], axis=-1), ref.points) / length}
        )  # fmt: skip
        del integ, loaded, again  # release the compiled code before its scratch directory goes
    bar.close()

    base = rows[0]["wall"]
    machine = (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"CasADi {ca.__version__}, compiler {find_compiler()}"
    )
    print(
        f"Standard reach, {args.segments} segments, {args.solver.upper()} rtol {options.rtol:g} atol {options.atol:g}, "
        f"{options.duration:g} s simulated; wall = median of {args.repeats} integrations; export took "
        f"{export_time:.2f} s. {machine}.\n"
    )
    header = ("variant", "build [s]", "of which compile [s]", "build again [s]", "wall [s]", "speed-up", "steps")
    print("| " + " | ".join(header) + " | max distance / L |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        reload = "-" if r["reload"] is None else f"{r['reload']:.2f}"
        print(
            f"| {r['variant']} | {r['build']:.2f} | {r['compile']:.2f} | {reload} | {r['wall']:.3f} | "
            f"{base / r['wall']:.2f}x | {r['steps']} | {r['distance']:.1e} |"
        )
    if args.json:
        data = {"segments": args.segments, "solver": args.solver, "machine": machine, "rows": rows}
        text = json.dumps(data, indent=1)
        atomic_write(args.json, lambda tmp: Path(tmp).write_text(text))
    return 0


if __name__ == "__main__":
    sys.exit(run_guarded("export_benchmark", main))
