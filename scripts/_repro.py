"""Shared helpers of the reproduction scripts (scripts/reproduce_*.py): paths, options, output, measures.

Not part of the package: the scripts import it from their own directory.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

import octo_casadi as oc  # noqa: E402
from octo_casadi.analysis import bend_point, centreline_length, straightness, turning_angles  # noqa: E402
from octo_casadi.cli import positive_int  # noqa: E402
from octo_casadi.config import RunConfig  # noqa: E402
from octo_casadi.plotting import save_figure  # noqa: E402
from octo_casadi.trajectory import atomic_write, check_output_directory, json_clean  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIG_DIR = ROOT / "docs" / "figures" / "reproduction"
JSON_DIR = ROOT / "docs" / "reproduction"
SWEEP_DIR = ROOT / "out" / "reproduction"


class _Parser(argparse.ArgumentParser):
    """Refuses output directories that cannot be written as soon as it parses, before any work."""

    def parse_known_args(self, args=None, namespace=None):
        parsed, rest = super().parse_known_args(args, namespace)
        for name in ("fig_dir", "json_dir", "sweep_dir"):
            check_output_directory(getattr(parsed, name), "--" + name.replace("_", "-"))
        return parsed, rest


def parser(description: str) -> argparse.ArgumentParser:
    p = _Parser(description=description)
    p.add_argument("--quick", action="store_true", help="CI-sized variant: fewer segments, points and seconds")
    p.add_argument("--workers", type=positive_int, default=2, help="sweep processes (default 2)")
    p.add_argument("--fig-dir", type=Path, default=FIG_DIR, help=f"where figures go (default {FIG_DIR})")
    p.add_argument("--json-dir", type=Path, default=JSON_DIR, help=f"where the numbers go (default {JSON_DIR})")
    p.add_argument("--sweep-dir", type=Path, default=SWEEP_DIR, help=f"sweep results (default {SWEEP_DIR})")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def write_json(directory: Path, name: str, data: dict[str, Any], quick: bool) -> Path:
    """Write ``data`` (plus provenance) atomically to ``directory/name[_quick].json``."""
    stem = name + ("_quick" if quick else "")
    payload = {
        "experiment": name,
        "quick": quick,
        "created": time.strftime("%Y-%m-%d %H:%M:%S"),
        "python": platform.python_version(),
        **data,
    }
    path = Path(directory) / f"{stem}.json"
    path.parent.mkdir(parents=True, exist_ok=True)

    def write(tmp: str) -> None:
        Path(tmp).write_text(json.dumps(json_clean(payload), indent=2) + "\n")

    return atomic_write(path, write)


def save(fig, directory: Path, name: str, quick: bool) -> str:
    """Save a figure as PNG, ``_quick`` appended for quick runs; returns the path relative to the repo."""
    import matplotlib.pyplot as plt

    path = Path(directory) / f"{name}{'_quick' if quick else ''}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path)
    plt.close(fig)
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def arm(n_segments: int = 20, *, model: str = "nonlinear", **drag: float) -> oc.ArmParameters:
    a = oc.ArmParameters()
    a = a.replace(geometry=a.geometry.replace(n_segments=n_segments), muscle=a.muscle.replace(model=model))
    if drag:
        a = a.replace(drag=a.drag.replace(**drag))
    return a


def run_config(n_segments: int, duration: float, backend: str = "auto", **wave: Any) -> RunConfig:
    return RunConfig(
        arm=arm(n_segments),
        wave=oc.WaveParameters(**wave),
        solver=oc.SolverOptions(duration=duration, backend=backend),
    )


def tip_angle(traj: oc.Trajectory) -> np.ndarray:
    """Orientation of the last segment of the centre line [rad], unwrapped over time."""
    c = traj.centreline
    d = c[:, -1] - c[:, -2]
    return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))


def dorsal_turning(traj: oc.Trajectory, frame: int = -1) -> float:
    """Total turning of the centre line in frame ``frame`` [rad], positive when it curves towards its dorsal side.

    The side is measured, not assumed: the sign of the cross product of the centre-line tangent
    with the ventral-to-dorsal vector, averaged over the segments.
    """
    phi = float(np.sum(turning_angles(traj)[frame]))
    c = traj.centreline[frame]
    tangent = np.diff(c, axis=0)
    across = (traj.dorsal[frame] - traj.ventral[frame])[:-1] + (traj.dorsal[frame] - traj.ventral[frame])[1:]
    side = np.sign(np.sum(tangent[:, 0] * across[:, 1] - tangent[:, 1] * across[:, 0]))
    return phi * float(side)


def velocity_phases(bend) -> dict[str, Any]:
    """The three phases of a bend's V_tan profile (Y05 Fig. 7C, 8).

    Phase 1: from the start to the lowest V_tan before the peak (the end of the initial
    decrease); phase 2: the rise to the peak (``bend_point``'s peak velocity); phase 3: from the
    peak to the disappearance. ``phase3_end_ratio`` = mean V_tan over the last quarter of phase 3
    over the peak (1: plateau; small: a large decrease); ``phase3_mean_ratio`` the same over all of phase 3.
    """
    idx = np.flatnonzero(bend.present & np.isfinite(bend.velocity))
    out: dict[str, Any] = {"peak_velocity": bend.peak_velocity, "peak_time": bend.peak_velocity_time}
    if idx.size < 4 or bend.peak_velocity is None:
        return out
    v, t = bend.velocity[idx], bend.t[idx]
    k_peak = int(np.flatnonzero(t == bend.peak_velocity_time)[0])
    k_min = int(np.argmin(v[: k_peak + 1]))
    tail = v[k_peak:]
    q = max(1, len(tail) // 4)
    out.update(
        initial_velocity=float(v[0]),
        phase1_min_velocity=float(v[k_min]),
        phase1_end_time=float(t[k_min]),
        phase1_decrease=float(v[0] - v[k_min]),
        phase2_rise=float(bend.peak_velocity - v[k_min]),
        phase2_monotonic_fraction=float(np.mean(np.diff(v[k_min : k_peak + 1]) >= 0)) if k_peak > k_min else None,
        phase3_duration=float(t[-1] - t[k_peak]),
        phase3_mean_ratio=float(np.mean(tail) / bend.peak_velocity),
        phase3_end_ratio=float(np.mean(tail[-q:]) / bend.peak_velocity),
        disappear_time=bend.disappear_time,
    )
    return out


def reach_summary(traj: oc.Trajectory) -> dict[str, Any]:
    """Bend, shape and timing measures of one run."""
    bend = bend_point(traj)
    length = centreline_length(traj)
    s = straightness(traj)
    return {
        "status": traj.status,
        "n_segments": traj.n_segments,
        "extension_time": oc.extension_time(traj),
        "straightness_final": float(s[-1]),
        "final_length": float(length[-1]),
        "bend_path_deviation": bend.path_deviation(),
        "bend_start_fraction": bend.start_fraction,
        "bend_end_fraction": bend.end_fraction,
        **velocity_phases(bend),
        "wall_time": traj.stats.get("wall_time"),
        "steps": traj.stats.get("steps"),
    }


def sweep(
    args, name: str, base: RunConfig, points: list[dict[str, Any]]
) -> list[tuple[dict[str, Any], dict[str, Any], oc.Trajectory | None]]:
    """Run ``points`` over ``base`` with :func:`octo_casadi.sweep.run_sweep` (resumable) under the sweep dir.

    Returns (overrides, summary row, trajectory or None if missing) in the order of ``points``.
    The directory name carries ``_quick`` so quick and full results sit side by side (a sweep
    directory refuses a second base configuration).
    """
    from octo_casadi.sweep import SweepPoint, SweepSpec, run_sweep

    directory = Path(args.sweep_dir) / (name + ("_quick" if args.quick else ""))
    points_ = tuple(SweepPoint.from_dict(p) for p in points)
    spec = SweepSpec(base, points_, directory, save_trajectories=True, backend=base.solver.backend)
    result = run_sweep(spec, workers=args.workers, progress=not args.no_progress)
    if result.interrupted:
        raise KeyboardInterrupt(f"sweep {name} interrupted; run again to resume ({directory})")
    rows = {r["key"]: r for r in result.rows}
    out = []
    for p in points:
        key = SweepPoint.from_dict(p).key_for(base)
        npz = directory / "runs" / f"{key}.npz"
        out.append((p, rows.get(key, {}), oc.Trajectory.load(npz) if npz.is_file() else None))
    return out
