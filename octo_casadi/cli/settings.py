"""From parsed options to the library's settings: a :class:`~octo_casadi.config.RunConfig`.

The flags override the ``--config`` file, which overrides the defaults of the parameter
classes; ``octo-arm simulate`` has two defaults of its own (the backend and the pieces).
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from typing import TYPE_CHECKING

from ..config import RunConfig, load_config, read_toml
from ..parameters import AmplitudeOptions, ParameterError

if TYPE_CHECKING:
    from ..optimal_control import ReachTarget

__all__ = ["CLI_RESTART_EVERY", "amplitude_setup", "chosen_backend", "flags_named", "run_config"]

CLI_RESTART_EVERY = 0.5
"""``octo-arm simulate``'s SolverOptions.restart_every [s]: progress, and Ctrl-C keeps the finished
pieces, for some 4% more right-hand-side evaluations on the standard reach."""


def _config_sets(args: argparse.Namespace, key: str) -> bool:
    """True if the --config file's [solver] table sets ``key``."""
    if not getattr(args, "config", None):
        return False
    solver = read_toml(args.config).get("solver", {})
    return isinstance(solver, dict) and key in solver


def chosen_backend(args: argparse.Namespace, cfg: RunConfig) -> str | None:
    """The backend the user asked for (--backend or [solver] backend), None if they did not."""
    if getattr(args, "backend", None) is not None or _config_sets(args, "backend"):
        return cfg.solver.backend
    return None


def run_config(args: argparse.Namespace) -> RunConfig:
    cfg = load_config(args.config) if args.config else RunConfig()
    arm, wave, solver = cfg.arm, cfg.wave, cfg.solver
    if getattr(args, "muscle", None):
        arm = replace(arm, muscle=arm.muscle.replace(model=args.muscle))
    if getattr(args, "segments", None) is not None:
        arm = replace(arm, geometry=arm.geometry.replace(n_segments=args.segments))
    if getattr(args, "shear_viscosity", None) is not None:
        arm = replace(arm, muscle=arm.muscle.replace(shear_viscosity=args.shear_viscosity))
    wave_changes = {
        k: getattr(args, a)
        for k, a in (("ac_a", "ac_a"), ("ac_t", "ac_t"), ("profile", "profile"))
        if getattr(args, a, None) is not None
    }
    solver_changes = {
        k: getattr(args, k)
        for k in ("duration", "output_step", "solver", "rtol", "atol", "backend", "restart_every")
        if getattr(args, k, None) is not None
    }
    if getattr(args, "command", "") == "simulate":
        # the command line's own defaults, where neither an option nor the config file sets them:
        # 'auto' (compiled once cached, the virtual machine meanwhile or without a compiler), and runs in pieces
        cli_defaults = {
            "backend": lambda: "auto",
            "restart_every": lambda: CLI_RESTART_EVERY,
        }
        for key, default in cli_defaults.items():
            if key not in solver_changes and not _config_sets(args, key):
                solver_changes[key] = default()
    return RunConfig(
        arm=arm, wave=wave.replace(**wave_changes), solver=solver.replace(**solver_changes), optimize=cfg.optimize
    )


def amplitude_setup(args: argparse.Namespace) -> tuple[RunConfig, ReachTarget, AmplitudeOptions]:
    """(run config, ReachTarget, AmplitudeOptions) of ``optimize`` (T* = --target-time) or
    ``amplitude-curve`` (T* = --from; the curve replaces it with each point's)."""
    from ..optimal_control import ReachTarget  # noqa: F811 (at run time, not at import: it loads the OCP stack)

    cfg = run_config(args)
    options = cfg.optimize if args.threshold is None else cfg.optimize.replace(threshold=args.threshold)
    t_star = args.target_time if getattr(args, "target_time", None) is not None else args.t_from
    return cfg, ReachTarget(t_star, cfg.arm, cfg.wave, ac_t=args.ac_t, free_ac_t=args.free_ac_t), options


@contextmanager
def flags_named(**flags: str) -> Iterator[None]:
    """Within the block, the library's :class:`ParameterError` names the command line's flags:
    ``flags_named(t_from="--from")`` turns "t_from = 0 is out of range" into "--from = 0 is ..."."""
    try:
        yield
    except ParameterError as exc:
        message = str(exc)
        for name, flag in flags.items():
            message = message.replace(f"{name} = ", f"{flag} = ")
        if message == str(exc):
            raise
        raise ParameterError(message) from None
