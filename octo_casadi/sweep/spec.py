"""What a sweep is: its points (overrides by dotted name) over a base configuration, read from
a sweep file, and its result (the rows of the summary)."""

from __future__ import annotations

import itertools
import json
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..codegen import BACKENDS
from ..config import SECTIONS, ConfigError, RunConfig, config_from_dict, read_toml
from ..parameters import ParameterError
from ..trajectory import check_output_directory
from .keys import config_to_dict, run_key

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


def apply_overrides(base: RunConfig, overrides: dict[str, Any]) -> RunConfig:
    """A new configuration with dotted-name overrides applied and validated."""
    return overrides_applied(config_to_dict(base), overrides)


def overrides_applied(data: dict[str, Any], overrides: dict[str, Any]) -> RunConfig:
    """:func:`apply_overrides` on a configuration as :func:`config_to_dict` gives it (which stays as it is:
    the tables on each override's path are copied)."""
    data = dict(data)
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
            node[part] = dict(node[part])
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


def rows_as_array(rows: list[dict[str, Any]], name: str) -> np.ndarray:
    """One column of the summary as a float array (None -> NaN)."""
    return np.array([np.nan if r.get(name) is None else float(r[name]) for r in rows])
