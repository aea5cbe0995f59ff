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
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import scipy
from scipy.integrate import solve_ivp
from tqdm import tqdm

import octo_casadi as oc
from octo_casadi.analysis import modes, reach_metrics
from octo_casadi.baseline import NumpyArm
from octo_casadi.cli import positive_int, run_guarded
from octo_casadi.codegen import find_compiler
from octo_casadi.integration.options import resolved_linear_solver
from octo_casadi.integration.ordering import factor_fill, state_order
from octo_casadi.trajectory import atomic_write, check_output_file, package_version

ROOT = Path(__file__).resolve().parents[1]

MATCHED_GRID = {
    "rtol": [1e-8, 2e-8, 3e-8, 5e-8, 1e-7, 3e-7, 1e-6],
    "atol": [1e-10, 3e-10, 1e-9, 3e-9, 1e-8],
    "velocity_time_scale": [0.1, 0.3, 1.0],
}
"""Tolerances screened for the matched-accuracy row (rtol, position atol [m], velocity time scale [s])."""
STATE_ORDERS = ("model", "nested_dissection")
"""SolverOptions.state_order values compared against resolution."""
SHEAR_VALUES = [3.0, 9.0]
"""Shear viscosities alpha_s [N s/m^2] whose cost against resolution is measured (opt-in model change)."""
SHEAR_VALUES_QUICK = [9.0]
SHEAR_STANDARD = 9.0
"""alpha_s of the standard reach's own baseline and matched-accuracy run (= alpha0 of Y05 Eq. 11)."""
MATCHED_GRID_QUICK = {"rtol": [1e-8, 1e-7, 1e-6], "atol": [1e-10, 1e-9, 1e-8], "velocity_time_scale": [0.1, 1.0]}


def machine() -> dict[str, Any]:
    """What the numbers were measured on."""
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                mem = round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "memory_GiB": mem,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "casadi": ca.__version__,
        "octo_casadi": package_version(),
        "compiler": find_compiler(),
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }


def arm(model: str = "nonlinear", n: int = 20, **changes: Any) -> oc.ArmParameters:
    p = oc.ArmParameters()
    p = p.replace(muscle=p.muscle.replace(model=model), geometry=p.geometry.replace(n_segments=n))
    return p.replace(**changes) if changes else p


def with_shear(params: oc.ArmParameters, alpha_s: float) -> oc.ArmParameters:
    return params.replace(muscle=params.muscle.replace(shear_viscosity=alpha_s))


METRICS = {
    "extension_time": ("extension time", "s", "{:.2f}"),
    "bend_peak_velocity": ("bend point's peak velocity", "m/s", "{:.3f}"),
    "bend_peak_velocity_time": ("... reached at", "s", "{:.2f}"),
    "bend_disappear_time": ("bend gone at", "s", "{:.2f}"),
    "bend_path_deviation": ("bend path's deviation from its chord", "chord", "{:.3f}"),
    "bend_peak_curvature": ("bend's peak curvature", "1/m", "{:.1f}"),
    "drag_work_perpendicular": ("perpendicular drag work", "mJ", "{:.2f}"),
    "drag_work_tangential": ("tangential drag work", "mJ", "{:.2f}"),
}
"""Reach measures (octo_casadi.analysis.reach_metrics) compared with and without the shear viscosity."""


def metric_subset(traj: oc.Trajectory) -> dict[str, Any]:
    m = reach_metrics(traj)
    return {k: m.get(k) for k in METRICS}


def error_over_length(points: np.ndarray, ref: oc.Trajectory) -> float:
    """Largest distance of any mass from the reference at any output time, over the arm length."""
    return float(np.max(np.linalg.norm(points - ref.points, axis=-1)) / ref.metadata["params"]["geometry"]["length"])


def rk23_baseline(
    params: oc.ArmParameters,
    wave: oc.TravellingWave,
    ref: oc.Trajectory,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    repeats: int = 1,
) -> dict[str, Any]:
    """The NumPy model with RK23 (the paper's ode23 pair), timed and compared with ``ref``
    (a tight run of the same arm, whose output times it samples)."""
    n = params.geometry.n_segments
    np_arm = NumpyArm(params, wave.wave)
    walls, sol = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        sol = solve_ivp(
            np_arm.rhs,
            (0.0, float(ref.t[-1])),
            np_arm.initial_state(),
            method="RK23",
            rtol=rtol,
            atol=atol,
            t_eval=ref.t,
        )
        walls.append(time.perf_counter() - start)
    pts = ref.points.copy()
    pts[:, 2:] = sol.y[: 4 * n].T.reshape(len(sol.t), 2 * n, 2)
    return {
        "wall_time_s": statistics.median(walls),
        "wall_times_s": walls,
        "rhs_evaluations": int(sol.nfev),
        "steps": None,
        "jacobian_evaluations": 0,
        "status": sol.message,
        "error_over_L": error_over_length(pts, ref),
    }


class Recorder:
    """Holds the results and writes them (atomically) after every case."""

    def __init__(self, path: Path | None, kept: dict[str, Any] | None = None) -> None:
        """``kept``: cases measured apart (SEPARATE_CASES) that every write carries along."""
        self.path = path
        self.data: dict[str, Any] = {"machine": machine(), "cases": dict(kept or {})}

    def put(self, section: str, key: str, value: Any) -> None:
        self.data["cases"].setdefault(section, {})[key] = value
        self.save()

    def save(self) -> None:
        if self.path is None:
            return

        def write(tmp: str) -> None:
            Path(tmp).write_text(json.dumps(self.data, indent=2, default=float))

        atomic_write(self.path, write)


