"""Where the free-form hold problems of the coarse arm fold its thin tip compartment, measured on plain simulations.

No optimisation; every run is the certification's plain simulation (``verify_field``, rtol 1e-8,
the states checked every 1 ms for a compartment folded inside out):

* ``waves``: the travelling wave ac_a (ac_t = T*) sampled on the control grid, for segment counts
  and tip widths: the hold window's smallest S, and how long a compartment is folded;
* ``scan``: the documented 4-segment problem (T* = 0.5 s, H = 0.125 s, K = 4) at the least wave,
  with one control changed, the distal segment's activation in the first interval: S at the hold
  mesh points and the fold, over a range and a fine window (the spike the shooting Hessian saw).

    python scripts/tip_fold.py waves --json docs/optimal_control/tip_fold_waves.json
    python scripts/tip_fold.py scan --json docs/optimal_control/tip_fold_scan.json
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.cli import run_guarded
from octo_casadi.files import atomic_write
from octo_casadi.optimal_control import ControlGrid, Task
from octo_casadi.optimal_control.verification import verify_field, wave_field_on

DOCUMENTED = Task("hold", 0.5, hold=0.125)
"""The documented 4-segment problem (docs/optimal_control.md), on ControlGrid(4) with M = 3."""
LEAST_WAVE = 0.054071
"""Its least wave on that grid with the 1 mm tip (wave_reference; docs/optimal_control.md)."""


def arm(n: int, tip: float) -> oc.ArmParameters:
    p = oc.ArmParameters()
    return p.replace(geometry=p.geometry.replace(n_segments=n, tip_width=tip))


def judged(task: Task, params: oc.ArmParameters, grid: ControlGrid, a: np.ndarray, step: float) -> dict:
    check, _ = verify_field(task, oc.build_arm_model(params), grid.times(task), a, step=step)
    keys = ("hold_min_straightness", "physically_possible", "impossible_state", "folded_time")
    return {k: check.get(k) for k in keys}


def waves() -> list[dict]:
    cases = [(Task("hold", 0.2, hold=0.05, report_extra=0.0), 2, 4, 0.378)]
    cases += [(DOCUMENTED, 4, n, ac) for n in (4, 6, 8) for ac in (LEAST_WAVE, 0.08)]
    rows = []
    for task, K, n, ac_a in tqdm(cases, desc="waves"):
        grid = ControlGrid(K)
        for tip in (0.001, 0.003, 0.006):
            a = wave_field_on(oc.WaveParameters(ac_a=ac_a, ac_t=task.target_time), grid.times(task), n)
            row = {"segments": n, "target_time": task.target_time, "hold": task.hold, "intervals": K}
            row |= {"tip_width": tip, "ac_a": ac_a} | judged(task, arm(n, tip), grid, a, task.hold / 3)
            tqdm.write(json.dumps(row))
            rows.append(row)
    return rows


def scan() -> list[dict]:
    grid = ControlGrid(4)
    base = wave_field_on(oc.WaveParameters(ac_a=LEAST_WAVE, ac_t=0.5), grid.times(DOCUMENTED), 4)
    values = np.concatenate([np.linspace(0.0, 0.02, 21), np.linspace(0.004986, 0.004992, 13), [0.03, 0.04]])
    rows = []
    for v in tqdm(np.unique(values), desc="scan"):
        a = base.copy()
        a[0, 3] = v
        row = {"distal_first_activation": float(v)} | judged(DOCUMENTED, arm(4, 0.001), grid, a, 0.125 / 3)
        tqdm.write(json.dumps(row))
        rows.append(row)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("waves", "scan"))
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    rows = waves() if args.what == "waves" else scan()
    if args.json:
        body = json.dumps(rows, indent=1)
        atomic_write(args.json, lambda tmp: open(tmp, "w").write(body))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    raise SystemExit(run_guarded("tip_fold", main))
