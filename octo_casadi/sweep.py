"""Parameter sweeps: many simulations, in parallel, resumable, with a summary table.

A sweep is a base run configuration plus a list of points, each a set of overrides with
dotted names (``"activation.ac_t"``, ``"drag.c_per"``, ``"muscle.longitudinal_to_transverse"``,
``"solver.rtol"``, ...). Points come from a grid (the Cartesian product of value lists) and/or
an explicit list. Each point runs once: its summary (``runs/<key>.json``) and, if asked, its
trajectory (``runs/<key>.npz``) are written atomically the moment it finishes, so an
interrupted sweep loses nothing and the next call resumes with the points not yet done. The
summary of all points goes to ``summary.csv``. ``<key>`` hashes the point's whole resolved
configuration (base and overrides), so a run is only ever taken for a point with exactly its
parameters; a sweep holds an exclusive lock on its output directory while it runs
(``.sweep.lock``), so two sweeps never write into one directory at once.

Workers reuse one built :class:`~octo_casadi.simulate.Simulator` for every point that shares
the arm, the command's structure and the solver options (e.g. a sweep over ac_a and ac_t
builds one integrator per worker). Points run on the compiled model when it is cached and
otherwise on CasADi's virtual machine while it compiles in the background (backend 'auto',
:attr:`SweepSpec.backend`); the backend is an execution choice like the worker count, not part
of a point's identity: it changes results only by the integrator's rounding, and a sweep
directory resumes whichever backend its runs used. Points run on a local process pool (all cores by
default) or on a Dask cluster (``client=`` a ``dask.distributed.Client`` or a scheduler
address; needs the ``dask`` extra).

Sweep file (TOML)::

    [base.geometry]          # any table of a run config, under [base]
    n_segments = 20
    [base.solver]
    duration = 1.5

    [grid]                   # Cartesian product
    "activation.ac_t" = [0.6, 0.8, 1.0]
    "activation.ac_a" = [0.5, 0.625]

    [[points]]               # and/or explicit points
    "drag.c_tan" = 0.0

    [output]
    dir = "sweep_out"
    save_trajectories = true
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import multiprocessing
import os
import signal
import sys
import threading
import zipfile
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
from filelock import FileLock, Timeout
from tqdm import tqdm

from .analysis import centreline_length, extension_time, straightness
from .codegen import BACKENDS, CompilerError, find_cached
from .config import SECTIONS, ConfigError, RunConfig, config_from_dict, read_toml
from .parameters import ADDED_LATER, ParameterError, with_added_later
from .trajectory import Trajectory, atomic_write, check_output_directory

__all__ = [
    "SweepPoint",
    "SweepSpec",
    "SweepResult",
    "apply_overrides",
    "load_sweep",
    "run_key",
    "run_sweep",
    "summarize",
]

SUMMARY_FIELDS = (
    "status",
    "extension_time",
    "straightness_final",
    "final_length",
    "max_area_drift",
    "steps",
    "wall_time",
)


@dataclass(frozen=True)
class SweepPoint:
    """One simulation of a sweep: overrides of the base configuration by dotted name."""

    overrides: tuple[tuple[str, Any], ...]

    @classmethod
    def from_dict(cls, overrides: dict[str, Any]) -> SweepPoint:
        return cls(tuple(sorted(overrides.items())))

    def key_for(self, base: RunConfig) -> str:
        """Stable identifier of this point over ``base`` (file name of its results): a hash of the
        whole resolved configuration, so equal parameters (``1`` and ``1.0``) share a key and a
        point of another base never does."""
        return run_key(apply_overrides(base, self.as_dict()))

    def as_dict(self) -> dict[str, Any]:
        return dict(self.overrides)


def run_key(cfg: RunConfig) -> str:
    """The file name of a run's results: a hash of its whole configuration (what a simulation
    uses: arm, activation, solver) except the backend, which is how it is computed, not what.
    Parameters of :data:`~octo_casadi.parameters.ADDED_LATER` at their earlier value are left
    out, so adding a parameter to octo_casadi keeps today's keys."""
    return _key_of(_identity(_config_to_dict(cfg)))


