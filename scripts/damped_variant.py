"""What the opt-in shear viscosity changes for the free-form problem of the 4-segment arm.

Measured without optimisation (docs/optimal_control.md, "A certified optimum of the damped variant"):

* ``modes``: the least damped modes (``lightly_damped_modes``) of the 4-segment arm for each shear
  viscosity, on a plain simulation of the wave ac_a = 0.06, ac_t = 0.5 s, at t = 0 and t = 0.6 s;
  and the IDAS steps of the least wave's plain simulation;
* ``mesh``: the controls fixed at the least wave on the control grid (brentq on plain simulations),
  the collocation equations (Radau IIA, degree 3) solved for each mesh M, and the mesh states and
  straightness compared with the plain simulation at rtol 1e-8 (the certification's ``verify_field``).

    python scripts/damped_variant.py modes --alpha 0,9,45,90
    python scripts/damped_variant.py mesh --alpha 9 --meshes 3,6,8,12,16,24
    python scripts/damped_variant.py mesh --alpha 9 --meshes 2,4,8,16 --target-time 0.2 --hold 0.05 --intervals 2
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import octo_casadi as oc
from octo_casadi.analysis.modes import lightly_damped_modes
from octo_casadi.cli import run_guarded
from octo_casadi.files import atomic_write
from octo_casadi.optimal_control import ControlGrid, Task
from octo_casadi.optimal_control.collocation import CollocationTranscription
from octo_casadi.optimal_control.verification import verify_field, wave_reference


def arm(alpha: float, n: int = 4) -> oc.ArmParameters:
    p = oc.ArmParameters()
    return p.replace(geometry=p.geometry.replace(n_segments=n), muscle=p.muscle.replace(shear_viscosity=alpha))


def modes(alphas: list[float]) -> dict:
    out = {}
    for alpha in alphas:
        opts = oc.SolverOptions(duration=0.6, output_step=0.01, rtol=1e-8, atol=1e-10, backend="vm")
        traj = oc.simulate(arm(alpha), oc.TravellingWave(oc.WaveParameters(ac_a=0.06, ac_t=0.5)), opts)
        rows = {}
        for index, where in ((0, "t=0"), (-1, "t=0.6")):
            for level in (0.0, 0.03):
                found = lightly_damped_modes(traj, level, index=index, min_frequency=2 * np.pi, count=4)
                rows[f"{where}, a={level:g}"] = [(round(m.frequency_Hz, 1), round(m.damping_ratio, 4)) for m in found]
                print(alpha, where, level, rows[f"{where}, a={level:g}"], flush=True)
        opts = oc.SolverOptions(duration=0.625, output_step=0.125 / 3, rtol=1e-8, atol=1e-10, backend="vm")
        wave = oc.simulate(arm(alpha), oc.TravellingWave(oc.WaveParameters(ac_a=0.0545, ac_t=0.5)), opts)
        out[alpha] = {"modes": rows, "idas_steps_least_wave": wave.stats.get("steps")}
        print(alpha, "IDAS steps", out[alpha]["idas_steps_least_wave"], flush=True)
    return out


def mesh(alpha: float, meshes: list[int], task: Task, intervals: int) -> dict:
    out: dict = {}
    field = None
    for M in meshes:
        tr = CollocationTranscription(task, arm(alpha), grid=ControlGrid(intervals), mesh=M)
        model = tr.model(0.0)
        if field is None:
            ref = wave_reference(task, model, tr.t_grid, tr.h)
            field = ref["field"]
            out["wave"] = {"ac_a": ref["ac_a"], "effort": ref["effort"]}
            print("least wave", out["wave"], flush=True)
        t0 = time.perf_counter()
        w = tr.initial_guess(field)
        solved, status = tr.march(w)
        if status != "Solve_Succeeded":
            solved, status = tr.project(w)
            status = f"whole system: {status} (the march failed)"
        check, _ = verify_field(
            task, model, tr.t_grid, field, step=tr.h, mesh_times=tr.mesh_times, mesh_states=tr.mesh_states(solved)
        )
        out[M] = {
            "h_ms": 1e3 * tr.h,
            "variables": int(len(solved)),
            "collocation_equations": status,
            "states_off_L": check.get("state_difference"),
            "S_off": check.get("straightness_difference"),
            "wall_time": time.perf_counter() - t0,
        }
        print(M, out[M], flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("modes", "mesh"))
    ap.add_argument("--alpha", default="9", help="shear viscosities [N s/m^2], comma list")
    ap.add_argument("--meshes", default="3,6,8,12,16,24")
    ap.add_argument("--target-time", type=float, default=0.5)
    ap.add_argument("--hold", type=float, default=0.125)
    ap.add_argument("--intervals", type=int, default=4)
    ap.add_argument("--json", help="write the numbers here")
    args = ap.parse_args()
    alphas = [float(a) for a in args.alpha.split(",")]
    if args.what == "modes":
        result = modes(alphas)
    else:
        task = Task("hold", args.target_time, hold=args.hold)
        result = {a: mesh(a, [int(m) for m in args.meshes.split(",")], task, args.intervals) for a in alphas}
    if args.json:
        body = json.dumps(result, indent=1, default=str)
        atomic_write(args.json, lambda tmp: open(tmp, "w").write(body))


if __name__ == "__main__":
    raise SystemExit(run_guarded("damped_variant", main))
