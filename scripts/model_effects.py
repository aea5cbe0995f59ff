"""What the model's stated choices do to the standard reach; writes docs/reproduction/model_effects.json.

The paper's arm (20 segments, nonlinear muscles, 1.5 s) unless stated:

1. passive recoil: the unactivated arm (ac_a = 0) from the initial posture, both muscle models and, for the
   nonlinear one, rest_shape = 'initial' (gravity and buoyancy on): tip position [L] and straightness over time;
2. rest_shape 'straight' (Y05) against 'initial': the standard reach's phase 1, peak and extension, Fig. 8C's
   time to peak over ac_t = 0.6, 0.9, 1.2 s, and a*(T* = 0.8 s) by ``minimal_amplitude``;
3. each default against the literal Eq. 10 model (no parallel viscosity, relaxed drag radius, full end
   transverse cross-sections) at rtol 1e-8: the largest distance of any mass between the runs [L], over the run
   and at 0.44 s; the literal model at rtol 1e-9 against 1e-8 for its own integration error;
4. geometry.mass_area = 'target' against the default;
5. drag.added_mass = 'lateral' against the default.

Usage: python scripts/model_effects.py [--quick] [--only recoil,rest_shape,defaults,mass_area,added_mass]
(--quick: 10 segments, 1.0 s; a* skipped; --only reruns those sections and keeps the others' numbers)
"""

from __future__ import annotations

import json
import sys
from typing import Any

import _repro
import numpy as np
from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.analysis import bend_point, straightness
from octo_casadi.cli import run_guarded
from octo_casadi.integration.interrupt import kept_on_interrupt
from octo_casadi.optimal_control import minimal_amplitude

TIMES = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.5)
SECTIONS_KEYS = {
    "recoil": "recoil",
    "rest_shape": "rest_shape",
    "defaults": "defaults_vs_literal_eq10",
    "mass_area": "mass_area_target",
    "added_mass": "added_mass_lateral",
}
SECTIONS = tuple(SECTIONS_KEYS)


def with_changes(params: oc.ArmParameters, **groups: dict[str, Any]) -> oc.ArmParameters:
    """``params`` with fields of its groups changed: with_changes(p, geometry={...}, nonlinear={...})."""
    for name, changes in groups.items():
        if name == "nonlinear":
            nl = params.muscle.nonlinear.replace(**changes)
            params = params.replace(muscle=params.muscle.replace(nonlinear=nl))
        else:
            params = params.replace(**{name: getattr(params, name).replace(**changes)})
    return params


def max_distance(a: oc.Trajectory, b: oc.Trajectory, length: float, at: float | None = None) -> float:
    """Largest distance of any mass between two runs on one grid [L], over the run or at time ``at``."""
    d = np.linalg.norm(a.points - b.points, axis=-1)
    if at is not None:
        return float(np.max(d[int(np.argmin(np.abs(a.t - at)))]) / length)
    return float(np.max(d) / length)


def recoil_summary(traj: oc.Trajectory, length: float) -> dict[str, Any]:
    tip = traj.centreline[:, -1] / length
    s = straightness(traj)
    rows = {}
    for t in TIMES:
        if t <= traj.t[-1] + 1e-9:
            k = int(np.argmin(np.abs(traj.t - t)))
            rows[f"{t:g}"] = {"tip_x": float(tip[k, 0]), "tip_y": float(tip[k, 1]), "straightness": float(s[k])}
    return {"status": traj.status, "by_time": rows, "max_straightness": float(s.max())}


