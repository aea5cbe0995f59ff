"""``octo-arm optimize --target-time T``: the minimal amplitude that extends the arm by T (IPOPT,
verified on plain simulations; exit status 3 when the target is not reachable), and
``octo-arm amplitude-curve --from T0 --to T1 --points K --out CURVE.csv``: that amplitude over
a range of target times, resumable (see :mod:`octo_casadi.optimal_control`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..optimal_control.curve import CurveFileError, curve_summary, target_times
from ..parameters import ParameterError
from .guard import EXIT_SOLVER_FAILURE, interrupted_status
from .settings import amplitude_setup, chosen_backend, flags_named

__all__ = ["amplitude_curve_command", "optimize_command"]


def optimize_command(args: argparse.Namespace) -> int:
    import json

    from ..optimal_control import minimal_amplitude
    from ..trajectory import atomic_write

    cfg, target, options = amplitude_setup(args)
    result = minimal_amplitude(target, solver_options=cfg.solver, options=options, backend=chosen_backend(args, cfg))
    print(
        f"octo-arm optimize: {cfg.arm.muscle.model} muscles, {cfg.arm.geometry.n_segments} segments, "
        + result.summary(ac_t_optimised=args.free_ac_t)
    )
    if args.json:
        body = json.dumps(result.to_dict(), indent=1)
        atomic_write(args.json, lambda tmp: open(tmp, "w").write(body))
        print(f"  result            {args.json}")
    if args.out and result.trajectory is not None:
        print(f"  trajectory        {result.trajectory.save(args.out)}")
    elif args.out:
        print(f"  trajectory        none ({result.status}: no verified optimum), {args.out} not written")
    if result.status in ("optimal", "passive"):
        return 0
    print(f"octo-arm: {result.status}: {result.message}", file=sys.stderr)
    return 3 if result.status == "infeasible" else EXIT_SOLVER_FAILURE


def amplitude_curve_command(args: argparse.Namespace) -> int:
    from ..optimal_control import amplitude_curve

    with flags_named(points="--points", t_from="--from", t_to="--to"):
        times = target_times(args.t_from, args.t_to, args.points)
    if args.plot:
        from ..plotting import figure_format

        figure_format(args.plot)
    if args.compare and not args.plot:
        raise ParameterError("--compare needs --plot FILE.png (it adds a curve to the figure)")
    compared = _compared_curve(args.compare) if args.compare else None  # read it before computing
    cfg, target, options = amplitude_setup(args)
    try:
        results = amplitude_curve(
            times,
            target,
            solver_options=cfg.solver,
            options=options,
            backend=chosen_backend(args, cfg),
            out=args.out,
            progress=not args.no_progress,
        )
    except KeyboardInterrupt:
        kept = (
            f"every finished point is kept in {args.out} (and {args.out}.json)"
            if Path(args.out).exists()
            else "no point had finished"
        )
        print(f"octo-arm: interrupted; {kept}; run the same command again to resume", file=sys.stderr)
        return interrupted_status()
    rows = [r if isinstance(r, dict) else r.to_dict() for r in results]
    print(f"octo-arm amplitude-curve: {len(rows)} points, table {args.out} (and {args.out}.json)")
    print(curve_summary(rows))
    if args.plot:
        from ..plotting import plot_amplitude_curve, save_figure

        other = None
        if compared is not None:
            other = compared["points"]
            if not compared["settings"].get("free_ac_t") and args.free_ac_t:
                rows, other = other, rows
        save_figure(plot_amplitude_curve(rows, other), args.plot)
        print(f"  figure {args.plot}")
    return 0 if all(r["status"] in ("optimal", "passive", "infeasible") for r in rows) else EXIT_SOLVER_FAILURE


def _compared_curve(path: str) -> dict:
    from ..optimal_control import load_curve

    try:
        return load_curve(Path(path).with_name(Path(path).name + ".json"))
    except CurveFileError as exc:
        raise ParameterError(f"--compare = {path!r}: {exc}") from None
