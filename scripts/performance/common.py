"""What every section of the benchmark shares: the machine, the arms, the error against a reference,
the paper's method (RK23 on the NumPy model), and the JSON the results are written to."""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import scipy
from scipy.integrate import solve_ivp

import octo_casadi as oc
from octo_casadi.analysis import modes
from octo_casadi.baseline import NumpyArm
from octo_casadi.codegen import find_compiler
from octo_casadi.trajectory import atomic_write, package_version

ROOT = Path(__file__).resolve().parents[2]

SEPARATE_CASES = ("instructions", "baseline_segments", "process", "compile")
"""Cases measured only by their own option, kept by a new run of the full benchmark."""
STATE_ORDERS = ("model", "nested_dissection")
"""SolverOptions.state_order values compared against resolution."""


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


def lightly_damped_modes(traj: oc.Trajectory, level: float, count: int = 6) -> list[dict[str, Any]]:
    """The least damped fast modes of the arm at a run's final state (``octo_casadi.analysis.modes``)."""
    return [asdict(mode) for mode in modes.lightly_damped_modes(traj, level, count=count)]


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


def put_case(path: Path | None, case: str, value: dict[str, Any]) -> None:
    """Store one separately measured case in the JSON at ``path`` (atomically; others kept)."""
    if path is None:
        return
    data = json.loads(path.read_text()) if path.is_file() else {"machine": machine(), "cases": {}}
    data["cases"][case] = value
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(data, indent=2, default=float)))


def shown_path(path: Path) -> str:
    """A path as the docs show it: relative to the repository when inside it."""
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)
