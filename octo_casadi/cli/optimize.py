"""``octo-arm optimize --target-time T``: the minimal amplitude that extends the arm by T (IPOPT,
verified on plain simulations; exit status 3 when the target is not reachable), and
``octo-arm amplitude-curve --from T0 --to T1 --points K --out CURVE.csv``: that amplitude over
a range of target times, resumable (see :mod:`octo_casadi.optimal_control`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..optimal_control.curve import CurveFileError
from ..parameters import ParameterError
from .guard import EXIT_SOLVER_FAILURE, interrupted_status
from .saved_runs import fmt
from .settings import amplitude_setup, chosen_backend
from .simulate import shown

__all__ = ["MAX_CURVE_POINTS", "amplitude_curve_command", "optimize_command"]

MAX_CURVE_POINTS = 10_000
"""The most target times of one amplitude curve (our choice: an optimisation each, minutes apiece)."""


def optimize_command(args: argparse.Namespace) -> int:
    import json

    from ..optimal_control import minimal_amplitude
    from ..trajectory import atomic_write

    cfg, options = amplitude_setup(args)
    result = minimal_amplitude(
        args.target_time,
        cfg.arm,
        cfg.wave,
        ac_t=args.ac_t,
        free_ac_t=args.free_ac_t,
        solver_options=cfg.solver,
        options=options,
        backend=chosen_backend(args, cfg),
    )
    print(
        f"octo-arm optimize: {cfg.arm.muscle.model} muscles, {cfg.arm.geometry.n_segments} segments, "
        f"target time {args.target_time:g} s, straightness >= {options.threshold:g}"
    )
    print(f"  status            {result.status}")
    print(f"  ac_a              {fmt(result.ac_a, '.5g', none='-')}")
    print(f"  ac_t              {result.ac_t:.4g} s{' (optimised)' if args.free_ac_t else ''}")
    print(f"  extended at       {fmt(result.extension_time, '.3f', ' s')} (verified on a plain simulation)")
    if result.verification.get("bisection_ac_a") is not None:
        print(f"  bisection ac_a    {result.verification['bisection_ac_a']:.5g}")
    print(f"  IPOPT             {result.ipopt_status or '-'}, {result.iterations} iterations")
    print(f"  wall time         {result.wall_time:.1f} s")
    print(f"  {result.message}")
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
    import numpy as np

    from ..optimal_control import amplitude_curve

    if not 1 <= args.points <= MAX_CURVE_POINTS:
        raise ParameterError(
            f"--points = {shown(args.points)} is out of range: use an integer >= 1 and <= {MAX_CURVE_POINTS}"
        )
    for flag, value in (("--from", args.t_from), ("--to", args.t_to)):
        if not 0 < value <= 60:
            raise ParameterError(f"{flag} = {value:g} is out of range: use a target time in (0, 60] s")
    if args.t_to < args.t_from:
        raise ParameterError(f"--to = {args.t_to:g} is out of range: use a time >= --from = {args.t_from:g} s")
    if args.plot:
        from ..plotting import figure_format

        figure_format(args.plot)
    if args.compare and not args.plot:
        raise ParameterError("--compare needs --plot FILE.png (it adds a curve to the figure)")
    compared = _compared_curve(args.compare) if args.compare else None  # read it before computing
    cfg, options = amplitude_setup(args)
    times = np.linspace(args.t_from, args.t_to, args.points)
    try:
        results = amplitude_curve(
            times,
            cfg.arm,
            cfg.wave,
            ac_t=args.ac_t,
            free_ac_t=args.free_ac_t,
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
    for r in rows:
        a = "-" if r["ac_a"] is None else f"{r['ac_a']:.4f}"
        print(f"  T* {r['target_time']:.3f} s  {r['status']:<13} ac_a {a}  ac_t {r['ac_t']:.3f} s")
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
