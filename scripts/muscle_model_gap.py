"""How far apart the two muscle models' standard reaches are, and what closes the gap; writes
docs/reproduction/muscle_model_gap.json.

Largest centre-line distance between the nonlinear and the linear standard reach (20 segments, 1.5 s,
rtol 1e-6; --quick: 10 segments, 1.0 s) [L], with (a) both defaults, (b) the nonlinear muscle without its
parallel viscosity (Y05 Eq. 10 exactly), (c) the linear stiffness per l0 (``stiffness_length = 'optimal'``),
(d) both changes. Docs/reproduction.md section 3 quotes it.
"""

from __future__ import annotations

import sys

import _repro
import numpy as np
from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.cli import run_guarded


def main(argv=None) -> dict:
    args = _repro.parser(__doc__.splitlines()[0]).parse_args(argv)
    n, duration = (10, 1.0) if args.quick else (20, 1.5)
    opts = oc.SolverOptions(duration=duration)
    nl = _repro.arm(n)
    li = _repro.arm(n, model="linear")
    undamped = nl.replace(muscle=nl.muscle.replace(nonlinear=nl.muscle.nonlinear.replace(passive_damping=0.0)))
    optimal = li.replace(muscle=li.muscle.replace(linear=li.muscle.linear.replace(stiffness_length="optimal")))
    runs = {}
    jobs = {"nonlinear": nl, "nonlinear_undamped": undamped, "linear": li, "linear_optimal": optimal}
    for name, params in tqdm(jobs.items(), disable=args.no_progress, desc="muscle-model gap"):
        runs[name] = oc.simulate(params, oc.TravellingWave(), opts)
    L = nl.geometry.length

    def gap(a: str, b: str) -> float:
        return float(np.max(np.linalg.norm(runs[a].centreline - runs[b].centreline, axis=-1)) / L)

    data = {
        "n_segments": n,
        "duration": duration,
        "max_centreline_distance_over_L": {
            "defaults": gap("nonlinear", "linear"),
            "nonlinear_undamped": gap("nonlinear_undamped", "linear"),
            "linear_stiffness_per_l0": gap("nonlinear", "linear_optimal"),
            "both": gap("nonlinear_undamped", "linear_optimal"),
        },
        "status": {k: r.status for k, r in runs.items()},
    }
    path = _repro.write_json(args.json_dir, "muscle_model_gap", data, args.quick)
    print(data["max_centreline_distance_over_L"], f"\nwrote {path}")
    return data


if __name__ == "__main__":
    sys.exit(run_guarded("muscle_model_gap", lambda: main(sys.argv[1:])))