def run(args: argparse.Namespace, kept: dict[str, Any] | None = None) -> dict[str, Any]:
    """The benchmark; ``kept``: the cases measured apart, carried along in every write of the JSON."""
    quick = args.quick
    n_std = 6 if quick else 20
    duration = 0.6 if quick else 1.5
    ac_t = 0.4 if quick else 1.0
    repeats = 2 if quick else args.repeats
    base_repeats = 1 if quick else args.baseline_repeats
    segments = [4, 8] if quick else [10, 20, 40, 80]
    rec = Recorder(args.out, kept)
    rec.data["settings"] = {
        "quick": quick,
        "n_segments": n_std,
        "duration_s": duration,
        "ac_a": 0.625,
        "ac_t_s": ac_t,
        "rtol": 1e-6,
        "atol": 1e-8,
        "repeats": repeats,
        "baseline_repeats": base_repeats,
        "segments": segments,
    }
    wave = oc.TravellingWave(ac_t=ac_t)
    backends = ["vm", "compiled"] if find_compiler() else ["vm"]
    jobs = []
    for model in ("nonlinear", "linear"):
        jobs.append(("baseline", model, 1e-6, 1e-8))
        if not quick:  # RK23 is stability-bound: a looser tolerance barely lowers its cost
            jobs.append(("baseline", model, 1e-3, 1e-5))
        for solver in ("idas", "cvodes"):
            for backend in backends:
                jobs.append(("ours", model, solver, backend))
    n_shear = len(SHEAR_VALUES_QUICK if quick else SHEAR_VALUES)
    bar = tqdm(total=len(jobs) + len(segments) + 6 + n_shear + 1, desc="benchmark", unit="case")
    refs: dict[Any, oc.Trajectory] = {}

    def ref_for(params):
        key = (params, duration)
        if key not in refs:
            refs[key] = oc.simulate(params, wave, oc.SolverOptions(duration=duration, rtol=1e-10, atol=1e-12))
        return refs[key]

    def opts(**kw):
        return oc.SolverOptions(duration=duration, **kw)

    def ours_interleaved(param_sets, options, runs=None, keep=None) -> list[dict[str, Any]]:
        """Time several arms, their runs interleaved, so that a change in the machine's load (it is
        shared) hits them alike and their ratios stay meaningful. ``options``: one SolverOptions for
        all, or a list with one per arm. ``keep``: a list to which each arm's last trajectory is appended."""
        per_arm = options if isinstance(options, list) else [options] * len(param_sets)
        sims = [oc.Simulator(params, wave, o) for params, o in zip(param_sets, per_arm, strict=True)]
        walls: list[list[float]] = [[] for _ in sims]
        split: list[list[tuple]] = [[] for _ in sims]
        trajs: list[Any] = [None] * len(sims)
        for _ in range(repeats if runs is None else runs):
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
                    "error_over_L": error_over_length(traj.points, ref_for(params)),
                    "max_area_drift": traj.area_drift(),
                    "status": traj.status,
                    "residual_time_s": sp[k][0],
                    "jacobian_time_s": sp[k][1],
                }
            )
        if keep is not None:
            keep.extend(trajs)
        return results

    def ours(params, options, runs=None, keep=None) -> dict[str, Any]:
        return ours_interleaved([params], options, runs, keep)[0]

    def baseline(params: oc.ArmParameters, b_rtol: float = 1e-6, b_atol: float = 1e-8) -> dict[str, Any]:
        return rk23_baseline(params, wave, ref_for(params), b_rtol, b_atol, base_repeats)

    # 1. the standard reach: baseline and our paths, both muscle models
    for job in jobs:
        model = job[1]
        params = arm(model, n_std)
        if job[0] == "baseline":
            suffix = "" if job[2] == 1e-6 else f"_rtol{job[2]:.0e}"
            rec.put("standard_reach", f"{model}/baseline_rk23{suffix}", baseline(params, job[2], job[3]))
        else:
            _, model, solver, backend = job
            rec.put("standard_reach", f"{model}/{solver}/{backend}", ours(params, opts(solver=solver, backend=backend)))
        bar.update()

    # ratios against the baseline, and the default at matched accuracy
    std = rec.data["cases"]["standard_reach"]
    for model in ("nonlinear", "linear"):
        base = std[f"{model}/baseline_rk23"]
        for key, value in std.items():
            if key.startswith(model + "/") and key != f"{model}/baseline_rk23":
                value["speedup_vs_baseline"] = base["wall_time_s"] / value["wall_time_s"]
    # Matched accuracy: screen a grid of tolerances once each (steps, evaluations and error are
    # deterministic), keep the settings at least as accurate as the baseline, take the cheapest
    # (fewest right-hand-side evaluations: each is one residual and one linear solve, the bulk of
    # a step's cost; then fewest steps), and time that one like every other case.
    default_backend = backends[-1]
    grid = MATCHED_GRID_QUICK if quick else MATCHED_GRID

    def matched(params: oc.ArmParameters, base: dict[str, Any]) -> tuple[dict[str, Any], list[dict[str, Any]]]:
        """The cheapest screened tolerances at least as accurate as ``base``, timed; and the screen."""
        screened = []
        for rtol, atol, vts in itertools.product(grid["rtol"], grid["atol"], grid["velocity_time_scale"]):
            r = ours(params, opts(backend=default_backend, rtol=rtol, atol=atol, velocity_time_scale=vts), runs=1)
            screened.append(
                {
                    "rtol": rtol,
                    "atol": atol,
                    "velocity_time_scale": vts,
                    "steps": r["steps"],
                    "rhs_evaluations": r["rhs_evaluations"],
                    "jacobian_evaluations": r["jacobian_evaluations"],
                    "error_over_L": r["error_over_L"],
                    "status": r["status"],
                }
            )
        ok = [c for c in screened if c["status"] == "success" and c["error_over_L"] <= base["error_over_L"]]
        best = (
            min(ok, key=lambda c: (c["rhs_evaluations"], c["steps"]))
            if ok
            else min(screened, key=lambda c: c["error_over_L"])
        )
        setting = {k: best[k] for k in ("rtol", "atol", "velocity_time_scale")}
        result = ours(params, opts(backend=default_backend, **setting))
        result = dict(
            result,
            **setting,
            accuracy_met=bool(ok),
            settings_screened=len(screened),
            settings_meeting_accuracy=len(ok),
            speedup_vs_baseline=base["wall_time_s"] / result["wall_time_s"],
        )
        return result, screened

    for model in ("nonlinear", "linear"):
        result, screened = matched(arm(model, n_std), std[f"{model}/baseline_rk23"])
        rec.put("matched_accuracy", model, result)
        rec.put("matched_accuracy_grid", model, screened)
        bar.update()

    # 2. cost against arm resolution (the default simulator), and nonlinear against linear
    for n in segments:
        row, kept = {}, []
        for model in ("nonlinear", "linear"):
            row[model] = ours(arm(model, n), opts(backend=default_backend), keep=kept)
        # the least damped fast mode of the extended arm: what sets the step size once it is still
        row["modes"] = lightly_damped_modes(kept[0], wave.wave.ac_a, count=1)
        rec.put("segments", str(n), row)
        bar.update()

    # 2b. the linear solver against arm resolution: csparse (factors in the order given, pressures
    # last) and qr (orders its columns itself), timed alternately; 'auto' picks between them
    for n in segments:
        params = arm("nonlinear", n)
        lu, qr = ours_interleaved(
            [params, params],
            [opts(backend=default_backend, linear_solver=ls) for ls in ("csparse", "qr")],
            runs=2 if n >= 80 else None,
        )
        rec.put("linear_solver", str(n), {"csparse": lu, "qr": qr, "auto": resolved_linear_solver(opts(), n)})
    bar.update()

    # 2c. the state order against arm resolution: the model's (base to tip) and nested dissection,
    # timed alternately, with the nonzeros of the sparse LU's factors of the Newton matrix in each
    for n in segments:
        params = arm("nonlinear", n)
        dae = oc.build_dae(oc.build_arm_model(params), wave).dae
        row = {}
        timed = ours_interleaved(
            [params, params],
            [opts(backend=default_backend, state_order=k) for k in STATE_ORDERS],
            runs=3 if n >= 80 else None,
        )
        for kind, result in zip(STATE_ORDERS, timed, strict=True):
            row[kind] = dict(result, factor_nonzeros=factor_fill(dae, state_order(kind, n)))
        rec.put("state_order", str(n), row)
    bar.update()

    # 3. what each numerical choice buys (standard reach, IDAS)
    p0 = arm("nonlinear", n_std)
    nl = p0.muscle.nonlinear
    levers = {
        "default": (p0, opts(backend=default_backend)),
        "velocity atol = atol (time scale 1 s)": (p0, opts(backend=default_backend, velocity_time_scale=1.0)),
        "F_v smoothed, eps 0.01": (
            p0.replace(muscle=p0.muscle.replace(nonlinear=nl.replace(force_velocity_smoothing=0.01))),
            opts(backend=default_backend),
        ),
        "F_v smoothed, eps 0.05": (
            p0.replace(muscle=p0.muscle.replace(nonlinear=nl.replace(force_velocity_smoothing=0.05))),
            opts(backend=default_backend),
        ),
        "BDF order <= 3": (p0, opts(backend=default_backend, max_order=3)),
        "BDF order <= 4": (p0, opts(backend=default_backend, max_order=4)),
        "SX virtual machine": (p0, opts(backend="vm")),
        "sparse QR linear solver": (p0, opts(backend=default_backend, linear_solver="qr")),
        "dense LU linear solver": (p0, opts(backend=default_backend, linear_solver="lapacklu")),
        "state order of the model (base to tip)": (p0, opts(backend=default_backend, state_order="model")),
        "in pieces of 0.5 s (octo-arm simulate's default)": (p0, opts(backend=default_backend, restart_every=0.5)),
        "no passive viscosity (Eq. 10 exactly)": (
            p0.replace(muscle=p0.muscle.replace(nonlinear=nl.replace(passive_damping=0.0))),
            opts(backend=default_backend),
        ),
    }
    for name, (params, options) in levers.items():
        result = ours(params, options)
        # smoothing changes the model: report its distance from the faithful model's reference too
        result["distance_from_faithful_reference_over_L"] = (
            error_over_length(oc.simulate(params, wave, opts(rtol=1e-10, atol=1e-12)).points, ref_for(p0))
            if params != p0
            else 0.0
        )
        rec.put("levers", name, result)
    bar.update()

    # 4. where the steps go: cumulative steps of the default simulator at increasing end times
    sim = oc.Simulator(
        p0, wave, oc.SolverOptions(duration=duration, output_step=duration / 15, backend=default_backend)
    )
    marks = np.linspace(duration / 15, duration, 15)
    profile = []
    for t_end in marks:
        s = oc.Simulator(
            p0, wave, sim.options.replace(duration=float(t_end), output_step=float(t_end)), model=sim.model
        )
        profile.append({"t_end_s": float(t_end), "steps": s.run().stats["steps"]})
    rec.put("step_profile", "idas_default", profile)
    rec.put("modes", "extended_arm", lightly_damped_modes(sim.run(), wave.wave.ac_a))
    bar.update()

    # 5. the opt-in shear viscosity (a model change): what it buys and how far it moves the arm
    for alpha_s in SHEAR_VALUES_QUICK if quick else SHEAR_VALUES:
        for n in segments:
            faithful = ref_for(arm("nonlinear", n))
            params = with_shear(arm("nonlinear", n), alpha_s)
            plain, result = ours_interleaved([arm("nonlinear", n), params], opts(backend=default_backend))
            result["faithful_wall_time_s"] = plain["wall_time_s"]
            result["faithful_steps"] = plain["steps"]
            own = ref_for(params)
            result["model_change_max_over_L"] = error_over_length(own.points, faithful)
            result["model_change_final_over_L"] = float(
                np.max(np.linalg.norm(own.points[-1] - faithful.points[-1], axis=-1)) / params.geometry.length
            )
            rec.put("shear_viscosity", f"{alpha_s:g}/{n}", result)
        # what the model change does to the paper's measures of the standard reach
        rec.put("shear_viscosity_metrics", f"{alpha_s:g}", metric_subset(ref_for(with_shear(p0, alpha_s))))
        bar.update()
    rec.put("shear_viscosity_metrics", "0", metric_subset(ref_for(p0)))
    params = with_shear(p0, SHEAR_STANDARD)
    base = baseline(params)
    rec.put("shear_viscosity_standard", "baseline_rk23", base)
    result, screened = matched(params, base)
    rec.put("shear_viscosity_standard", "matched_accuracy", result)
    rec.put("shear_viscosity_standard", "matched_accuracy_grid", screened)
    bar.update()
    bar.close()
    return rec.data


