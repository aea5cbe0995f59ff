"""Measure what the modelling choices of docs/model.md buy, and write docs/modelling_choices.json.

For the standard reach (nonlinear muscles, 20 segments, ac_a 0.625, ac_t 1 s, 1.5 s):

1. passive viscosity of the Hill muscle (0 = Y05 Eq. 10 exactly, 9 N s/m^2 = our default)
   crossed with drag shared per compartment (our default) or per corner: agreement of
   IDAS and CVODES, integrator steps, the tip compartment's width oscillation;
2. the Baumgarte rate omega (50 and 500 1/s, our default): area drift and steps;
3. convergence of the default model under tolerance refinement against rtol 1e-10.

Usage: python scripts/modelling_choices.py [--out docs/modelling_choices.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from octo_casadi import ArmParameters, SolverOptions, simulate
from octo_casadi.cli import run_guarded
from octo_casadi.integration.interrupt import kept_on_interrupt
from octo_casadi.trajectory import atomic_write, check_output_file

ROOT = Path(__file__).resolve().parents[1]


def _max_distance(a, b, length: float) -> float:
    return float(np.max(np.linalg.norm(a.points - b.points, axis=-1)) / length)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "modelling_choices.json", help="output JSON")
    args = parser.parse_args()
    check_output_file(args.out, "--out")
    base = ArmParameters()
    L = base.geometry.length
    results: dict = {"passive_damping_and_drag_sharing": [], "baumgarte_omega": [], "convergence": []}
    jobs = []
    nl = base.muscle.nonlinear
    for damping in (0.0, 9.0):
        for sharing in ("compartment", "corner"):
            p = base.replace(
                muscle=base.muscle.replace(nonlinear=nl.replace(passive_damping=damping)),
                drag=base.drag.replace(sharing=sharing),
            )
            jobs.append(("passive_damping_and_drag_sharing", {"passive_damping": damping, "sharing": sharing}, p))
    for omega in (50.0, 500.0):
        gains = base.constraint.replace(velocity_gain=2 * omega, position_gain=omega**2)
        jobs.append(("baumgarte_omega", {"omega": omega}, base.replace(constraint=gains)))
    with kept_on_interrupt(args.out, results, "choices' results"):
        for kind, value, params in tqdm(jobs, desc="choices"):
            runs = {s: simulate(params, options=SolverOptions(solver=s)) for s in ("idas", "cvodes")}
            width = np.linalg.norm(runs["idas"].dorsal[:, -1] - runs["idas"].ventral[:, -1], axis=-1)
            results[kind].append(
                {
                    **value,
                    "idas_cvodes_max_distance_over_L": _max_distance(runs["idas"], runs["cvodes"], L),
                    "idas_steps": runs["idas"].stats["steps"],
                    "cvodes_steps": runs["cvodes"].stats["steps"],
                    "idas_wall_time_s": runs["idas"].stats["wall_time"],
                    "tip_width_std_over_relaxed": float(np.std(width[10:]) / width[0]),
                    "max_area_drift": runs["idas"].area_drift(),
                }
            )
        tolerances = [(1e-4, 1e-6), (1e-5, 1e-7), (1e-6, 1e-8), (1e-7, 1e-9), (1e-8, 1e-10)]
        ref = simulate(base, options=SolverOptions(rtol=1e-10, atol=1e-12))
        for rtol, atol in tqdm(tolerances, desc="convergence"):
            run = simulate(base, options=SolverOptions(rtol=rtol, atol=atol))
            results["convergence"].append(
                {
                    "rtol": rtol,
                    "atol": atol,
                    "max_distance_to_reference_over_L": _max_distance(run, ref, L),
                    "max_area_drift": run.area_drift(),
                    "steps": run.stats["steps"],
                    "wall_time_s": run.stats["wall_time"],
                }
            )
        results["reference"] = {"rtol": 1e-10, "atol": 1e-12, "steps": ref.stats["steps"]}

    def write(tmp: str) -> None:
        with open(tmp, "w") as fh:
            json.dump(results, fh, indent=2)

    atomic_write(args.out, write)
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    sys.exit(run_guarded("modelling_choices", main))
