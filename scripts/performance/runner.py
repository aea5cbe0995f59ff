"""The full benchmark run (``python scripts/benchmark.py``): its settings, the timed simulations every
section uses, and the sections' measurements in order."""

from __future__ import annotations

import argparse
import statistics
from typing import Any

from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.codegen import find_compiler

from .common import Recorder, error_over_length, rk23_baseline


class Run:
    """One run of the full benchmark (``quick``: CI-sized): settings, results, and the timing helpers."""

    def __init__(self, args: argparse.Namespace, kept: dict[str, Any] | None = None) -> None:
        """``kept``: the cases measured apart, carried along in every write of the JSON."""
        quick = args.quick
        self.quick = quick
        self.n_std = 6 if quick else 20
        self.duration = duration = 0.6 if quick else 1.5
        ac_t = 0.4 if quick else 1.0
        self.repeats = repeats = 2 if quick else args.repeats
        self.base_repeats = base_repeats = 1 if quick else args.baseline_repeats
        self.segments = segments = [4, 8] if quick else [10, 20, 40, 80]
        self.rec = rec = Recorder(args.out, kept)
        rec.data["settings"] = {
            "quick": quick,
            "n_segments": self.n_std,
            "duration_s": duration,
            "ac_a": 0.625,
            "ac_t_s": ac_t,
            "rtol": 1e-6,
            "atol": 1e-8,
            "repeats": repeats,
            "baseline_repeats": base_repeats,
            "segments": segments,
        }
        self.wave = oc.TravellingWave(ac_t=ac_t)
        self.backends = ["vm", "compiled"] if find_compiler() else ["vm"]
        self.default_backend = self.backends[-1]
        self.refs: dict[Any, oc.Trajectory] = {}
        self.bar: Any = None

    def ref_for(self, params: oc.ArmParameters) -> oc.Trajectory:
        """A tight-tolerance run of ``params`` (rtol 1e-10), computed once."""
        key = (params, self.duration)
        if key not in self.refs:
            self.refs[key] = oc.simulate(
                params, self.wave, oc.SolverOptions(duration=self.duration, rtol=1e-10, atol=1e-12)
            )
        return self.refs[key]

    def opts(self, **kw: Any) -> oc.SolverOptions:
        return oc.SolverOptions(duration=self.duration, **kw)

    def ours_interleaved(self, param_sets, options, runs=None, keep=None) -> list[dict[str, Any]]:
        """Time several arms, their runs interleaved, so that a change in the machine's load (it is
        shared) hits them alike and their ratios stay meaningful. ``options``: one SolverOptions for
        all, or a list with one per arm. ``keep``: a list to which each arm's last trajectory is appended."""
        per_arm = options if isinstance(options, list) else [options] * len(param_sets)
        sims = [oc.Simulator(params, self.wave, o) for params, o in zip(param_sets, per_arm, strict=True)]
        walls: list[list[float]] = [[] for _ in sims]
        split: list[list[tuple]] = [[] for _ in sims]
        trajs: list[Any] = [None] * len(sims)
        for _ in range(self.repeats if runs is None else runs):
            for k, sim in enumerate(sims):
                trajs[k] = sim.run()
                walls[k].append(trajs[k].stats["wall_time"])
                stats = trajs[k].stats  # CasADi times every residual and Jacobian call (CPU seconds)
                split[k].append((stats.get("residual_cpu_time", 0.0), stats.get("jacobian_cpu_time", 0.0)))
        results = []
        for params, sim, w, sp, traj in zip(param_sets, sims, walls, split, trajs, strict=True):
            s = traj.stats
            k = w.index(statistics.median(w)) if len(w) % 2 else 0
            results.append(
                {
                    "wall_time_s": statistics.median(w),
                    "wall_times_s": w,
                    "build_time_s": sim.build_time,
                    "compile_time_s": s.get("compile_time", 0.0),
                    "compiled_from_cache": s.get("compiled_cached"),
                    "steps": s.get("steps"),
                    "rhs_evaluations": s.get("rhs_evaluations"),
                    "jacobian_evaluations": s.get("jacobian_evaluations"),
                    "error_over_L": error_over_length(traj.points, self.ref_for(params)),
                    "max_area_drift": traj.area_drift(),
                    "status": traj.status,
                    "residual_time_s": sp[k][0],
                    "jacobian_time_s": sp[k][1],
                }
            )
        if keep is not None:
            keep.extend(trajs)
        return results

    def ours(self, params: oc.ArmParameters, options: oc.SolverOptions, runs=None, keep=None) -> dict[str, Any]:
        return self.ours_interleaved([params], options, runs, keep)[0]

    def baseline(self, params: oc.ArmParameters, b_rtol: float = 1e-6, b_atol: float = 1e-8) -> dict[str, Any]:
        return rk23_baseline(params, self.wave, self.ref_for(params), b_rtol, b_atol, self.base_repeats)


def run(args: argparse.Namespace, kept: dict[str, Any] | None = None) -> dict[str, Any]:
    """The benchmark; ``kept``: the cases measured apart, carried along in every write of the JSON."""
    from . import levers, matched, resolution, shear, standard, steps

    r = Run(args, kept)
    jobs = standard.jobs(r)
    n_shear = len(shear.SHEAR_VALUES_QUICK if r.quick else shear.SHEAR_VALUES)
    r.bar = tqdm(total=len(jobs) + len(r.segments) + 6 + n_shear + 1, desc="benchmark", unit="case")
    standard.measure(r, jobs)  # 1. the standard reach: baseline and our paths, both muscle models
    matched.measure(r)  # the default at matched accuracy
    resolution.measure(r)  # 2. cost against arm resolution
    levers.measure(r)  # 3. what each numerical choice buys
    steps.measure(r)  # 4. where the steps go
    shear.measure(r)  # 5. the opt-in shear viscosity
    r.bar.close()
    return r.rec.data
