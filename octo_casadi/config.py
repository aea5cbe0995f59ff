"""Run configuration from TOML files: the arm, the command and the solver in one place.

A config file has up to these tables, each mapping onto one parameter dataclass (unknown
tables or keys are errors)::

    [geometry]        # GeometryParameters, e.g. n_segments = 40
    [environment]     # EnvironmentParameters
    [muscle]          # MuscleParameters (model = "linear", longitudinal_to_transverse = 2.0)
    [muscle.nonlinear]
    [muscle.linear]
    [drag]            # DragParameters
    [constraint]      # ConstraintParameters
    [initial_shape]   # InitialShapeParameters
    [perturbation]    # PerturbationParameters (kind = "pulse", force_y = 0.02, start = 0.2, ...)
    [activation]      # WaveParameters (ac_a, ac_t, profile, beta, i0, termination_*)
    [solver]          # SolverOptions (solver, duration, rtol, atol, ...)
    [optimize]        # AmplitudeOptions (threshold, ac_t_ratio, bounds, IPOPT tol, ...), for octo-arm optimize
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .parameters import (
    AmplitudeOptions,
    ArmParameters,
    ParameterError,
    SolverOptions,
    WaveParameters,
    parameters_from_dict,
)

__all__ = ["ConfigError", "RunConfig", "load_config"]

ARM_SECTIONS = ("geometry", "environment", "muscle", "drag", "constraint", "initial_shape", "perturbation")
SECTIONS = ARM_SECTIONS + ("activation", "solver", "optimize")


class ConfigError(ParameterError):
    """A configuration file is missing, unreadable, or has unknown or invalid entries."""


@dataclass(frozen=True)
class RunConfig:
    """Everything one simulation needs."""

    arm: ArmParameters = field(default_factory=ArmParameters)
    wave: WaveParameters = field(default_factory=WaveParameters)
    solver: SolverOptions = field(default_factory=SolverOptions)
    optimize: AmplitudeOptions = field(default_factory=AmplitudeOptions)


def config_from_dict(data: dict[str, Any], where: str = "config") -> RunConfig:
    """Build a :class:`RunConfig` from nested mappings (as read from TOML)."""
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"{where}: unknown table(s) [{'], ['.join(unknown)}]; allowed: {', '.join(SECTIONS)}")
    for name, value in data.items():
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: '{name}' must be a table like [{name}], got {value!r}")
    try:
        arm = parameters_from_dict(ArmParameters, {k: data[k] for k in ARM_SECTIONS if k in data})
        wave = parameters_from_dict(WaveParameters, data.get("activation"), "activation")
        solver = parameters_from_dict(SolverOptions, data.get("solver"), "solver")
        optimize = parameters_from_dict(AmplitudeOptions, data.get("optimize"), "optimize")
    except ParameterError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return RunConfig(arm=arm, wave=wave, solver=solver, optimize=optimize)


def read_toml(path: str | os.PathLike, kind: str = "config") -> dict[str, Any]:
    """The tables of a TOML file; ConfigError naming the ``kind`` of file if missing or invalid."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{kind} file {str(path)!r} {'is not a file' if path.exists() else 'does not exist'}")
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{kind} file {str(path)!r} is not valid TOML: {exc}") from None


def load_config(path: str | os.PathLike) -> RunConfig:
    """Read a TOML run configuration; errors name the file and the offending entry."""
    return config_from_dict(read_toml(path), where=str(path))
