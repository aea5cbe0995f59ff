"""``octo-arm simulate``: one reach (default: the paper's standard reach) with a summary,
optionally writing the trajectory (``--out RUN.npz``) and a snapshot figure (``--plot FILE``)."""

from __future__ import annotations

import argparse
import sys

from ..codegen import deferred_builds
from ..config import RunConfig
from ..integration.interrupt import partial_path
from ..model.activation import TravellingWave
from ..parameters import ParameterError
from ..simulate import SimulationInterrupted, simulate
from .guard import EXIT_SOLVER_FAILURE
from .settings import run_config

__all__ = ["MAX_SNAPSHOTS", "check_snapshots", "simulate_command"]

MAX_SNAPSHOTS = 1000
"""The most frames one arm figure draws (our choice: more are not told apart)."""


def _shown(value: int) -> str:
    """An integer as an error message shows it: in full unless it has more than 30 digits."""
    return str(value) if abs(value) < 10**30 else f"an integer of {len(str(abs(value)))} digits"


def check_snapshots(count: int) -> None:
    if not 1 <= count <= MAX_SNAPSHOTS:
        raise ParameterError(
            f"--snapshots = {_shown(count)} is out of range: use an integer >= 1 and <= {MAX_SNAPSHOTS}"
        )


def simulate_command(args: argparse.Namespace) -> int:
    check_snapshots(args.snapshots)
    if args.plot:
        from ..plotting import figure_format

        figure_format(args.plot)  # refuse an unknown image type before simulating
    cfg = run_config(args)
    try:
        with deferred_builds():  # 'auto' on a cold cache: the build starts once the run is done, not beside it
            traj = simulate(cfg.arm, _activation(args, cfg), cfg.solver, progress=not args.no_progress)
    except SimulationInterrupted as interrupted:
        raise KeyboardInterrupt(_keep_interrupted(interrupted, args.out)) from None
    print(f"octo-arm simulate: {traj.summary()}")
    if args.out:
        path = traj.to_csv(args.out) if args.out.lower().endswith(".csv") else traj.save(args.out)
        print(f"  trajectory        {path}{' (partial)' if not traj.success else ''}")
    if args.plot:
        from ..plotting import plot_snapshots, save_figure

        save_figure(plot_snapshots(traj, args.snapshots), args.plot)
        print(f"  figure            {args.plot}")
    for warning in traj.warnings:
        print(f"octo-arm: warning: {warning}", file=sys.stderr)
    if not traj.success:
        print(f"octo-arm: solver failure: {traj.message}", file=sys.stderr)
        return EXIT_SOLVER_FAILURE
    return 0


def _activation(args: argparse.Namespace, cfg: RunConfig):
    """The wave of the configuration, or the field of --activation-file."""
    if getattr(args, "activation_file", None) is None:
        return TravellingWave(cfg.wave)
    from ..model.activation import PiecewiseConstantActivation
    from ..optimal_control.task import load_field

    t_grid, a = load_field(args.activation_file)
    if a.shape[1] != cfg.arm.geometry.n_segments:
        raise ParameterError(
            f"--activation-file = {args.activation_file!r} has {a.shape[1]} columns: use one per segment "
            f"({cfg.arm.geometry.n_segments}; --segments sets the arm)"
        )
    return PiecewiseConstantActivation(t_grid[:-1], a)


def _keep_interrupted(interrupted: SimulationInterrupted, out: str | None) -> str:
    """Write an interrupted run's finished pieces beside ``out`` (never over it); say where."""
    traj = interrupted.trajectory
    if len(traj.t) < 2:
        at = traj.metadata["stats"].get("interrupted_at", 0.0)
        return f"at t = {at:.6g} s, before the first output time; nothing written"
    if out is None:
        return f"the trajectory up to t = {traj.t[-1]:.6g} s is not written (no --out)"
    partial = traj.save(partial_path(out, ".npz"))
    return f"the trajectory up to t = {traj.t[-1]:.6g} s is in {partial}; {out} is unchanged"
