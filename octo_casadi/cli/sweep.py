"""``octo-arm sweep --config SWEEP.toml``: many simulations in parallel, resumable, with a
summary line (see :mod:`octo_casadi.sweep` and docs/sweeps.md)."""

from __future__ import annotations

import argparse
import sys

from ..parameters import ParameterError
from .guard import EXIT_SOLVER_FAILURE, interrupted_status

__all__ = ["MAX_WORKERS", "sweep_command"]

MAX_WORKERS = 1024
"""The most local sweep processes the command line starts (more than the cores only adds start-up)."""


def sweep_command(args: argparse.Namespace) -> int:
    from ..sweep import load_sweep, run_sweep

    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        shown = f"an integer of {len(str(args.workers))} digits" if len(str(args.workers)) > 12 else args.workers
        raise ParameterError(f"--workers = {shown} is out of range: use an integer >= 1 and <= {MAX_WORKERS}")
    spec = load_sweep(args.config, args.out)
    todo = len(spec.points)
    result = run_sweep(spec, workers=args.workers, client=args.scheduler, progress=not args.no_progress)
    failed = sum(1 for r in result.rows if r.get("status") != "success")
    print(f"octo-arm sweep: {result.summary(todo)}")
    if result.interrupted:
        print("octo-arm: interrupted; run the same command again to resume", file=sys.stderr)
        return interrupted_status()
    return EXIT_SOLVER_FAILURE if failed else 0