INSTRUCTION_CASES = [
    *((n, order, "csparse") for n in (10, 20, 40) for order in STATE_ORDERS),
    *((80, order, solver) for solver in ("csparse", "qr") for order in STATE_ORDERS),
]
"""(segments, state order, linear solver) whose instructions are counted by ``--instructions``."""

_COUNTED_RUN = """
import json, sys
import octo_casadi as oc
n, order, solver = int(sys.argv[1]), sys.argv[2], sys.argv[3]
params = oc.ArmParameters()
params = params.replace(geometry=params.geometry.replace(n_segments=n))
options = oc.SolverOptions(backend="compiled", state_order=order, linear_solver=solver)
traj = oc.Simulator(params, oc.TravellingWave(), options).run()
print(json.dumps({k: traj.stats[k] for k in ("steps", "rhs_evaluations", "jacobian_evaluations")}))
"""


def count_instructions(n: int, order: str, solver: str) -> dict[str, Any]:
    """Instructions the standard reach executes inside IDAS (IDACalcIC and IDASolve), counted by
    valgrind's callgrind: unlike wall time on a shared machine, the same for the same binaries
    and inputs whatever else runs."""
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            "valgrind", "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=IDASolve",
            "--toggle-collect=IDACalcIC", f"--callgrind-out-file={tmp}/callgrind.out",
            sys.executable, "-c", _COUNTED_RUN, str(n), order, solver,
        ]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
    collected = [line for line in proc.stderr.splitlines() if "Collected :" in line]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["instructions"] = int(collected[-1].split(":")[1].strip())
    return {"segments": n, "state_order": order, "linear_solver": solver, **result}


def instructions(path: Path) -> None:
    """``--instructions``: count every INSTRUCTION_CASES run (two at a time) and add them to ``path``."""
    import shutil
    from concurrent.futures import ThreadPoolExecutor

    if shutil.which("valgrind") is None:
        raise SystemExit("--instructions needs valgrind (e.g. the Debian package valgrind)")
    for n, order, solver in INSTRUCTION_CASES:  # compile (and cache) each model outside valgrind
        options = oc.SolverOptions(backend="compiled", state_order=order, linear_solver=solver, duration=0.01)
        oc.Simulator(arm("nonlinear", n), oc.TravellingWave(), options)
    with ThreadPoolExecutor(max_workers=2) as pool:
        rows = list(
            tqdm(pool.map(lambda case: count_instructions(*case), INSTRUCTION_CASES), total=len(INSTRUCTION_CASES))
        )
    data = json.loads(path.read_text())
    data["cases"]["instructions"] = {"machine": machine(), "runs": rows}
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(data, indent=2, default=float)))


SEPARATE_CASES = ("instructions", "baseline_segments", "process", "compile")
"""Cases measured only by their own option, kept by a new run of the full benchmark."""
BASELINE_SEGMENTS = {"nonlinear": (10, 20, 40, 80), "linear": (10, 20, 40, 80)}
"""Resolutions at which ``--baseline-segments`` times the RK23 baseline and the default simulator."""


def baseline_segments(
    path: Path, repeats: int, cases: list[tuple[str, int]] | None = None, duration: float = 1.5
) -> None:
    """``--baseline-segments``: the paper's method (RK23 on the NumPy model) and the default simulator
    at each (muscle model, segments) of ``cases`` (default BASELINE_SEGMENTS), the standard reach
    (``duration`` [s] simulated) at default tolerances, into ``path``. Saved after every case, so an
    interrupted run keeps what it measured; a new run of the full benchmark keeps it."""
    data = json.loads(path.read_text())
    if cases is None:  # the whole measurement: start the section afresh
        data["cases"].pop("baseline_segments", None)
    section = data["cases"].setdefault("baseline_segments", {})
    section["machine"] = machine()
    runs = section.setdefault("runs", {})
    wave = oc.TravellingWave(ac_t=1.0)
    backend = "compiled" if find_compiler() else "vm"
    if cases is None:
        cases = [(model, n) for model, ns in BASELINE_SEGMENTS.items() for n in ns]
    for model, n in tqdm(cases, desc="RK23 against resolution", unit="case"):
        params = arm(model, n)
        ref = oc.simulate(params, wave, oc.SolverOptions(duration=duration, rtol=1e-10, atol=1e-12))
        sim = oc.Simulator(params, wave, oc.SolverOptions(duration=duration, backend=backend))
        walls = []
        for _ in range(repeats):
            traj = sim.run()
            walls.append(traj.stats["wall_time"])
        ours = {
            "wall_time_s": statistics.median(walls),
            "wall_times_s": walls,
            "steps": traj.stats["steps"],
            "rhs_evaluations": traj.stats["rhs_evaluations"],
            "error_over_L": error_over_length(traj.points, ref),
            "backend": backend,
        }
        runs[f"{model}/{n}"] = {
            "model": model,
            "segments": n,
            "rk23": rk23_baseline(params, wave, ref),
            "ours": ours,
            "date": machine()["date"],
        }
        atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(data, indent=2, default=float)))


def _date_range(runs: dict[str, Any], section: dict[str, Any]) -> str:
    dates = sorted({run.get("date", section["machine"]["date"]) for run in runs.values()})
    return dates[0] if len(dates) == 1 else f"{dates[0]} to {dates[-1]}"