def main(argv=None) -> dict:
    parser = _repro.parser(__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help="comma-separated sections: " + ", ".join(SECTIONS))
    args = parser.parse_args(argv)
    chosen = [s for s in SECTIONS if not args.only or s in args.only.split(",")]
    n, duration = (10, 1.0) if args.quick else (20, 1.5)
    base = _repro.arm(n)
    L = base.geometry.length
    opts = oc.SolverOptions(duration=duration)
    old = args.json_dir / f"model_effects{'_quick' if args.quick else ''}.json"
    kept = json.loads(old.read_text()) if args.only and old.is_file() else {}
    out: dict[str, Any] = {k: v for k, v in kept.items() if k in SECTIONS_KEYS.values()}
    out.update({"n_segments": n, "duration": duration})
    bar = tqdm(disable=args.no_progress, desc="model effects")

    def run(params, wave=None, options=opts):
        traj = oc.simulate(params, wave or oc.TravellingWave(), options)
        bar.update(1)
        return traj

    new: dict[str, Any] = {}  # the sections this run finishes; Ctrl-C keeps them beside the result
    with kept_on_interrupt(old, new, "model-effect sections"):
        # 1. passive recoil
        still = oc.TravellingWave(ac_a=0.0)
        if "recoil" in chosen:
            new["recoil"] = {
                "nonlinear": recoil_summary(run(base, still), L),
                "linear": recoil_summary(run(_repro.arm(n, model="linear"), still), L),
                "nonlinear_rest_initial": recoil_summary(
                    run(with_changes(base, geometry={"rest_shape": "initial"}), still), L
                ),
            }

        # 2. rest shape
        if "rest_shape" in chosen:
            new["rest_shape"] = {}
            for rest in ("straight", "initial"):
                p = with_changes(base, geometry={"rest_shape": rest})
                summary = _repro.reach_summary(run(p))
                fig8c = {}
                for ac_t in (0.6, 0.9, 1.2):
                    bend = bend_point(run(p, oc.TravellingWave(ac_t=ac_t)))
                    fig8c[f"{ac_t:g}"] = {"peak_velocity": bend.peak_velocity, "time_to_peak": bend.peak_velocity_time}
                entry = {"standard_reach": summary, "fig8c": fig8c}
                if not args.quick:
                    res = minimal_amplitude(0.8, p, verify=False)
                    entry["a_star_0.8"] = {"ac_a": res.ac_a, "status": res.status}
                bar.update(1)
                new["rest_shape"][rest] = entry

        # 3. defaults against the literal Eq. 10 model at tight tolerance
        if "defaults" in chosen:
            tight = opts.replace(rtol=1e-8, atol=1e-10)
            literal_changes = {
                "nonlinear": {"passive_damping": 0.0},
                "drag": {"radius": "relaxed"},
                "geometry": {"transverse_end_fraction": 1.0},
            }
            literal = with_changes(base, **literal_changes)
            ref = run(literal, options=tight)
            default = run(base, options=tight)
            finer = run(literal, options=opts.replace(rtol=1e-9, atol=1e-11))
            effects: dict[str, Any] = {
                "all_defaults": {"max": max_distance(default, ref, L), "at_0.44": max_distance(default, ref, L, 0.44)},
                "literal_rtol_1e-9_vs_1e-8": {
                    "max": max_distance(finer, ref, L),
                    "at_0.44": max_distance(finer, ref, L, 0.44),
                },
            }
            defaults = {"nonlinear": {"passive_damping": 9.0}, "drag": {"radius": "current"}, "geometry": {}}
            defaults["geometry"]["transverse_end_fraction"] = 0.5
            for group, changes in defaults.items():
                for key, value in changes.items():
                    one = run(with_changes(literal, **{group: {key: value}}), options=tight)
                    effects[f"{group}.{key} = {value}"] = {
                        "max": max_distance(one, ref, L),
                        "at_0.44": max_distance(one, ref, L, 0.44),
                    }
            new["defaults_vs_literal_eq10"] = {
                "rtol": 1e-8,
                "atol": 1e-10,
                "literal": literal_changes,
                "effects": effects,
            }

        # 4. masses of the constrained volumes
        if "mass_area" in chosen:
            std = run(base)
            target = run(with_changes(base, geometry={"mass_area": "target"}))
            new["mass_area_target"] = {
                "max_distance": max_distance(target, std, L),
                "extension_time": oc.extension_time(target),
                "extension_time_default": oc.extension_time(std),
            }
        # 5. lateral added mass
        if "added_mass" in chosen:
            std = run(base)
            added = run(with_changes(base, drag={"added_mass": "lateral"}))
            new["added_mass_lateral"] = {
                "max_distance": max_distance(added, std, L),
                "at_0.44": max_distance(added, std, L, 0.44),
                "extension_time": oc.extension_time(added),
                "extension_time_default": oc.extension_time(std),
                "summary": _repro.reach_summary(added),
                "summary_default": _repro.reach_summary(std),
            }
    out.update(new)
    bar.close()
    path = _repro.write_json(args.json_dir, "model_effects", out, args.quick)
    print(f"wrote {path}")
    return out


if __name__ == "__main__":
    sys.exit(run_guarded("model_effects", lambda: main(sys.argv[1:])))
