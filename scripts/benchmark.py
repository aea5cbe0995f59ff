"""Benchmark the simulators against the paper's method, and find out where the time goes.

One run on one machine measures, for the standard reach (nonlinear muscles, 20 segments,
ac_a 0.625, ac_t 1.0 s, 1.5 s simulated, rtol 1e-6):

* the baseline: the independent NumPy model (``octo_casadi.baseline``) integrated by
  ``scipy.integrate.solve_ivp(method="RK23")``, the Bogacki-Shampine pair of the paper's
  Matlab ode23;
* our IDAS and CVODES paths, each with CasADi's SX virtual machine and with compiled C;
* the same for the linear muscle model;
* the default simulator at 10, 20, 40 and 80 segments (cost against resolution);
* the linear solver and the integrator's state order (``octo_casadi.integration.ordering``) against
  resolution;
* what each numerical choice buys: velocity tolerance, F_v smoothing, BDF order, linear
  solver, state order, code generation; and where in the reach the steps go;
* the opt-in shear viscosity (a model change): its cost at every resolution, timed side by
  side with the faithful model, how far it moves the arm, the paper's reach measures with and
  without it, and its own RK23 baseline and matched-accuracy run.

Every run reports its wall time (median of several), steps, right-hand-side and Jacobian
evaluations and its accuracy (largest distance of any mass from a tight-tolerance reference,
over all output times, as a fraction of the arm length). Speed-ups are ratios against the
baseline measured in the same run. Results go to ``docs/benchmark.json`` and the tables of
``docs/performance.md``; partial results are saved after each case, so an interrupted run
keeps what it measured.

    python scripts/benchmark.py            # the full benchmark (about 20 minutes)
    python scripts/benchmark.py --quick    # a CI-sized run of the same (under two minutes)
    python scripts/benchmark.py --render docs/benchmark.json   # only rewrite docs/performance.md
    python scripts/benchmark.py --instructions   # add instruction counts (valgrind), about 15 minutes
    python scripts/benchmark.py --baseline-segments   # add RK23 against resolution, about 40 minutes

This is the command; the benchmark itself is the package ``scripts/performance/``, one module per
section of docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from performance.common import ROOT, SEPARATE_CASES, shown_path
from performance.compile_time import compile_costs
from performance.hand_written import kept_section
from performance.instructions import instructions
from performance.markdown import markdown
from performance.paper_method import baseline_segments
from performance.process import process_costs
from performance.runner import run

import octo_casadi as oc
from octo_casadi.cli import positive_int, run_guarded
from octo_casadi.trajectory import atomic_write, check_output_file


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI-sized run (small arm, short reach)")
    parser.add_argument("--repeats", type=positive_int, default=5, help="runs per measurement (median reported)")
    parser.add_argument("--baseline-repeats", type=positive_int, default=1, help="runs of the (slow) RK23 baseline")
    parser.add_argument(
        "--out", type=Path, default=None, help="JSON output (default docs/benchmark.json; none with --quick)"
    )
    parser.add_argument("--markdown", type=Path, default=None, help="tables (default docs/performance.md)")
    parser.add_argument(
        "--render", type=Path, default=None, metavar="JSON", help="only rewrite the tables from a saved JSON"
    )
    parser.add_argument(
        "--baseline-segments",
        action="store_true",
        help="time the RK23 baseline and the default simulator at 10-80 segments into the JSON and re-render "
        "(about 40 minutes)",
    )
    parser.add_argument(
        "--instructions",
        action="store_true",
        help="count instructions with valgrind (state order, linear solver) into the JSON and re-render",
    )
    parser.add_argument(
        "--process",
        action="store_true",
        help="time whole processes (import, cached and cold simulate, a sweep, optimize, an amplitude curve) "
        "into the JSON and re-render (about 15 minutes; with --quick a small arm, no optimize)",
    )
    parser.add_argument(
        "--compile",
        action="store_true",
        help="time compiling the generated C by part and flags at 20, 40, 80 segments into the JSON and re-render",
    )
    args = parser.parse_args()
    for option, path in (("--out", args.out), ("--markdown", args.markdown)):
        if path is not None:
            check_output_file(path, option)
    if (args.process or args.compile) and args.quick and args.out is None:
        if args.process:
            print(json.dumps(process_costs(None, quick=True), indent=1, default=float))
        if args.compile:
            print(json.dumps(compile_costs(None, quick=True, repeats=2), indent=1, default=float))
        return
    if args.process or args.compile:
        path = args.out or ROOT / "docs" / "benchmark.json"
        if args.compile:
            compile_costs(path, args.quick)
        if args.process:
            process_costs(path, args.quick)
        args.render = path
    if args.instructions or args.baseline_segments:
        path = args.out or ROOT / "docs" / "benchmark.json"
        if args.baseline_segments:
            baseline_segments(path, args.repeats)
        if args.instructions:
            instructions(path)
        args.render = path
    if args.render is not None:
        try:
            saved = json.loads(args.render.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise oc.ParameterError(f"--render = '{args.render}' is not a benchmark JSON: {exc}") from None
        out = args.markdown or ROOT / "docs" / "performance.md"
        text = markdown(saved, f"`{shown_path(args.render)}`") + kept_section(out)
        atomic_write(out, lambda tmp: Path(tmp).write_text(text))
        print(f"wrote {out}")
        return
    if args.out is None and not args.quick:
        args.out = ROOT / "docs" / "benchmark.json"
    if args.markdown is None and not args.quick:
        args.markdown = ROOT / "docs" / "performance.md"
    # --instructions and --baseline-segments are separate, slow measurements: a new run keeps them
    kept = {}
    if args.out is not None and args.out.is_file():
        saved_cases = json.loads(args.out.read_text()).get("cases", {})
        kept = {k: saved_cases[k] for k in SEPARATE_CASES if k in saved_cases}
    data = run(args, kept)  # every write carries them, so an interrupted run loses none of them
    text = markdown(
        data, f"`{shown_path(args.out)}`" if args.out is not None else "its own measurements (no JSON saved)"
    )
    if args.markdown is not None:
        document = text + kept_section(args.markdown)
        atomic_write(args.markdown, lambda tmp: Path(tmp).write_text(document))
    print(text)


if __name__ == "__main__":
    sys.exit(run_guarded("benchmark", main))