def baseline_segments_section(data: dict[str, Any]) -> list[str]:
    """The table of ``--baseline-segments``, if it was run."""
    section = data["cases"].get("baseline_segments", {})
    runs = section.get("runs")
    if not runs:
        return []
    lines = [
        "",
        "### The paper's method against resolution",
        "",
        "`python scripts/benchmark.py --baseline-segments` times the RK23 baseline (the NumPy model, the "
        "paper's ode23 pair) and the default simulator at each resolution in one run, standard reach, rtol "
        f"1e-6, atol 1e-8; measured {_date_range(runs, section)}. Cost / previous row: the ratio of wall "
        "times to the row above. The paper's 'approximately twice as long' for 40 against 20 segments "
        "(Y05, 'Number of segments') is the one resolution figure it gives:",
        "",
        "| model | segments | RK23 [s] | rhs evals | cost / previous row | error / L | ours [s] | steps | "
        "cost / previous row | error / L | speed-up |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    prev: dict[str, tuple[float, float]] = {}
    for run in sorted(runs.values(), key=lambda r: (list(BASELINE_SEGMENTS).index(r["model"]), r["segments"])):
        model, b, o = run["model"], run["rk23"], run["ours"]
        last = prev.get(model)
        b_ratio = "" if last is None else f"{b['wall_time_s'] / last[0]:.2f}"
        o_ratio = "" if last is None else f"{o['wall_time_s'] / last[1]:.2f}"
        lines.append(
            f"| {model} | {run['segments']} | {b['wall_time_s']:.1f} | {b['rhs_evaluations']} | {b_ratio} | "
            f"{b['error_over_L']:.1e} | {o['wall_time_s']:.3f} | {o['steps']} | {o_ratio} | "
            f"{o['error_over_L']:.1e} | {b['wall_time_s'] / o['wall_time_s']:.0f}x |"
        )
        prev[model] = (b["wall_time_s"], o["wall_time_s"])
    if "nonlinear/20" in runs and "nonlinear/40" in runs:
        b20, b40 = runs["nonlinear/20"]["rk23"], runs["nonlinear/40"]["rk23"]
        o20, o40 = runs["nonlinear/20"]["ours"], runs["nonlinear/40"]["ours"]
        rk23_ratio, ours_ratio = b40["wall_time_s"] / b20["wall_time_s"], o40["wall_time_s"] / o20["wall_time_s"]
        speedups = {
            model: [r["rk23"]["wall_time_s"] / r["ours"]["wall_time_s"] for r in runs.values() if r["model"] == model]
            for model in BASELINE_SEGMENTS
        }
        faster = "; ".join(
            f"{min(v):.0f} to {max(v):.0f} times with the {model} muscles" for model, v in speedups.items() if v
        )
        lines += [
            "",
            f"On the same equations the paper's method costs {rk23_ratio:.2f} times as much at 40 segments as "
            f"at 20 ({b40['rhs_evaluations'] / b20['rhs_evaluations']:.2f} times the evaluations; the paper: "
            f"'approximately twice'), with an error that goes from {b20['error_over_L']:.1e} to "
            f"{b40['error_over_L']:.1e} L. The default simulator's cost grows {ours_ratio:.2f}-fold "
            f"({o40['steps'] / o20['steps']:.2f} times the steps, {ours_ratio * o20['steps'] / o40['steps']:.2f} "
            f"times the cost per step). It is faster than RK23 at every resolution above: {faster}.",
        ]
    return lines


def instruction_section(data: dict[str, Any]) -> list[str]:
    """The table of ``--instructions`` (the state order and the linear solver), if it was run."""
    counted = data["cases"].get("instructions")
    if not counted:
        return []
    runs = {(r["segments"], r["state_order"], r["linear_solver"]): r for r in counted["runs"]}
    lines = [
        "",
        "### Instructions per step",
        "",
        "Wall times on this shared machine scatter by 20-30% between runs of the same case, more than "
        "the effects in the two tables above. `python scripts/benchmark.py --instructions` counts instead "
        "what the standard reach executes inside IDAS (`valgrind --tool=callgrind`, counting from "
        "`IDACalcIC` and `IDASolve` on), which repeats exactly whatever else the machine does; measured "
        f"{counted['machine']['date']}. Compiled backend:",
        "",
        "| segments | linear solver | model order: steps | instructions per step | nested dissection: steps | "
        "instructions per step | nested / model |",
        "| ---: | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for n, order, solver in INSTRUCTION_CASES:
        if order != "model" or (n, "nested_dissection", solver) not in runs:
            continue
        mo, nd = runs[n, "model", solver], runs[n, "nested_dissection", solver]
        per_m, per_n = mo["instructions"] / mo["steps"], nd["instructions"] / nd["steps"]
        lines.append(
            f"| {n} | {solver} | {mo['steps']} | {per_m / 1e3:.0f}k | {nd['steps']} | {per_n / 1e3:.0f}k | "
            f"{per_n / per_m:.2f} |"
        )
    return lines


def lightly_damped_modes(traj: oc.Trajectory, level: float, count: int = 6) -> list[dict[str, Any]]:
    """The least damped fast modes of the arm at a run's final state (``octo_casadi.analysis.modes``)."""
    return [asdict(mode) for mode in modes.lightly_damped_modes(traj, level, count=count)]


def targets(data: dict[str, Any]) -> list[str]:
    """The speed targets, each with the measured value and whether it is met."""
    c = data["cases"]
    std = c["standard_reach"]
    backend = "compiled" if "nonlinear/idas/compiled" in std else "vm"
    default = std[f"nonlinear/idas/{backend}"]
    base = std["nonlinear/baseline_rk23"]
    matched = c["matched_accuracy"]["nonlinear"]
    seg = c["segments"]
    keys = list(seg)
    out = ["| target | measured | met |", "| --- | --- | --- |"]

    def row(name: str, value: str, ok: bool) -> None:
        out.append(f"| {name} | {value} | {'yes' if ok else 'no'} |")

    # the targets as restated by the decision on resolution (docs/performance.md, "Cost against
    # resolution"): cost per step, speed-up at every resolution, and equal accuracy without the 0.25 s figure
    row(
        "... at least as accurate as the RK23 baseline",
        f"error {default['error_over_L']:.1e} L against {base['error_over_L']:.1e} L",
        default["error_over_L"] <= base["error_over_L"],
    )
    rk23 = c.get("baseline_segments", {}).get("runs", {})
    speedups = {
        key: run["rk23"]["wall_time_s"] / run["ours"]["wall_time_s"]
        for key, run in rk23.items()
        if 10 <= run["segments"] <= 80 and run["model"] == "nonlinear"  # linear muscles do not make RK23 stiff
    }
    if speedups:
        low = min(speedups, key=speedups.get)
        row(
            ">= 300x faster than RK23 at every resolution from 10 to 80 segments, default tolerances "
            "(nonlinear muscles)",
            f"{min(speedups.values()):.0f}-{max(speedups.values()):.0f}x over {len(speedups)} cases (lowest: {low})",
            min(speedups.values()) >= 300,
        )
    else:
        row(
            ">= 300x faster than RK23, default tolerances (standard reach only: no --baseline-segments run)",
            f"{default['speedup_vs_baseline']:.0f}x",
            default["speedup_vs_baseline"] >= 300,
        )
    row(
        ">= 500x faster than RK23 at equal or better accuracy (the 0.25 s figure is withdrawn)",
        f"{matched['speedup_vs_baseline']:.0f}x, {matched['wall_time_s']:.3f} s (rtol {matched['rtol']:.0e}, "
        f"atol {matched['atol']:.0e}, velocity time scale {matched['velocity_time_scale']:g} s)",
        matched["speedup_vs_baseline"] >= 500 and matched["accuracy_met"],
    )
    per_step = {
        int(n): seg[n]["nonlinear"]["wall_time_s"] / seg[n]["nonlinear"]["steps"]
        for n in keys
        if seg[n]["nonlinear"].get("steps")
    }
    doublings = [(n, 2 * n) for n in sorted(per_step) if 2 * n in per_step]
    if doublings:
        ratios = {f"{a}->{b}": per_step[b] / per_step[a] for a, b in doublings}
        row(
            "cost per step <= 2.2 x per doubling of the segments",
            ", ".join(f"{k}: {v:.2f}x" for k, v in ratios.items()),
            max(ratios.values()) <= 2.2,
        )
    if "20" in seg and "40" in seg:
        r = seg["40"]["nonlinear"]["wall_time_s"] / seg["20"]["nonlinear"]["wall_time_s"]
        paper = ""
        if "nonlinear/20" in rk23 and "nonlinear/40" in rk23:
            b = rk23["nonlinear/40"]["rk23"]["wall_time_s"] / rk23["nonlinear/20"]["rk23"]["wall_time_s"]
            paper = f"; the RK23 baseline on the same equations: {b:.2f}x"
        out.append(
            f"| 40 segments against 20, whole run (no target: the step count follows the lateral modes) | "
            f"{r:.2f}x{paper} | - |"
        )
    else:
        r = seg[keys[-1]]["nonlinear"]["wall_time_s"] / seg[keys[0]]["nonlinear"]["wall_time_s"]
        row(f"{keys[-1]} segments against {keys[0]} (quick run, no target)", f"{r:.2f}x", True)
    nl_lin = default["wall_time_s"] / std[f"linear/idas/{backend}"]["wall_time_s"]
    row("nonlinear model costs <= 3 x the linear one", f"{nl_lin:.2f}x", nl_lin <= 3)
    shear = c.get("shear_viscosity", {})
    tag = f"opt-in shear viscosity {SHEAR_STANDARD:g} N s/m^2 (a model change):"
    if f"{SHEAR_STANDARD:g}/20" in shear and f"{SHEAR_STANDARD:g}/40" in shear:
        r = shear[f"{SHEAR_STANDARD:g}/40"]["wall_time_s"] / shear[f"{SHEAR_STANDARD:g}/20"]["wall_time_s"]
        row(f"{tag} 40 segments cost <= 2.2 x 20 segments", f"{r:.2f}x", r <= 2.2)
    standard = c.get("shear_viscosity_standard", {})
    if "matched_accuracy" in standard:
        m, b = standard["matched_accuracy"], standard["baseline_rk23"]
        row(
            f"{tag} >= 500x faster than its RK23 baseline at equal or better accuracy",
            f"{m['speedup_vs_baseline']:.0f}x, {m['wall_time_s']:.3f} s (error {m['error_over_L']:.1e} L against "
            f"{b['error_over_L']:.1e} L; rtol {m['rtol']:.0e}, atol {m['atol']:.0e}, velocity time scale "
            f"{m['velocity_time_scale']:g} s)",
            m["speedup_vs_baseline"] >= 500 and m["accuracy_met"],
        )
    out += process_targets(c.get("process", {}))
    return out


def _shown(path: Path) -> str:
    """A path as the docs show it: relative to the repository when inside it."""
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def markdown(data: dict[str, Any], source: str = "docs/benchmark.json") -> str:
    """docs/performance.md from the benchmark's JSON."""
    c = data["cases"]
    st = data["settings"]
    m = data["machine"]
    std = c["standard_reach"]
    grid = MATCHED_GRID_QUICK if st["quick"] else MATCHED_GRID
    lines = [
        "# Performance",
        "",
        f"Generated by `python scripts/benchmark.py{' --quick' if data['settings']['quick'] else ''}` from "
        f"{source}; every number below was measured in that one run, except in the sections that say they "
        "come from runs of their own (`--baseline-segments`, `--instructions`, `--process`, `--compile`, each dated).",
        "",
        f"Machine: {m['cpu']} ({m['cores']} cores, {m['memory_GiB']} GiB), Python {m['python']}, "
        f"CasADi {m['casadi']}, NumPy {m['numpy']}, SciPy {m['scipy']}, compiler {m['compiler']}; {m['date']}.",
        "",
        f"Standard reach: {st['n_segments']} segments, ac_a {st['ac_a']}, ac_t {st['ac_t_s']} s, "
        f"{st['duration_s']} s simulated, rtol {st['rtol']}, atol {st['atol']}. Wall times are medians of "
        f"{st['repeats']} runs ({st['baseline_repeats']} for the baseline), integration only; model building "
        "and compiling are reported apart (compiled libraries are cached on disk, so a model compiles once). "
        "Error: the largest distance of any mass from an rtol 1e-10 reference at any output time, over the arm "
        "length. Baseline: the independent NumPy model with `scipy.integrate.solve_ivp(method='RK23')`, the "
        "Bogacki-Shampine pair of the paper's ode23, at the same rtol/atol.",
        "",
        "## Targets",
        "",
        *targets(data),
        "",
        "## Standard reach",
        "",
        "| model | method | wall [s] | speed-up | steps | rhs evals | Jacobians | error / L | build [s] |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for key, r in std.items():
        model, method = key.split("/", 1)
        steps = "-" if r["steps"] is None else r["steps"]
        build = r.get("compile_time_s") or r.get("build_time_s", 0.0)
        lines.append(
            f"| {model} | {method} | {r['wall_time_s']:.3f} | {r.get('speedup_vs_baseline', 1.0):.0f}x | {steps} | "
            f"{r['rhs_evaluations']} | {r['jacobian_evaluations']} | {r['error_over_L']:.1e} | {build:.2f} |"
        )
    lines += [
        "",
        "## At matched accuracy",
        "",
        "The default simulator (IDAS) at the cheapest tolerances whose error is at most the baseline's. "
        f"Screened once each: every combination of rtol {', '.join(f'{v:.0e}' for v in grid['rtol'])}; "
        f"atol {', '.join(f'{v:.0e}' for v in grid['atol'])} m; velocity time scale "
        f"{', '.join(f'{v:g}' for v in grid['velocity_time_scale'])} s. Of those at least as accurate as "
        "the baseline, the one with the fewest right-hand-side evaluations (each a residual and a linear "
        "solve) is timed like every other case:",
        "",
        "| model | rtol | atol [m] | velocity time scale [s] | wall [s] | steps | error / L | "
        "baseline error / L | speed-up | settings accurate enough |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for model, r in c["matched_accuracy"].items():
        base = std[f"{model}/baseline_rk23"]
        lines.append(
            f"| {model} | {r['rtol']:.0e} | {r['atol']:.0e} | {r['velocity_time_scale']:g} | "
            f"{r['wall_time_s']:.3f} | {r['steps']} | {r['error_over_L']:.1e} | {base['error_over_L']:.1e} | "
            f"{r['speedup_vs_baseline']:.0f}x | {r['settings_meeting_accuracy']} of {r['settings_screened']} |"
        )
    front = sorted(
        (g for g in c.get("matched_accuracy_grid", {}).get("nonlinear", []) if g["status"] == "success"),
        key=lambda g: g["rhs_evaluations"],
    )
    base_err = std["nonlinear/baseline_rk23"]["error_over_L"]
    pareto, best_err = [], float("inf")
    for g in front:  # cheapest first: keep each setting more accurate than every cheaper one
        if g["error_over_L"] < best_err:
            pareto.append(g)
            best_err = g["error_over_L"]
    lines += [
        "",
        "Nonlinear model, the screened settings on the cost-accuracy front (each more accurate than every "
        "cheaper one):",
        "",
        "| rtol | atol [m] | velocity time scale [s] | steps | rhs evals | error / L | <= baseline |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for g in pareto:
        lines.append(
            f"| {g['rtol']:.0e} | {g['atol']:.0e} | {g['velocity_time_scale']:g} | {g['steps']} | "
            f"{g['rhs_evaluations']} | {g['error_over_L']:.1e} | {'yes' if g['error_over_L'] <= base_err else 'no'} |"
        )
    lines += [
        "",
        "## Cost against arm resolution",
        "",
        "The default simulator (IDAS, compiled C when a compiler is present). Mode: the least damped "
        "lateral mode faster than 100 rad/s of the extended nonlinear arm at its final state (see 'Where the "
        "steps go'); steps per period: the nonlinear run's steps over the number of its periods in the reach. "
        "Per step: the nonlinear run's wall time over its steps; residual and Jacobian: the share of "
        "that wall time CasADi spent in those calls (the rest is linear solves and the integrator itself):",
        "",
        "| segments | nonlinear [s] | steps | linear [s] | steps | nonlinear / linear | "
        "cost / previous row | error / L | mode [Hz] | damping ratio | steps per period | per step [us] | "
        "residual | Jacobian |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    prev = None
    for n, row in c["segments"].items():
        nl_, li = row["nonlinear"], row["linear"]
        ratio = "" if prev is None else f"{nl_['wall_time_s'] / prev:.2f}"
        mode = (row.get("modes") or [None])[0]
        if mode:
            mode_cells = (
                f"{mode['frequency_Hz']:.0f} | {mode['damping_ratio']:.4f} | "
                f"{nl_['steps'] / (mode['frequency_Hz'] * st['duration_s']):.0f}"
            )
        else:
            mode_cells = "- | - | -"
        wall = nl_["wall_time_s"]
        lines.append(
            f"| {n} | {wall:.3f} | {nl_['steps']} | {li['wall_time_s']:.3f} | {li['steps']} | "
            f"{wall / li['wall_time_s']:.2f} | {ratio} | {nl_['error_over_L']:.1e} | {mode_cells} | "
            f"{1e6 * wall / nl_['steps']:.1f} | {nl_.get('residual_time_s', 0.0) / wall:.0%} | "
            f"{nl_.get('jacobian_time_s', 0.0) / wall:.0%} |"
        )
        prev = wall
    lines += baseline_segments_section(data)
    if c.get("linear_solver"):
        lines += [
            "",
            "### The linear solver against resolution",
            "",
            "Nonlinear standard reach in the default (nested-dissection) state order, CasADi's sparse LU "
            "(`csparse`, which factors in the order given, pressures last) and sparse QR (`qr`, which orders "
            "the columns itself), their runs alternated; `auto`, the default, takes the one in the last column "
            "(in the model's state order it takes `qr` from 60 segments on, see 'Instructions per step'):",
            "",
            "| segments | csparse [s] | steps | qr [s] | steps | qr / csparse | auto |",
            "| ---: | ---: | ---: | ---: | ---: | ---: | --- |",
        ]
        for n, row in c["linear_solver"].items():
            lu, qr = row["csparse"], row["qr"]
            lines.append(
                f"| {n} | {lu['wall_time_s']:.3f} | {lu['steps']} | {qr['wall_time_s']:.3f} | {qr['steps']} | "
                f"{qr['wall_time_s'] / lu['wall_time_s']:.2f} | {row['auto']} |"
            )
    if c.get("state_order"):
        lines += [
            "",
            "### The state order against resolution",
            "",
            "Nonlinear standard reach with the default linear solver, the integrator's state in the model's "
            "order (base to tip) and in nested-dissection order of the mass pairs (`SolverOptions.state_order`, "
            "`octo_casadi.integration.ordering`; the default), their runs alternated. Factor nonzeros: L + U of the "
            "sparse LU of the Newton matrix in that order, pressures last (`ordering.factor_fill`). Per step: "
            "wall time over steps (the step counts differ by roundoff only):",
            "",
            "| segments | model order [s] | per step [us] | factor nonzeros | nested dissection [s] | per step [us] | "
            "factor nonzeros | time per step, nested / model | nonzeros, nested / model |",
            "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        ]
        for n, row in c["state_order"].items():
            mo, nd = row["model"], row["nested_dissection"]
            per_m, per_n = mo["wall_time_s"] / mo["steps"], nd["wall_time_s"] / nd["steps"]
            lines.append(
                f"| {n} | {mo['wall_time_s']:.3f} | {1e6 * per_m:.1f} | {mo['factor_nonzeros']} | "
                f"{nd['wall_time_s']:.3f} | {1e6 * per_n:.1f} | {nd['factor_nonzeros']} | {per_n / per_m:.2f} | "
                f"{nd['factor_nonzeros'] / mo['factor_nonzeros']:.2f} |"
            )
    lines += instruction_section(data)
    lines += process_section(data)
    lines += compile_section(data)
    lines += [
        "",
        "## What each choice buys",
        "",
        "Standard reach with the default simulator, changing one thing at a time. 'Model change' is the "
        "distance of the changed model's own tight reference from the faithful model's.",
        "",
        "| variant | wall [s] | steps | rhs evals | error / L | model change / L |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, r in c["levers"].items():
        lines.append(
            f"| {name} | {r['wall_time_s']:.3f} | {r['steps']} | {r['rhs_evaluations']} | "
            f"{r['error_over_L']:.1e} | {r['distance_from_faithful_reference_over_L']:.1e} |"
        )
    prof = c["step_profile"]["idas_default"]
    lines += [
        "",
        "## Where the steps go",
        "",
        "Cumulative IDAS steps of the default simulator by simulated time:",
        "",
        "| up to t [s] | " + " | ".join(f"{p['t_end_s']:.2f}" for p in prof) + " |",
        "| --- | " + " | ".join("---:" for _ in prof) + " |",
        "| steps | " + " | ".join(str(p["steps"]) for p in prof) + " |",
        "",
        "The step rate stays about the same once the arm is extended and nearly still. The linearised "
        "model at the final state shows why: a family of lateral modes, whole mass pairs moving sideways "
        "against the tension of the activated muscles, is almost undamped (no muscle changes length to "
        "first order, so neither the force-velocity term nor the viscosity acts, and quadratic drag "
        "vanishes at small amplitude). The integrator has to follow them wherever they ring above its "
        "tolerance. The table 'Cost against arm resolution' shows the same mode at every resolution: its "
        "frequency grows in proportion to the number of segments (shorter, lighter segments under the same "
        "tension), its damping ratio falls, and the steps per period stay about the same, so the step count "
        "doubling with the number of segments is the physics of the discretised arm rather than a solver "
        "setting; damping these modes (the opt-in shear viscosity below) takes the step count down three- to "
        "eightfold and nearly removes its growth with the number of segments. Least damped modes faster than "
        "100 rad/s:",
        "",
        "| frequency [Hz] | damping ratio | largest coordinates |",
        "| ---: | ---: | --- |",
    ]
    for mode in c.get("modes", {}).get("extended_arm", []):
        coords = ", ".join(mode["largest_coordinates"])
        lines.append(f"| {mode['frequency_Hz']:.0f} | {mode['damping_ratio']:.4f} | {coords} |")
    lines += shear_section(data)
    lines.append("")
    return "\n".join(lines)


def shear_section(data: dict[str, Any]) -> list[str]:
    """The opt-in shear viscosity's tables (``MuscleParameters.shear_viscosity``)."""
    c = data["cases"]
    shear = c.get("shear_viscosity")
    if not shear:
        return []
    seg = c["segments"]
    lines = [
        "",
        "## Opt-in: shear viscosity",
        "",
        "`muscle.shear_viscosity = alpha_s` adds a dashpot along both diagonals of every compartment "
        "(docs/model.md, 'Shear viscosity'): it damps the lateral modes above at first order. It is a model "
        "change, off by default. The default simulator at default tolerances, each row timed with its runs "
        "interleaved with the faithful model's at the same resolution (so that both see the same machine "
        "load); error against the changed model's own reference; model change: distance of its reference "
        "from the faithful model's, the largest over the reach and at the end:",
        "",
        "| alpha_s [N s/m^2] | segments | wall [s] | steps | cost / previous row | faithful model [s] | "
        "speed-up over faithful | error / L | model change, largest / L | model change, at the end / L |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    prev: dict[str, float] = {}
    for key, r in shear.items():
        alpha_s, n = key.split("/")
        faithful = r.get("faithful_wall_time_s", seg[n]["nonlinear"]["wall_time_s"])
        ratio = f"{r['wall_time_s'] / prev[alpha_s]:.2f}" if alpha_s in prev else ""
        lines.append(
            f"| {alpha_s} | {n} | {r['wall_time_s']:.3f} | {r['steps']} | {ratio} | {faithful:.3f} | "
            f"{faithful / r['wall_time_s']:.1f}x | {r['error_over_L']:.1e} | {r['model_change_max_over_L']:.1e} | "
            f"{r['model_change_final_over_L']:.1e} |"
        )
        prev[alpha_s] = r["wall_time_s"]
    metrics = c.get("shear_viscosity_metrics", {})
    if metrics:
        values = sorted(metrics, key=float)
        lines += [
            "",
            "The paper's measures of the standard reach (`octo_casadi.analysis.reach_metrics`, on each model's "
            "reference run):",
            "",
            "| measure | unit | " + " | ".join("faithful" if v == "0" else f"alpha_s = {v}" for v in values) + " |",
            "| --- | --- | " + " | ".join("---:" for _ in values) + " |",
        ]
        for key, (label, unit, fmt) in METRICS.items():
            scale = 1e3 if unit == "mJ" else 1.0
            cells = ["-" if metrics[v].get(key) is None else fmt.format(scale * metrics[v][key]) for v in values]
            lines.append(f"| {label} | {unit} | " + " | ".join(cells) + " |")
    standard = c.get("shear_viscosity_standard", {})
    if "matched_accuracy" in standard:
        m, b = standard["matched_accuracy"], standard["baseline_rk23"]
        lines += [
            "",
            f"Standard reach with alpha_s = {SHEAR_STANDARD:g} N s/m^2 against its own RK23 baseline (the NumPy "
            "oracle has the same element), at the cheapest screened tolerances at least as accurate as that "
            "baseline (same screen as 'At matched accuracy'):",
            "",
            "| method | rtol | atol [m] | velocity time scale [s] | wall [s] | steps | rhs evals | error / L | "
            "speed-up |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
            f"| baseline_rk23 | 1e-06 | 1e-08 | - | {b['wall_time_s']:.3f} | - | {b['rhs_evaluations']} | "
            f"{b['error_over_L']:.1e} | 1x |",
            f"| idas ({m['settings_meeting_accuracy']} of {m['settings_screened']} settings accurate enough) | "
            f"{m['rtol']:.0e} | {m['atol']:.0e} | {m['velocity_time_scale']:g} | {m['wall_time_s']:.3f} | "
            f"{m['steps']} | {m['rhs_evaluations']} | {m['error_over_L']:.1e} | {m['speedup_vs_baseline']:.0f}x |",
        ]
    return lines


# ------------------------------------------------------------------ the process as a user feels it
OCTO_ARM = [sys.executable, "-m", "octo_casadi.cli"]
"""``octo-arm`` as a fresh process (the console script runs the same ``main``)."""
PROCESS_SEGMENTS = (20, 40)
PROCESS_SEGMENTS_QUICK = (4,)
SWEEP_POINTS, SWEEP_POINTS_QUICK = 64, 8
PROCESS_TARGETS = {
    "import_ratio": 3.0,
    "cached_overhead_s": 1.0,
    "cold_s": 6.0,
    "cold_over_vm_s": 2.0,
    "sweep_efficiency": 0.7,
    "optimize_cold_s": 30.0,
    "optimize_warm_s": 5.0,
    "curve_warm_s": 60.0,
}
"""Issue targets of the process section (seconds, or ratios)."""


def _timed(cmd: list[str], env: dict[str, str], timeout: float = 3600.0) -> tuple[float, str]:
    """Wall time [s] of a fresh process, and its stdout (it must succeed)."""
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr[-1500:]}")
    return wall, proc.stdout + proc.stderr


def _integration_time(output: str) -> float:
    """The 'wall time' line of ``octo-arm simulate`` (integration only) [s]."""
    for line in output.splitlines():
        if line.strip().startswith("wall time"):
            return float(line.split()[2])
    raise RuntimeError(f"no wall time in the output of octo-arm simulate:\n{output[-1500:]}")


def _wait_for_library(cache: Path, deadline_s: float) -> float:
    """Seconds until a background build's record appears in ``cache`` (inf if it does not)."""
    start = time.perf_counter()
    while not list(cache.glob("*.json")):
        if time.perf_counter() - start > deadline_s:
            return float("inf")
        time.sleep(0.5)
    while list(cache.glob(".job-*")):  # the builder removes its job when the library is in place
        time.sleep(0.2)
    return time.perf_counter() - start


def process_costs(path: Path | None, quick: bool, repeats: int = 3) -> dict[str, Any]:
    """``--process``: what a user waits for, whole processes included (issue 20's targets)."""
    import shutil
    import tempfile

    segments = PROCESS_SEGMENTS_QUICK if quick else PROCESS_SEGMENTS
    out: dict[str, Any] = {"machine": machine(), "quick": quick, "repeats": repeats}
    scratch = Path(tempfile.mkdtemp(prefix="octo-bench-"))
    env = {**os.environ, "OCTO_CASADI_CACHE": str(scratch / "warm")}
    # byte code cached as an installed package has it (PYTHONDONTWRITEBYTECODE made every process compile ~60 modules)
    env = {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = str(scratch / "pyc")
    try:
        # import time, interleaved so that the machine's load hits both alike
        oc_t, ca_t = [], []
        for _ in range(max(repeats, 3) + 2):
            oc_t.append(_timed([sys.executable, "-c", "import octo_casadi"], env)[0])
            ca_t.append(_timed([sys.executable, "-c", "import casadi"], env)[0])
        out["import"] = {
            "octo_casadi_s": min(oc_t),
            "casadi_s": min(ca_t),
            "ratio": min(oc_t) / min(ca_t),
            "command": 'python -c "import octo_casadi" against python -c "import casadi" (minimum of each)',
        }
        for n in tqdm(segments, desc="process: simulate", unit="resolution"):
            base = [*OCTO_ARM, "simulate", "--segments", str(n), "--no-progress"]
            row: dict[str, Any] = {}
            _timed([*base, "--backend", "compiled"], env)  # warm the cache
            cached = [_timed(base, env) for _ in range(repeats)]
            walls = [w for w, _ in cached]
            integ = [_integration_time(o) for _, o in cached]
            k = int(np.argsort(walls)[len(walls) // 2])
            row["cached"] = {"whole_s": walls[k], "integration_s": integ[k], "overhead_s": walls[k] - integ[k]}
            row["vm_whole_s"] = statistics.median(_timed([*base, "--backend", "vm"], env)[0] for _ in range(repeats))
            cold_env = {**env, "OCTO_CASADI_CACHE": str(scratch / f"cold-{n}")}
            wall, output = _timed(base, cold_env)
            row["cold"] = {"whole_s": wall, "ran_on": "vm" if "; vm)" in output else "compiled"}
            row["cold"]["library_ready_after_s"] = _wait_for_library(scratch / f"cold-{n}", 1800)
            wall, output = _timed(base, cold_env)
            row["cold"]["next_run_whole_s"] = wall
            row["cold"]["next_run_from_cache"] = "from cache" in output
            eager_env = {**env, "OCTO_CASADI_CACHE": str(scratch / f"eager-{n}")}
            row["eager_compiled_cold_s"] = _timed([*base, "--backend", "compiled"], eager_env)[0]
            out[f"simulate/{n}"] = row
            _put(path, "process", out)
        out["sweep"] = sweep_throughput(segments[0], SWEEP_POINTS_QUICK if quick else SWEEP_POINTS, scratch, env)
        _put(path, "process", out)
        if not quick:
            opt = [*OCTO_ARM, "optimize", "--target-time", "0.8"]
            cold_env = {**env, "OCTO_CASADI_CACHE": str(scratch / "optimize")}
            out["optimize"] = {"cold_s": _timed(opt, cold_env)[0], "warm_s": _timed(opt, cold_env)[0]}
            curve = [*OCTO_ARM, "amplitude-curve", "--from", "0.6", "--to", "1.4", "--points", "12"]
            curve += ["--no-progress", "--out", str(scratch / "curve.csv")]
            out["amplitude_curve"] = {"points": 12, "warm_s": _timed(curve, cold_env)[0]}
            _put(path, "process", out)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return out


def sweep_throughput(n: int, points: int, scratch: Path, env: dict[str, str]) -> dict[str, Any]:
    """Runs per second of a ``points``-point sweep on all cores against cores / one run's integration time."""
    from octo_casadi.config import RunConfig
    from octo_casadi.sweep import SweepPoint, SweepSpec, run_sweep

    os.environ["OCTO_CASADI_CACHE"] = env["OCTO_CASADI_CACHE"]
    params = arm("nonlinear", n)
    options = oc.SolverOptions(backend="compiled" if find_compiler() else "vm")
    sim = oc.Simulator(params, oc.TravellingWave(), options)
    single = statistics.median(sim.run().stats["wall_time"] for _ in range(3))
    cores = os.cpu_count() or 1
    values = np.linspace(0.55, 0.7, points)
    spec = SweepSpec(
        base=RunConfig(arm=params, solver=options),
        points=tuple(SweepPoint.from_dict({"activation.ac_a": float(v)}) for v in values),
        output_dir=scratch / f"sweep-{n}",
        save_trajectories=False,
        backend=options.backend,
    )
    start = time.perf_counter()
    run_sweep(spec, workers=cores, progress=False)
    wall = time.perf_counter() - start
    ideal = cores / single
    return {
        "segments": n,
        "points": points,
        "cores": cores,
        "single_integration_s": single,
        "sweep_wall_s": wall,
        "runs_per_s": points / wall,
        "ideal_runs_per_s": ideal,
        "efficiency": points / wall / ideal,
    }


def _put(path: Path | None, case: str, value: dict[str, Any]) -> None:
    """Store one separately measured case in the JSON at ``path`` (atomically; others kept)."""
    if path is None:
        return
    data = json.loads(path.read_text()) if path.is_file() else {"machine": machine(), "cases": {}}
    data["cases"][case] = value
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(data, indent=2, default=float)))


def process_targets(p: dict[str, Any]) -> list[str]:
    """Target rows of the process section, if it was measured."""
    if not p:
        return []
    t = PROCESS_TARGETS
    rows = []

    def row(name: str, value: str, ok: bool) -> None:
        rows.append(f"| {name} | {value} | {'yes' if ok else 'no'} |")

    imp = p["import"]
    row(
        f"`import octo_casadi` <= {t['import_ratio']:g} x `import casadi`",
        f"{imp['ratio']:.2f}x ({imp['octo_casadi_s']:.2f} s against {imp['casadi_s']:.2f} s)",
        imp["ratio"] <= t["import_ratio"],
    )
    for key in sorted((k for k in p if k.startswith("simulate/")), key=lambda k: int(k.split("/")[1])):
        n, r = key.split("/")[1], p[key]
        c = r["cached"]
        row(
            f"cached `octo-arm simulate`, {n} segments: whole process <= integration + {t['cached_overhead_s']:g} s",
            f"{c['whole_s']:.2f} s = {c['integration_s']:.2f} s + {c['overhead_s']:.2f} s",
            c["overhead_s"] <= t["cached_overhead_s"],
        )
        cold = r["cold"]
        limit = min(t["cold_s"], r["vm_whole_s"] + t["cold_over_vm_s"])
        row(
            f"cold first run (empty cache), {n} segments: <= {t['cold_s']:g} s and <= the VM's "
            f"+ {t['cold_over_vm_s']:g} s",
            f"{cold['whole_s']:.2f} s (VM {r['vm_whole_s']:.2f} s; eager compile {r['eager_compiled_cold_s']:.1f} s)",
            cold["whole_s"] <= limit,
        )
    sw = p.get("sweep")
    if sw:
        row(
            f"{sw['points']}-point sweep on {sw['cores']} cores >= {t['sweep_efficiency']:.0%} of cores / one run",
            f"{sw['efficiency']:.0%} ({sw['runs_per_s']:.2f} against {sw['ideal_runs_per_s']:.2f} runs/s, "
            f"{sw['segments']} segments)",
            sw["efficiency"] >= t["sweep_efficiency"],
        )
    if "optimize" in p:
        o = p["optimize"]
        row(
            f"`octo-arm optimize --target-time 0.8` cold <= {t['optimize_cold_s']:g} s",
            f"{o['cold_s']:.1f} s",
            o["cold_s"] <= t["optimize_cold_s"],
        )
        row(
            f"... warm <= {t['optimize_warm_s']:g} s",
            f"{o['warm_s']:.1f} s",
            o["warm_s"] <= t["optimize_warm_s"],
        )
    if "amplitude_curve" in p:
        a = p["amplitude_curve"]
        row(
            f"{a['points']}-point amplitude curve, warm <= {t['curve_warm_s']:g} s",
            f"{a['warm_s']:.1f} s",
            a["warm_s"] <= t["curve_warm_s"],
        )
    return rows


def process_section(data: dict[str, Any]) -> list[str]:
    """The tables of ``--process``, if it was run."""
    p = data["cases"].get("process")
    if not p:
        return []
    lines = [
        "",
        "## The process as a user feels it",
        "",
        f"Measured by `python scripts/benchmark.py --process{' --quick' if p['quick'] else ''}` "
        f"({p['machine']['date']}): fresh processes, whole wall time, imports and model building included. "
        "Cold: an empty `OCTO_CASADI_CACHE`, the default backend 'auto' (the run uses the virtual machine while "
        "the library compiles in the background); eager: `--backend compiled` with an empty cache (the "
        "command line's default before 'auto'). Library ready: seconds after the cold run ended until the "
        f"background build's library was in the cache. Load: `import casadi` took {p['import']['casadi_s']:.2f} s "
        "in this run (0.17 s on the idle machine of issue 20), so the absolute times here are that much slower "
        "than on an idle machine; the ratios are measured in the same run.",
        "",
        "| segments | cached: whole [s] | integration [s] | VM whole [s] | cold whole [s] | library ready [s] "
        "| next run [s] | eager compile, whole [s] |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for key in sorted((k for k in p if k.startswith("simulate/")), key=lambda k: int(k.split("/")[1])):
        r = p[key]
        c = r["cold"]
        lines.append(
            f"| {key.split('/')[1]} | {r['cached']['whole_s']:.2f} | {r['cached']['integration_s']:.2f} | "
            f"{r['vm_whole_s']:.2f} | {c['whole_s']:.2f} ({c['ran_on']}) | {c['library_ready_after_s']:.0f} | "
            f"{c['next_run_whole_s']:.2f}{' (from cache)' if c['next_run_from_cache'] else ''} | "
            f"{r['eager_compiled_cold_s']:.1f} |"
        )
    lines += ["", f"Import: {p['import']['command']}.", ""]
    return lines


# ------------------------------------------------------------------ where compile time goes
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
            _put(path, "compile", out)
        # what the Jacobian's flags cost at run time: the standard reach on each library, runs interleaved
        out["run_time"] = flag_run_cost(segments[0], scratch, quick, repeats)
        _put(path, "compile", out)
    return out


def flag_run_cost(n: int, scratch: Path, quick: bool, repeats: int) -> dict[str, Any]:
    """The standard reach at ``n`` segments on libraries whose Jacobian is compiled -O0 (ours) and -O1:
    median wall time and CPU time inside the residual and Jacobian calls (IDAS's statistics)."""
    from octo_casadi import codegen

    sims = {}
    os.environ["OCTO_CASADI_CACHE"] = str(scratch / f"run-{n}")
    for label, flags in (("jacobian -O0 (ours)", ("-O0",)), ("jacobian -O1", ("-O1",))):
        codegen.JACOBIAN_FLAGS = flags
        try:
            opts = oc.SolverOptions(backend="compiled", duration=0.6 if quick else 1.5)
            sims[label] = oc.Simulator(arm("nonlinear", n), oc.TravellingWave(), opts)
        finally:
            codegen.JACOBIAN_FLAGS = ("-O0",)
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
        text = markdown(saved, f"`{_shown(args.render)}`")
        out = args.markdown or ROOT / "docs" / "performance.md"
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
    text = markdown(data, f"`{_shown(args.out)}`" if args.out is not None else "its own measurements (no JSON saved)")
    if args.markdown is not None:
        atomic_write(args.markdown, lambda tmp: Path(tmp).write_text(text))
    print(text)


if __name__ == "__main__":
    sys.exit(run_guarded("benchmark", main))