def _identity(config: dict[str, Any]) -> dict[str, Any]:
    """A configuration (as :func:`_config_to_dict` or a run record gives it) without the backend."""
    solver = config.get("solver")
    if not isinstance(solver, dict) or "backend" not in solver:
        return config
    return {**config, "solver": {k: v for k, v in solver.items() if k != "backend"}}


def _key_of(resolved: dict[str, Any]) -> str:
    data = json.loads(json.dumps(resolved, default=str))
    for dotted, earlier in ADDED_LATER.items():
        *path, name = dotted.split(".")  # a section, or a nested table such as muscle.nonlinear
        table: Any = data
        for section in path:
            table = table.get(section) if isinstance(table, dict) else None
        if isinstance(table, dict) and table.get(name, earlier) == earlier:
            table.pop(name, None)
    text = json.dumps(data, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _legacy_key(point: SweepPoint) -> str:
    """The key of sweep directories written before keys hashed the whole configuration (the
    overrides only); kept to resume them."""
    text = json.dumps(point.overrides, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class SweepSpec:
    """A base configuration, the points to run, and where results go."""

    base: RunConfig
    points: tuple[SweepPoint, ...]
    output_dir: Path
    save_trajectories: bool = True
    backend: str = "auto"
    """What the points run on (SolverOptions.backend: 'auto', 'compiled' or 'vm'), whatever the
    base's solver options say: an execution choice, like the worker count, not part of a point's
    identity. A sweep file's ``[base.solver] backend`` sets it."""

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ParameterError(f"backend = {self.backend!r} is not allowed: use one of {', '.join(BACKENDS)}")


@dataclass
class SweepResult:
    """Rows of the summary (one per finished point, in the spec's order) and bookkeeping."""

    rows: list[dict[str, Any]]
    computed: list[str] = field(default_factory=list)
    """Keys of the points computed in this call (the others were found on disk)."""
    summary_path: Path | None = None
    interrupted: bool = False

    def summary(self, n_points: int) -> str:
        """One line for the command line: how many of the sweep's ``n_points`` are done, computed now
        or found on disk, how many failed, and where the summary table is."""
        failed = sum(1 for r in self.rows if r.get("status") != "success")
        return (
            f"{len(self.rows)} of {n_points} points done ({len(self.computed)} computed now, "
            f"{len(self.rows) - len(self.computed)} found on disk), {failed} failed; summary {self.summary_path}"
        )


SWEEP_SECTIONS = tuple(s for s in SECTIONS if s != "optimize")


def _config_to_dict(cfg: RunConfig) -> dict[str, Any]:
    arm = dataclasses.asdict(cfg.arm)
    return {**arm, "activation": dataclasses.asdict(cfg.wave), "solver": dataclasses.asdict(cfg.solver)}


def apply_overrides(base: RunConfig, overrides: dict[str, Any]) -> RunConfig:
    """A new configuration with dotted-name overrides applied and validated."""
    data = _config_to_dict(base)
    for name, value in overrides.items():
        parts = name.split(".")
        if parts[0] == "optimize":
            raise ConfigError(f"sweep parameter {name!r}: a sweep runs simulations and does not use [optimize]")
        if name == "solver.backend":
            raise ConfigError(
                f"sweep parameter {name!r}: the backend is how a sweep runs, not a parameter of its points; "
                "set it once in [base.solver] (or SweepSpec.backend)"
            )
        if parts[0] not in SWEEP_SECTIONS or len(parts) < 2:
            raise ConfigError(
                f"sweep parameter {name!r} is unknown: use <table>.<field> with a table of {SWEEP_SECTIONS}"
            )
        node = data
        for part in parts[:-1]:
            if not isinstance(node.get(part), dict):
                raise ConfigError(f"sweep parameter {name!r} is unknown: {part!r} is not a table")
            node = node[part]
        if parts[-1] not in node:
            raise ConfigError(f"sweep parameter {name!r} is unknown: allowed fields {', '.join(sorted(node))}")
        node[parts[-1]] = value
    return config_from_dict(data, where="sweep point " + json.dumps(overrides, default=str))


def grid_points(grid: dict[str, Iterable[Any]]) -> list[SweepPoint]:
    """The Cartesian product of value lists, as sweep points."""
    names = list(grid)
    values = [list(grid[n]) for n in names]
    return [SweepPoint.from_dict(dict(zip(names, combo, strict=True))) for combo in itertools.product(*values)]


MAX_POINTS = 100_000
"""The most points a sweep takes (our choice: at a second each, more than a day on one core;
checked before the points are built, so a grid of 1e8 points is refused at once)."""


def load_sweep(path: str | os.PathLike, output_dir: str | os.PathLike | None = None) -> SweepSpec:
    """Read a sweep file (see the module docstring); every point is validated up front."""
    path = Path(path)
    data = read_toml(path, "sweep")
    unknown = sorted(set(data) - {"base", "grid", "points", "output"})
    if unknown:
        raise ConfigError(f"{path}: unknown table(s) {unknown}; allowed: base, grid, points, output")
    if "optimize" in data.get("base", {}):
        raise ConfigError(f"{path}: [base.optimize] is not used by a sweep, which runs simulations; remove it")
    base = config_from_dict(data.get("base", {}), where=f"{path} [base]")
    grid = data.get("grid", {})
    for name, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{path} [grid]: {name!r} must be a non-empty list of values, got {values!r}")
    listed = data.get("points", [])
    if not isinstance(listed, list) or not all(isinstance(item, dict) for item in listed):
        raise ConfigError(f"{path}: 'points' must be an array of tables, each written [[points]]; got {listed!r}")
    sizes = [len(v) for v in grid.values()]
    count = math.prod(sizes) + len(listed) if grid else len(listed)
    if count > MAX_POINTS:
        raise ConfigError(
            f"{path}: the sweep has {count:,} points ([grid] {' x '.join(map(str, sizes)) or '-'} and "
            f"{len(listed)} [[points]]); a sweep takes at most {MAX_POINTS:,}: split it into several"
        )
    points = grid_points(grid) if grid else []
    for item in listed:
        points.append(SweepPoint.from_dict(item))
    if not points:
        points = [SweepPoint(())]
    out = data.get("output", {})
    bad = sorted(set(out) - {"dir", "save_trajectories"})
    if bad:
        raise ConfigError(f"{path} [output]: unknown key(s) {bad}; allowed: dir, save_trajectories")
    if "dir" in out and not (isinstance(out["dir"], str) and out["dir"]):
        raise ConfigError(f"{path} [output]: dir = {out['dir']!r} is not allowed: use a directory path (a string)")
    if not isinstance(out.get("save_trajectories", True), bool):
        raise ConfigError(
            f"{path} [output]: save_trajectories = {out['save_trajectories']!r} is not allowed: use true or false"
        )
    unique: dict[str, SweepPoint] = {}
    for p in points:  # fail now, not in a worker an hour later; equal once resolved (1 and 1.0) is one point
        unique.setdefault(run_key(apply_overrides(base, p.as_dict())), p)
    points = list(unique.values())
    if output_dir is None:
        directory = path.parent / out.get("dir", path.stem + "_out")
        check_output_directory(directory, f"{path} [output] dir")  # --out is checked by the CLI
    else:
        directory = Path(output_dir)
    backend = data.get("base", {}).get("solver", {}).get("backend", "auto")  # validated with the base
    return SweepSpec(base, tuple(points), directory, out.get("save_trajectories", True), backend)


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


# ------------------------------------------------------------------ worker side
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

    from .model.activation import TravellingWave
    from .simulate import Simulator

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


def run_point(
    base: dict[str, Any], overrides: dict[str, Any], directory: str, save_trajectory: bool, backend: str = "auto"
) -> dict[str, Any]:
    """Run one point on ``backend`` and write its results (worker entry point; importable by Dask)."""
    cfg = apply_overrides(config_from_dict(base), overrides)
    cfg = dataclasses.replace(cfg, solver=cfg.solver.replace(backend=backend))
    key = run_key(cfg)
    sim, wave = _simulator_for(cfg)
    traj = sim.run(wave)
    row = {"key": key, **overrides, **summarize(traj), "message": traj.message}
    runs = Path(directory) / "runs"
    worker = {"pid": os.getpid(), "simulators_built": SIMULATORS_BUILT, "backend": traj.stats.get("backend")}
    record = {"overrides": overrides, "config": _identity(_config_to_dict(cfg)), "row": row, "worker": worker}
    if save_trajectory:
        record["npz_bytes"] = traj.save(runs / f"{key}.npz").stat().st_size

    def write(tmp: str) -> None:
        with open(tmp, "w") as fh:
            json.dump(record, fh, default=float)

    atomic_write(runs / f"{key}.json", write)  # written last: marks the point done
    return row


# ------------------------------------------------------------------ driver side
def _comparable(config: Any) -> Any:
    """A stored or resolved configuration as plain JSON with the parameters added later filled in."""
    data = json.loads(json.dumps(config, sort_keys=True, default=str))
    return with_added_later(data) if isinstance(data, dict) else data


def _finished(directory: Path, key: str, resolved: Any, need_trajectory: bool) -> dict[str, Any] | None:
    """The summary row of the run ``key`` if it is complete on disk and was computed with the
    configuration ``resolved`` (as :func:`_comparable` gives it), else None (it is to be computed).

    A record that is not a JSON object with a row, that belongs to another configuration, or whose
    trajectory is missing or not of the size recorded (truncated) is not taken as finished."""
    runs = directory / "runs"
    try:
        record = json.loads((runs / f"{key}.json").read_text())
    except (OSError, ValueError):  # missing, unreadable, or not JSON
        return None
    if not isinstance(record, dict) or not isinstance(record.get("row"), dict):
        return None
    if "config" in record and _comparable(_identity(record["config"])) != resolved:
        return None
    if need_trajectory and not _trajectory_complete(runs / f"{key}.npz", record.get("npz_bytes")):
        return None
    return record["row"]


def _trajectory_complete(path: Path, size: Any) -> bool:
    """True if ``path`` is there and of the recorded size (or, for records without one, an intact zip)."""
    try:
        if isinstance(size, int) and not isinstance(size, bool):
            return path.stat().st_size == size
        with zipfile.ZipFile(path):  # a truncated archive has lost its central directory
            return True
    except (OSError, zipfile.BadZipFile):
        return False


MANIFEST_KEYS = "resolved configuration without the backend"
"""What the run keys of a sweep directory hash (recorded in sweep.json as "keys"); directories
without the entry were written when keys hashed the overrides only, and those with
:data:`KEYS_WITH_BACKEND` when they hashed the backend too."""

KEYS_WITH_BACKEND = "resolved configuration"
"""The "keys" of sweep directories written when run keys and the base hashed the backend as well."""


def _claim_directory(directory: Path, base: dict[str, Any]) -> str | None:
    """Record the base configuration the runs in ``directory`` belong to; refuse another one.

    Called with the directory's lock held. Returns how an older directory's run keys were made,
    "overrides" (they hashed the overrides only) or the base's backend (they hashed it too), so
    that its runs are renamed to today's keys as the points are met; None for today's keys.
    """
    manifest = directory / "sweep.json"
    base = _identity(base)
    wanted = json.loads(json.dumps({"base": base, "keys": MANIFEST_KEYS}, sort_keys=True, default=str))
    if manifest.is_file():
        try:
            held = json.loads(manifest.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{manifest} is not a sweep manifest ({exc}); use another output directory") from None
        if not isinstance(held, dict) or not isinstance(held.get("base"), dict):
            raise ConfigError(
                f"{manifest} is not a sweep manifest (a JSON object with a 'base' table; found "
                f"{type(held.get('base') if isinstance(held, dict) else held).__name__}); its runs are kept: "
                "use another output directory ([output] dir or --out)"
            )
        held_base = with_added_later(_identity(held["base"]))
        if held_base != wanted["base"]:
            changed = sorted(_differences(held_base, wanted["base"]))
            raise ConfigError(
                f"{directory} holds the runs of a sweep with another base configuration (differs in "
                f"{', '.join(changed[:6])}{', ...' if len(changed) > 6 else ''}); its results are kept: "
                "give this sweep another output directory ([output] dir or --out)"
            )
        if held.get("keys") == MANIFEST_KEYS:
            return None
        if held.get("keys") == KEYS_WITH_BACKEND:
            return str(held["base"].get("solver", {}).get("backend", "vm"))
        return "overrides"
    if (directory / "runs").is_dir() and any((directory / "runs").glob("[!.]*.json")):
        raise ConfigError(
            f"{directory} holds sweep runs without a record of their base configuration ({manifest.name}); "
            "its results are kept: give this sweep another output directory ([output] dir or --out)"
        )
    (directory / "runs").mkdir(parents=True, exist_ok=True)
    body = json.dumps(wanted, indent=1, sort_keys=True)
    atomic_write(manifest, lambda tmp: Path(tmp).write_text(body))
    return None


def _adopt_legacy_run(runs: Path, old: str, new: str) -> None:
    """Rename the run ``old`` (a key of the overrides only) to ``new`` (its whole configuration's
    key): trajectory first, record last, so an interruption leaves something the next call finishes."""
    if (runs / f"{new}.json").exists() or not (runs / f"{old}.json").exists():
        return
    try:
        record = json.loads((runs / f"{old}.json").read_text())
    except (OSError, ValueError):
        return
    if not isinstance(record, dict) or not isinstance(record.get("row"), dict):
        return
    if (runs / f"{old}.npz").exists():
        os.replace(runs / f"{old}.npz", runs / f"{new}.npz")
    record["row"]["key"] = new
    body = json.dumps(record, default=float)
    atomic_write(runs / f"{new}.json", lambda tmp: Path(tmp).write_text(body))
    (runs / f"{old}.json").unlink()


@contextmanager
def _directory_lock(directory: Path) -> Iterator[None]:
    """Hold ``directory``'s exclusive sweep lock for the block; refuse at once if another sweep holds it."""
    directory.mkdir(parents=True, exist_ok=True)
    lock = FileLock(directory / LOCK_NAME)
    try:
        lock.acquire(timeout=0)
    except Timeout:
        raise ConfigError(
            f"{directory} is in use by another sweep (it holds {directory / LOCK_NAME}): wait for it to "
            "finish, or give this sweep another output directory ([output] dir or --out)"
        ) from None
    try:
        yield
    finally:
        lock.release()


LOCK_NAME = ".sweep.lock"
"""The lock file a running sweep holds in its output directory (an OS lock: released when the
process ends, however it ends)."""


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted names at which two nested dicts differ."""
    if not (isinstance(a, dict) and isinstance(b, dict)):
        return [prefix or "(everything)"] if a != b else []
    out: list[str] = []
    for k in sorted(set(a) | set(b)):
        out += _differences(a.get(k), b.get(k), f"{prefix}.{k}" if prefix else k)
    return out


def _write_summary(directory: Path, rows: list[dict[str, Any]], names: list[str]) -> Path:
    columns = ["key", *names, *SUMMARY_FIELDS, "message"]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in columns})

    def write(tmp: str) -> None:
        Path(tmp).write_text(buf.getvalue())

    return atomic_write(directory / "summary.csv", write)


SCHEDULER_TIMEOUT = "20s"
"""How long to wait for a Dask scheduler to answer before giving up (our choice)."""


def _dask_client(client: Any):
    try:
        from dask.distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the optional extra
        raise ConfigError(
            "a Dask scheduler was requested but dask.distributed is not installed: pip install 'octo_casadi[dask]'"
        ) from exc
    if isinstance(client, Client):
        return client, False
    try:
        return Client(client, timeout=SCHEDULER_TIMEOUT), True
    except (ValueError, TypeError, OSError) as exc:  # a malformed address, or no scheduler answering there
        raise ConfigError(
            f"scheduler = {client!r} cannot be reached: {exc}; use a running Dask scheduler's address "
            "such as 'tcp://host:8786', or a dask.distributed.Client"
        ) from None


def run_sweep(
    spec: SweepSpec,
    *,
    workers: int | None = None,
    client: Any = None,
    progress: bool = True,
) -> SweepResult:
    """Run every point not already finished in ``spec.output_dir``; return the summary.

    Parameters
    ----------
    workers : processes of the local pool (default: all cores); 1 runs in this process.
    client : a ``dask.distributed.Client`` or a scheduler address: run on that cluster instead.
    progress : show a progress bar.

    Ctrl-C stops the sweep: finished points stay on disk and in the summary, and the
    next call with the same spec resumes.
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ParameterError(f"workers = {workers!r} is out of range: use an integer >= 1, or None for all cores")
    directory = spec.output_dir
    with _directory_lock(directory):
        return _run_claimed(spec, workers, client, progress)


def _unique_points(spec: SweepSpec) -> dict[str, tuple[SweepPoint, Any]]:
    """The spec's points by key, each with its resolved configuration (as stored), duplicates dropped
    (points equal once resolved, e.g. ``1`` and ``1.0``, are one point), in the spec's order."""
    out: dict[str, tuple[SweepPoint, Any]] = {}
    for p in spec.points:
        cfg = apply_overrides(spec.base, p.as_dict())
        out.setdefault(run_key(cfg), (p, _comparable(_identity(_config_to_dict(cfg)))))
    return out


def _run_claimed(spec: SweepSpec, workers: int | None, client: Any, progress: bool) -> SweepResult:
    """:func:`run_sweep` once the output directory's lock is held."""
    directory = spec.output_dir
    base = _config_to_dict(spec.base)
    legacy = _claim_directory(directory, base)
    points = _unique_points(spec)
    if legacy is not None:
        for key, (p, _) in points.items():
            if legacy == "overrides":
                old = _legacy_key(p)
            else:  # keys that hashed the backend too
                cfg = apply_overrides(spec.base, p.as_dict())
                old = _key_of(_config_to_dict(dataclasses.replace(cfg, solver=cfg.solver.replace(backend=legacy))))
            _adopt_legacy_run(directory / "runs", old, key)
    names = sorted({name for p in spec.points for name, _ in p.overrides})
    done: dict[str, dict[str, Any]] = {}
    todo: list[str] = []
    for key, (_, resolved) in points.items():
        row = _finished(directory, key, resolved, spec.save_trajectories)
        if row is None:
            todo.append(key)
        else:
            done[key] = row
    result = SweepResult(rows=[])
    bar = tqdm(total=len(points), initial=len(done), desc="sweep", unit="run", disable=not progress)

    def finish(row: dict[str, Any]) -> None:
        done[row["key"]] = row
        result.computed.append(row["key"])
        bar.update(1)

    def crash(key: str, reason: str) -> None:
        if (row := _finished(directory, key, points[key][1], spec.save_trajectories)) is not None:
            finish(row)  # it was written before its worker died
            return
        p = points[key][0]
        crashed[key] = {"key": key, **p.as_dict(), "status": CRASHED, "message": reason}
        tqdm.write(f"sweep: point {p.as_dict()} lost: {reason}", file=sys.stderr)
        bar.update(1)

    crashed: dict[str, dict[str, Any]] = {}

    args = [(base, points[k][0].as_dict(), str(directory), spec.save_trajectories, spec.backend) for k in todo]
    try:
        if client is not None:
            dask_client, owned = _dask_client(client)
            try:
                from dask.distributed import as_completed

                futures = [dask_client.submit(run_point, *a, pure=False) for a in args]
                try:
                    for fut in as_completed(futures):
                        finish(fut.result())
                except KeyboardInterrupt:
                    dask_client.cancel(futures)
                    raise
            finally:
                if owned:
                    dask_client.close()
        elif (workers or os.cpu_count() or 1) == 1 or len(args) <= 1:
            for a in args:
                finish(run_point(*a))
        else:
            n = min(workers or os.cpu_count() or 1, len(args))
            _run_on_pool(n, dict(zip(todo, args, strict=True)), finish, crash)
    except KeyboardInterrupt:
        result.interrupted = True
    finally:
        bar.close()
        for key in todo:  # points a worker finished after the interrupt, or the client did not hear of
            if key not in done and (row := _finished(directory, key, points[key][1], spec.save_trajectories)):
                done[key] = row
                result.computed.append(key)
        result.rows = [done[k] if k in done else crashed[k] for k in points if k in done or k in crashed]
        result.summary_path = _write_summary(directory, result.rows, names)
    return result


CRASHED = "crashed"
"""Status of a point whose worker process died (or raised) while running it: it is in the summary
with the reason but not recorded as finished, so the next call computes it again."""

POOL_BROKE = (
    "the worker process pool broke while this point ran (a worker process died: killed, e.g. by the "
    "out-of-memory killer, or crashed in native code); it is not recorded as finished: run the sweep "
    "again to compute it"
)


def _run_on_pool(n: int, args: dict[str, tuple], finish, crash) -> None:
    """Run ``args`` (by key) on a process pool of ``n`` workers, at most ``n`` at a time.

    A point whose future raises is passed to ``crash`` with the reason. A worker that dies breaks
    the pool: the points then in flight are passed to ``crash`` and a new pool takes the rest, so a
    dead worker never leaves a point awaited for ever. With at most ``n`` points submitted, those in
    flight are the ones running (or starting), not a queue behind them.
    """
    pending = list(args)
    while pending:
        with _WorkerPool(n) as pool:
            flying: dict[Future, str] = {}
            broken = False
            while (pending and not broken) or flying:
                while pending and not broken and len(flying) < n:
                    try:
                        flying[pool.submit(_run_point_args, args[pending[0]])] = pending[0]
                    except BrokenProcessPool:  # a worker died since the last look: this point waits for the next pool
                        broken = True
                    else:
                        pending.pop(0)
                ready, _ = wait(flying, timeout=0.2, return_when=FIRST_COMPLETED)  # short: Ctrl-C stays prompt
                for fut in ready:
                    key = flying.pop(fut)
                    try:
                        finish(fut.result())
                    except BrokenProcessPool:
                        broken = True
                        crash(key, POOL_BROKE)
                    except Exception as exc:  # the point's own error, raised in its worker
                        crash(key, f"its worker raised {type(exc).__name__}: {exc}")


def _start_worker() -> None:
    """Initializer of a pool worker: Ctrl-C ignored (the driver handles it), and a thread lock for
    tqdm instead of the process-shared one it would create, a named semaphore that a worker killed
    on Ctrl-C could not unlink (Python's "leaked semaphore" warning at exit)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    tqdm.set_lock(threading.RLock())


class _WorkerPool:
    """A spawn process pool whose workers ignore Ctrl-C from their first instruction on, and are
    killed when the block is left by an exception (Ctrl-C), so an interrupted sweep stops at once.

    The initializer alone leaves a window: a Ctrl-C to the process group while a worker is still
    starting (importing) ends it with a traceback. The pool starts its workers in ``submit``, so
    the driver blocks SIGINT there: a worker inherits the blocked signal across the exec and holds
    any Ctrl-C pending until its initializer ignores it, while the driver receives its own as soon
    as ``submit`` returns (blocked, not ignored: a Ctrl-C in that instant is not lost). Where
    signals cannot be blocked (not POSIX), the driver ignores SIGINT in ``submit`` instead.
    """

    def __init__(self, n: int) -> None:
        self._before = {p.pid for p in multiprocessing.active_children()}
        self._executor = ProcessPoolExecutor(n, mp_context=get_context("spawn"), initializer=_start_worker)

    def __enter__(self) -> _WorkerPool:
        return self

    def submit(self, fn, *args) -> Future:
        if threading.current_thread() is not threading.main_thread():
            return self._executor.submit(fn, *args)
        if hasattr(signal, "pthread_sigmask"):
            mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            try:
                return self._executor.submit(fn, *args)
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            return self._executor.submit(fn, *args)
        finally:
            # None: a handler installed from C, which Python cannot reinstall; the default is the nearest
            signal.signal(signal.SIGINT, previous if previous is not None else signal.default_int_handler)

    def __exit__(self, kind, exc, tb) -> None:
        if kind is not None:
            for child in multiprocessing.active_children():  # this pool's workers: started after it
                if child.pid not in self._before:
                    child.kill()
        self._executor.shutdown(wait=True, cancel_futures=True)


def _run_point_args(args: tuple) -> dict[str, Any]:
    return run_point(*args)


def rows_as_array(rows: list[dict[str, Any]], name: str) -> np.ndarray:
    """One column of the summary as a float array (None -> NaN)."""
    return np.array([np.nan if r.get(name) is None else float(r[name]) for r in rows])
