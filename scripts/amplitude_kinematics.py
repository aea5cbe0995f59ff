"""Part II's claim, measured: are the reach kinematics the same for every amplitude above a minimal one?

For three travelling times ac_t (= T*), simulate the paper's arm at multiples of a*(T*) (the
minimal amplitude that extends it by T*, docs/optimal_control.md) up to ac_a = 1. For each run,
record the extension time and the bend point's peak velocity and its time (octo_casadi.analysis).

    python scripts/amplitude_kinematics.py [--segments N] [--out FILE.json]

a* here is the committed 20-segment curve's value (IPOPT, docs/optimal_control/amplitude_curve_20.csv),
so use the paper's arm (20 segments) unless you give --a-star values.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import octo_casadi as oc
from octo_casadi.analysis import reach_metrics
from octo_casadi.cli import run_guarded
from octo_casadi.trajectory import atomic_write, json_clean

A_STAR_20 = {0.6: 0.1489, 0.8: 0.0792, 1.0: 0.0493}
"""a*(T*) of the 20-segment curve, ac_t = T* (docs/optimal_control.md)."""
MULTIPLES = (1.0, 1.5, 2.0, 3.0, 5.0, 8.0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--segments", type=int, default=20)
    p.add_argument("--out", type=Path, default=Path("docs/optimal_control/amplitude_kinematics.json"))
    args = p.parse_args()
    arm = oc.ArmParameters()
    arm = arm.replace(geometry=arm.geometry.replace(n_segments=args.segments))
    rows = []
    start = time.perf_counter()
    for T, a_star in A_STAR_20.items():
        amps = sorted({min(1.0, m * a_star) for m in MULTIPLES} | {1.0})
        for ac_a in amps:
            traj = oc.simulate(arm, oc.TravellingWave(ac_a=ac_a, ac_t=T), oc.SolverOptions(duration=max(1.5, 2 * T)))
            m = reach_metrics(traj)
            row = {
                "ac_t": T,
                "ac_a": ac_a,
                "ac_a_over_a_star": ac_a / a_star,
                "extension_time": m["extension_time"],
                "bend_peak_velocity": m["bend_peak_velocity"],
                "bend_peak_velocity_time": m["bend_peak_velocity_time"],
            }
            rows.append(row)
            print(json.dumps(json_clean(row)), flush=True)
    data = {"segments": args.segments, "a_star": A_STAR_20, "rows": rows, "wall_time": time.perf_counter() - start}
    body = json.dumps(json_clean(data), indent=1)
    atomic_write(args.out, lambda tmp: open(tmp, "w").write(body))


if __name__ == "__main__":
    raise SystemExit(run_guarded("amplitude_kinematics", main))
