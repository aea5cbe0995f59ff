"""``octo-arm free-form --target-time T``: the least-effort free-form activation for a task
(hold, rest or point), certified (see docs/optimal_control.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..parameters import ParameterError
from ..trajectory import check_output_file
from .guard import EXIT_SOLVER_FAILURE
from .settings import flags_named

__all__ = ["free_form_command", "ipopt_option"]


def ipopt_option(text: str) -> tuple[str, int | float | str]:
    """'OPTION=VALUE' of ``--ipopt`` as (option, value): an integer, else a number, else the text."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip() or not value.strip():
        raise ParameterError(f"--ipopt = {text!r} is not allowed: use OPTION=VALUE, e.g. mu_strategy=adaptive")
    value = value.strip()
    for kind in (int, float):
        try:
            return key.strip(), kind(value)
        except ValueError:
            pass
    return key.strip(), value


def free_form_command(args: argparse.Namespace) -> int:
    import json
    import math

    import numpy as np

    from ..optimal_control.free_form_task import (
        MAX_WORKERS,
        START_KINDS,
        FreeFormFailure,
        arm_variant,
        checked_ipopt_options,
        solve_task,
    )
    from ..optimal_control.task import ControlGrid, Task, load_field, resample_segments, save_field
    from ..parameters import ArmParameters
    from ..trajectory import atomic_write

    starts = tuple(s.strip() for s in args.starts.split(",") if s.strip())
    bad = [s for s in starts if s not in START_KINDS]
    if bad or not (starts or args.start_field):
        raise ParameterError(
            f"--starts = {args.starts!r} is not allowed: use a comma list of {', '.join(START_KINDS)} "
            "(it may be empty with --start-field)"
        )
    for name in ("target_time", "hold", "tolerance", "threshold", "target_x", "target_y"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise ParameterError(f"--{name.replace('_', '-')} = {value!r} is not finite: use a number")
    workers = len(starts) + (args.start_field is not None) if args.workers is None else args.workers
    if workers > MAX_WORKERS:
        raise ParameterError(f"--workers = {workers} is out of range: use an integer >= 1 and <= {MAX_WORKERS}")
    if args.task == "point" and (args.target_x is None or args.target_y is None):
        raise ParameterError("--task point needs --target-x and --target-y [m]")
    if args.task != "point" and (args.target_x is not None or args.target_y is not None):
        raise ParameterError(f"--target-x/--target-y are for --task point, not --task {args.task}")
    if args.hessian_refresh > 1 and args.method != "single-shooting":
        raise ParameterError(
            f"--hessian-refresh = {args.hessian_refresh} is for --method single-shooting only: use 1 with {args.method}"
        )
    tol = args.hessian_secant_tol
    if tol is not None and not (math.isfinite(tol) and tol > 0):
        raise ParameterError(f"--hessian-secant-tol = {tol!r} is out of range: use a number > 0")
    if tol is not None and args.hessian_refresh == 1:
        raise ParameterError(
            f"--hessian-secant-tol = {tol} needs --hessian-refresh R > 1 (with 1 every Hessian is exact)"
        )
    if args.checkpoint is not None and Path(args.checkpoint).exists() and not Path(args.checkpoint).is_dir():
        raise ParameterError(f"--checkpoint = {args.checkpoint!r} is a file: give a directory")
    if args.field is not None:
        for other in ("json", "out"):
            if getattr(args, other) is not None and Path(getattr(args, other)).resolve() == Path(args.field).resolve():
                raise ParameterError(f"--field = {args.field!r} is the output --{other}: use another path")
        check_output_file(args.field, "--field")
    try:
        task = Task(
            args.task,
            args.target_time,
            hold=args.hold,
            threshold=args.threshold,
            target=None if args.target_x is None else (args.target_x, args.target_y),
            tolerance=args.tolerance,
        )
    except ParameterError as exc:
        raise ParameterError(f"--{str(exc).split(' ')[0].replace('_', '-')}: {exc}") from None
    arm = ArmParameters()
    arm = arm.replace(geometry=arm.geometry.replace(n_segments=args.segments))
    if args.shear_viscosity is not None:
        with flags_named(**{"MuscleParameters.shear_viscosity": "--shear-viscosity"}):
            arm = arm.replace(muscle=arm.muscle.replace(shear_viscosity=args.shear_viscosity))
    try:
        ipopt_options = checked_ipopt_options(dict(ipopt_option(text) for text in args.ipopt))
    except ParameterError as exc:
        raise ParameterError(f"--ipopt: {exc}" if not str(exc).startswith("--ipopt") else str(exc)) from None
    start_fields = {}
    if args.start_field is not None:
        t_file, a_file = load_field(args.start_field)
        t_grid = ControlGrid(args.intervals).times(task)
        if t_file.shape != t_grid.shape or not np.allclose(t_file, t_grid, rtol=0, atol=1e-9):
            raise ParameterError(
                f"--start-field = {args.start_field!r} has switch times {np.round(t_file, 6).tolist()} s: "
                f"use a field on this task's grid, {np.round(t_grid, 6).tolist()} s "
                "(--target-time, --hold, --intervals)"
            )
        if a_file.shape[1] != args.segments:
            print(f"  start 'file': {a_file.shape[1]} segments carried over to {args.segments} along the arm")
            a_file = resample_segments(a_file, args.segments)
        start_fields["file"] = a_file
    arm_text = arm_variant(arm)["description"]
    names = ",".join((*starts, *start_fields))
    print(f"octo-arm free-form: {arm_text}, {task.describe()}, {args.method}, starts {names}")
    try:
        result = solve_task(
            task,
            arm,
            method=args.method,
            grid=ControlGrid(args.intervals),
            mesh=args.mesh,
            starts=starts,
            max_iter=args.max_iter,
            check_mesh=not args.no_mesh_check,
            progress=not args.no_progress,
            continuation=args.continuation,
            workers=workers,
            start_fields=start_fields,
            ipopt_options=ipopt_options,
            hessian_refresh=args.hessian_refresh,
            hessian_secant_tol=args.hessian_secant_tol,
            checkpoint=args.checkpoint,
        )
    except FreeFormFailure as exc:
        advice = "Try: other --starts, more --max-iter or a coarser --mesh"
        print(f"octo-arm: free-form failed: {exc}. {advice}", file=sys.stderr)
        return EXIT_SOLVER_FAILURE
    print(result.summary())
    if args.json:
        body = json.dumps(result.to_dict(), indent=1)
        atomic_write(args.json, lambda tmp: open(tmp, "w").write(body))
        print(f"  result            {args.json}")
    if args.field:
        save_field(
            args.field,
            result.t_grid,
            result.activation,
            {"task": result.task, "status": result.status, "arm": result.arm},
        )
        print(f"  field             {args.field}")
    if args.out and result.trajectory is not None:
        print(f"  trajectory        {result.trajectory.save(args.out)}")
    if result.status in ("optimal", "not_certified", "acceptable", "feasible"):
        return 0  # a field the plain simulation checked does the task (the status says how far it is trusted)
    print(f"octo-arm: {result.status}: {result.message}", file=sys.stderr)
    return EXIT_SOLVER_FAILURE
