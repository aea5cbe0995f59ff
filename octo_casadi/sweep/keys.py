"""The run keys of a sweep: a hash of a point's whole resolved configuration (without the
backend), and the keys of older sweep directories, kept to resume them."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import TYPE_CHECKING, Any

from ..config import RunConfig
from ..parameters import ADDED_LATER, with_added_later

if TYPE_CHECKING:
    from .spec import SweepPoint


def run_key(cfg: RunConfig) -> str:
    """The file name of a run's results: a hash of its whole configuration (what a simulation
    uses: arm, activation, solver) except the backend, which is how it is computed, not what.
    Parameters of :data:`~octo_casadi.parameters.ADDED_LATER` at their earlier value are left
    out, so adding a parameter to octo_casadi keeps today's keys."""
    return key_of(identity(config_to_dict(cfg)))


def identity(config: dict[str, Any]) -> dict[str, Any]:
    """A configuration (as :func:`config_to_dict` or a run record gives it) without the backend."""
    solver = config.get("solver")
    if not isinstance(solver, dict) or "backend" not in solver:
        return config
    return {**config, "solver": {k: v for k, v in solver.items() if k != "backend"}}


def key_of(resolved: dict[str, Any]) -> str:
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


def legacy_key(point: SweepPoint) -> str:
    """The key of sweep directories written before keys hashed the whole configuration (the
    overrides only); kept to resume them."""
    text = json.dumps(point.overrides, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def config_to_dict(cfg: RunConfig) -> dict[str, Any]:
    arm = dataclasses.asdict(cfg.arm)
    return {**arm, "activation": dataclasses.asdict(cfg.wave), "solver": dataclasses.asdict(cfg.solver)}


def comparable(config: Any) -> Any:
    """A stored or resolved configuration as plain JSON with the parameters added later filled in."""
    data = json.loads(json.dumps(config, sort_keys=True, default=str))
    return with_added_later(data) if isinstance(data, dict) else data
