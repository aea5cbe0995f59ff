"""One point in a worker process: the process's simulators (reused across points of one model),
run_point (the worker entry point, importable by Dask) and the summary metrics of a run."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

from ..analysis import centreline_length, extension_time, straightness
from ..codegen import CompilerError, find_cached
from ..config import RunConfig, config_from_dict
from ..trajectory import Trajectory, atomic_write
from .keys import config_to_dict, identity, key_of
from .spec import overrides_applied


def summarize(traj: Trajectory) -> dict[str, Any]:
    """The summary metrics of one run (the columns of summary.csv)."""
    ext = extension_time(traj)
    return {
        "status": traj.status,
        "extension_time": ext,
        "straightness_final": float(straightness(traj)[-1]),
        "final_length": float(centreline_length(traj)[-1]),
        "max_area_drift": traj.area_drift(),
        "steps": traj.stats.get("steps"),
        "wall_time": traj.stats.get("wall_time"),
    }


_SIMULATORS: dict[Any, tuple[Any, float]] = {}
"""This process's simulators (and when each was built, time.monotonic()), by model configuration."""

SIMULATORS_BUILT = 0
"""How many simulators this process has built (each run record notes it, with the process id)."""

RECHECK_CACHE_S = 10.0
"""A worker whose 'auto' simulator runs on the virtual machine (no compiled library yet) looks for
the library the background build makes after this many seconds [s] (our choice: a rebuild on the
virtual machine costs a few tenths of a second, a compiled run saves about as much per point)."""


def _simulator_for(cfg: RunConfig):
    from time import monotonic

    from ..model.activation import TravellingWave
    from ..simulate import Simulator

    global SIMULATORS_BUILT
    wave = TravellingWave(cfg.wave)
    key = (cfg.arm, wave.structure(), cfg.solver)
    held = _SIMULATORS.get(key)
    if held is not None and held[0].compiled is None and held[0].compile_source is not None:
        if monotonic() - held[1] > RECHECK_CACHE_S:  # 'auto' on the virtual machine: is the library ready?
            if _library_ready(held[0].compile_source):
                held = None
            else:
                held = _SIMULATORS[key] = (held[0], monotonic())
    if held is None:
        if len(_SIMULATORS) > 32:
            _SIMULATORS.clear()
        held = _SIMULATORS[key] = (Simulator(cfg.arm, wave, cfg.solver), monotonic())
        SIMULATORS_BUILT += 1
    return held[0], wave


def _library_ready(fn) -> bool:
    """True if the compiled library of ``fn`` is in the cache (an unusable cache: False)."""
    try:
        return find_cached(fn) is not None
    except CompilerError:
        return False


_BASES: dict[str, dict[str, Any]] = {}
"""This process's base configurations by their JSON text, each complete (as config_to_dict gives it):
every point of a sweep parses and validates its base once per worker, not once per point."""


def _complete(base: dict[str, Any]) -> dict[str, Any]:
    """``base`` with every field (config_from_dict's defaults filled in), to apply a point's overrides to
    (:func:`overrides_applied` leaves it as it is)."""
    text = json.dumps(base, sort_keys=True, default=str)
    if text not in _BASES:
        if len(_BASES) > 32:
            _BASES.clear()
        _BASES[text] = config_to_dict(config_from_dict(base))
    return _BASES[text]


def run_point(
    base: dict[str, Any], overrides: dict[str, Any], directory: str, save_trajectory: bool, backend: str = "auto"
) -> dict[str, Any]:
    """Run one point on ``backend`` and write its results (worker entry point; importable by Dask)."""
    cfg = overrides_applied(_complete(base), overrides)
    cfg = dataclasses.replace(cfg, solver=cfg.solver.replace(backend=backend))
    resolved = identity(config_to_dict(cfg))
    key = key_of(resolved)  # run_key(cfg)
    sim, wave = _simulator_for(cfg)
    traj = sim.run(wave)
    row = {"key": key, **overrides, **summarize(traj), "message": traj.message}
    runs = Path(directory) / "runs"
    worker = {"pid": os.getpid(), "simulators_built": SIMULATORS_BUILT, "backend": traj.stats.get("backend")}
    record = {"overrides": overrides, "config": resolved, "row": row, "worker": worker}
    if save_trajectory:
        record["npz_bytes"] = traj.save(runs / f"{key}.npz").stat().st_size

    text = json.dumps(record, default=float)  # one string: json.dump would encode in Python, piece by piece

    def write(tmp: str) -> None:
        with open(tmp, "w") as fh:
            fh.write(text)

    atomic_write(runs / f"{key}.json", write)  # written last: marks the point done
    return row
