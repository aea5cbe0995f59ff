"""The ``octo-arm`` command line: parses, validates, calls the public API, prints.

Commands:

* ``octo-arm simulate``: one reach (default: the paper's standard reach) with a summary,
  optionally writing the trajectory (``--out RUN.npz``) and a snapshot figure (``--plot FILE``).
* ``octo-arm sweep --config SWEEP.toml``: many simulations in parallel, resumable, with a
  summary table (see :mod:`octo_casadi.sweep`).
* ``octo-arm export --format casadi|c|card|all --out DIR``: the model for other tools.
* ``octo-arm curves --out FILE``: the muscle force-length and force-velocity curves (Y05 Fig. 4).
* ``octo-arm analyze RUN.npz [--json FILE]``: the reach metrics of a saved run (see
  :func:`octo_casadi.analysis.reach_metrics` and docs/analysis.md), optionally as JSON.
* ``octo-arm plot RUN.npz --kind KIND --out FILE``: a figure of a saved run (snapshots, bend-path,
  velocity, activation, muscle-lengths).
* ``octo-arm animate RUN.npz --out FILE.gif``: the movement as an animation (.mp4 with ffmpeg).
* ``octo-arm optimize --target-time T``: the minimal amplitude that extends the arm by T (IPOPT,
  verified on plain simulations); exit status 3 when the target is not reachable.
* ``octo-arm amplitude-curve --from T0 --to T1 --points K --out CURVE.csv``: that amplitude over
  a range of target times, resumable (see :mod:`octo_casadi.optimal_control`).

Errors in the input print one line naming the parameter and exit with status 2; a solver
failure prints its diagnosis, still writes the partial trajectory, and exits with status 1.
Ctrl-C keeps what is finished and exits with status 130; SIGTERM does the same with status 143.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

from .analysis import AnalysisError, extension_time, straightness
from .codegen import CompilerError
from .commands import MORE_HANDLERS, OUTPUT_DIRECTORY_COMMANDS, add_commands, check_parent, check_suffix, version_text
from .config import RunConfig, load_config, read_toml
from .integration.interrupt import partial_path, terminate_as_interrupt, terminated
from .model.activation import TravellingWave
from .optimal_control.curve import CurveFileError
from .parameters import LARGEST_INTEGER, ParameterError
from .simulate import SimulationInterrupted, simulate
from .terminal import output_to_a_closed_pipe_dropped, solver_noise_held
from .trajectory import TrajectoryFileError, check_output_directory, check_output_file

__all__ = ["INPUT_ERRORS", "main", "positive_int", "run_guarded"]

EXIT_INPUT_ERROR = 2
EXIT_SOLVER_FAILURE = 1
EXIT_INTERRUPTED = 130
"""Ctrl-C, as a shell reports a process killed by SIGINT."""
EXIT_TERMINATED = 143
"""SIGTERM (handled as Ctrl-C is: finished work kept), as a shell reports a process killed by it."""


def positive_int(text: str) -> int:
    """argparse type of a count (runs, intervals, iterations, workers): an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer: use an integer >= 1") from None
    if not 1 <= value <= LARGEST_INTEGER:
        shown = f"an integer of {len(str(value))} digits" if len(str(value)) > 12 else str(value)
        raise argparse.ArgumentTypeError(f"{shown} is out of range: use an integer >= 1 and <= {LARGEST_INTEGER}")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line, like our own input errors."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_INPUT_ERROR, f"{self.prog}: error: {message}\n")


MAX_WORKERS = 1024
"""The most local sweep processes the command line starts (more than the cores only adds start-up)."""

CLI_RESTART_EVERY = 0.5
"""``octo-arm simulate``'s SolverOptions.restart_every [s]: progress, and Ctrl-C keeps the finished
pieces, for some 4% more right-hand-side evaluations on the standard reach."""


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="octo-arm", description="Dynamic model of the octopus arm (Yekutieli et al. 2005).")
    parser.add_argument("--version", action="version", version=version_text())
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="simulate one reaching movement")
    sim.add_argument("--config", metavar="FILE.toml", help="TOML file with any parameter (see docs/model.md)")
    sim.add_argument("--muscle", choices=("nonlinear", "linear"), help="muscle model (default nonlinear)")
    sim.add_argument("--segments", type=int, metavar="N", help="number of compartments, >= 3 (default 20)")
    _add_shear_option(sim)
    sim.add_argument("--ac-a", type=float, metavar="A", help="activation amplitude in [0, 1] (default 0.625)")
    sim.add_argument("--ac-t", type=float, metavar="S", help="activation travelling time [s], > 0 (default 1.0)")
    sim.add_argument("--profile", choices=("constant", "bell"), help="front velocity profile (default constant)")
    sim.add_argument("--duration", type=float, metavar="S", help="simulated time [s] (default 1.5)")
    sim.add_argument("--output-step", type=float, metavar="S", help="time between saved frames [s] (default 0.01)")
    sim.add_argument("--solver", choices=("idas", "cvodes"), help="integrator (default idas)")
    sim.add_argument(
        "--backend",
        choices=("auto", "compiled", "vm"),
        help="auto (default): compiled C if this model is cached, else CasADi's virtual machine while the "
        "model compiles in the background for later runs; compiled: compile now if need be; vm",
    )
    sim.add_argument("--rtol", type=float, help="relative tolerance (default 1e-6)")
    sim.add_argument("--atol", type=float, help="absolute tolerance [m, m/s] (default 1e-8)")
    sim.add_argument(
        "--restart-every",
        type=float,
        metavar="S",
        help=f"integrate in pieces of this simulated time [s], for progress and so that Ctrl-C keeps the "
        f"finished ones (default {CLI_RESTART_EVERY:g}; 0: one piece, as the Python API's default)",
    )
    sim.add_argument("--no-progress", action="store_true", help="no progress bar")
    sim.add_argument("--out", metavar="RUN.npz", help="write the trajectory here (.npz; .csv writes a table instead)")
    sim.add_argument("--plot", metavar="FILE.png", help="write a snapshot figure here")
    sim.add_argument("--snapshots", type=int, default=8, metavar="K", help="frames in the figure (default 8)")
    sim.add_argument(
        "--activation-file",
        metavar="FIELD.npz",
        help="simulate this piecewise-constant field (t_grid: K+1 switch times [s], a: K x n) instead of the wave, "
        "e.g. one written by 'octo-arm free-form --field'",
    )

    swp = sub.add_parser("sweep", help="run a grid or list of simulations in parallel, resumably")
    swp.add_argument("--config", required=True, metavar="SWEEP.toml", help="sweep file (see docs/sweeps.md)")
    swp.add_argument("--out", metavar="DIR", help="output directory (default: from the file, or <name>_out)")
    swp.add_argument("--workers", type=int, metavar="N", help="local processes (default: all cores)")
    swp.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler instead")
    swp.add_argument("--no-progress", action="store_true", help="no progress bar")

    exp = sub.add_parser("export", help="export the model: .casadi functions, C code, model card (docs/export.md)")
    exp.add_argument(
        "--format",
        action="append",
        choices=("casadi", "c", "card", "all"),
        help="what to write (repeatable; default all)",
    )
    exp.add_argument("--out", required=True, metavar="DIR", help="output directory")
    exp.add_argument("--config", metavar="FILE.toml", help="TOML file with any parameter (see docs/model.md)")
    exp.add_argument("--segments", type=int, metavar="N", help="number of compartments, >= 3 (default 20)")
    exp.add_argument("--muscle", choices=("nonlinear", "linear"), help="muscle model (default nonlinear)")
    _add_shear_option(exp)
    exp.add_argument("--compile", action="store_true", help="also compile the C into shared libraries")

    cur = sub.add_parser("curves", help="plot the muscle force-length and force-velocity curves (Fig. 4)")
    cur.add_argument("--config", metavar="FILE.toml", help="TOML file with muscle parameters")
    cur.add_argument("--out", required=True, metavar="FILE.png", help="write the figure here")

    ana = sub.add_parser("analyze", help="print the reach metrics of a saved run (docs/analysis.md)")
    ana.add_argument("run", metavar="RUN.npz", help="trajectory written by 'octo-arm simulate --out'")
    ana.add_argument("--json", metavar="FILE", help="also write the metrics here as JSON")
    _add_bend_options(ana)

    plo = sub.add_parser("plot", help="draw a figure of a saved run")
    plo.add_argument("run", metavar="RUN.npz", help="trajectory written by 'octo-arm simulate --out'")
    plo.add_argument(
        "--kind", required=True, choices=(*PLOT_KINDS, "all"), help="which figure (all: each, as FILE-KIND.png)"
    )
    plo.add_argument(
        "--layout", choices=("overlay", "panels"), default="overlay", help="snapshots in one axis or one per panel"
    )
    plo.add_argument("--out", required=True, metavar="FILE.png", help="write the figure here (.png, .pdf, .svg, ...)")
    plo.add_argument("--snapshots", type=int, default=8, metavar="K", help="frames in the arm figures (default 8)")
    plo.add_argument("--dpi", type=float, default=120.0, help="raster resolution [dpi] (default 120; 300 to print)")
    _add_bend_options(plo)

    opt = sub.add_parser("optimize", help="the minimal activation amplitude that extends the arm by a target time")
    _add_optimal_control_options(opt)
    opt.add_argument("--target-time", type=float, required=True, metavar="T", help="target reach time T* [s], > 0")
    opt.add_argument("--json", metavar="FILE", help="write the result (status, ac_a, ac_t, ...) as JSON here")
    opt.add_argument("--out", metavar="RUN.npz", help="write the optimal trajectory here")

    crv = sub.add_parser("amplitude-curve", help="minimal amplitude against target reach time, resumable")
    _add_optimal_control_options(crv)
    crv.add_argument("--from", dest="t_from", type=float, required=True, metavar="T", help="first target time [s]")
    crv.add_argument("--to", dest="t_to", type=float, required=True, metavar="T", help="last target time [s]")
    crv.add_argument("--points", type=int, default=12, metavar="K", help="number of target times, >= 1 (default 12)")
    crv.add_argument("--out", required=True, metavar="CURVE.csv", help="table to write (and CURVE.csv.json)")
    crv.add_argument("--plot", metavar="FILE.png", help="write a figure of the curve here")
    crv.add_argument(
        "--compare", metavar="OTHER.csv", help="draw another curve file (e.g. one with --free-ac-t) in the figure too"
    )
    crv.add_argument("--no-progress", action="store_true", help="no progress bar")

    _add_free_form_parser(sub)
    _add_compile_parser(sub)

    ani = sub.add_parser("animate", help="write a saved run as an animation (.gif; .mp4 with ffmpeg)")
    ani.add_argument("run", metavar="RUN.npz", help="trajectory written by 'octo-arm simulate --out'")
    ani.add_argument("--out", required=True, metavar="FILE.gif", help="write the animation here (.gif or .mp4)")
    ani.add_argument("--fps", type=float, default=20.0, help="frames per second (default 20)")
    ani.add_argument("--every", type=int, default=1, metavar="K", help="one frame per K output times (default 1)")
    ani.add_argument(
        "--speed", type=float, metavar="S", help="play at S times real time (1: real time); sets --fps and --every"
    )
    ani.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_commands(sub)
    for command in sub.choices.values():
        command.add_argument("--mkdir", action="store_true", help="create the output's missing parent folders")
    return parser


PLOT_KINDS = ("snapshots", "bend-path", "velocity", "activation", "muscle-lengths")


def _add_shear_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--shear-viscosity",
        type=float,
        metavar="ALPHA",
        help="viscosity on the compartment diagonals [N s/m^2], >= 0 (default 0, the paper's model; 9 runs the "
        "standard reach about 3 times faster but is a model change: docs/model.md)",
    )


def _add_optimal_control_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config", metavar="FILE.toml", help="TOML file with any arm, wave, solver or [optimize] parameter"
    )
    parser.add_argument("--muscle", choices=("nonlinear", "linear"), help="muscle model (default nonlinear)")
    parser.add_argument("--segments", type=int, metavar="N", help="number of compartments, >= 3 (default 20)")
    _add_shear_option(parser)
    parser.add_argument("--profile", choices=("constant", "bell"), help="front velocity profile (default constant)")
    parser.add_argument(
        "--ac-t",
        type=float,
        metavar="S",
        help="travelling time [s] (default: ac_t = T*, see docs/optimal_control.md); with --free-ac-t the "
        "starting guess",
    )
    parser.add_argument("--free-ac-t", action="store_true", help="optimise ac_t too (minimal ac_a over both)")
    parser.add_argument("--threshold", type=float, metavar="S", help="straightness counted as extended (default 0.95)")
    parser.add_argument("--solver", choices=("idas", "cvodes"), help="integrator (default idas)")
    parser.add_argument("--rtol", type=float, help="relative tolerance (default 1e-6)")
    parser.add_argument("--atol", type=float, help="absolute tolerance [m, m/s] (default 1e-8)")


def _add_bend_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--curvature-threshold",
        type=float,
        metavar="K",
        help="bend gone below this curvature [1/m] (default 2 / arm length)",
    )
    parser.add_argument(
        "--tip-fraction", type=float, metavar="F", help="bend also gone once this far along the arm, in (0, 1]"
    )
    parser.add_argument(
        "--velocity-window", type=float, metavar="S", help="Savitzky-Golay window for V_tan [s] (default 0.1)"
    )


def _config_sets(args: argparse.Namespace, key: str) -> bool:
    """True if the --config file's [solver] table sets ``key``."""
    if not getattr(args, "config", None):
        return False
    solver = read_toml(args.config).get("solver", {})
    return isinstance(solver, dict) and key in solver


def _chosen_backend(args: argparse.Namespace, cfg: RunConfig) -> str | None:
    """The backend the user asked for (--backend or [solver] backend), None if they did not."""
    if getattr(args, "backend", None) is not None or _config_sets(args, "backend"):
        return cfg.solver.backend
    return None


def _run_config(args: argparse.Namespace) -> RunConfig:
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


MAX_SNAPSHOTS = 1000
"""The most frames one arm figure draws (our choice: more are not told apart)."""
MAX_CURVE_POINTS = 10_000
"""The most target times of one amplitude curve (our choice: an optimisation each, minutes apiece)."""


def _shown(value: int) -> str:
    """An integer as an error message shows it: in full unless it has more than 30 digits."""
    return str(value) if abs(value) < 10**30 else f"an integer of {len(str(abs(value)))} digits"


def _check_snapshots(count: int) -> None:
    if not 1 <= count <= MAX_SNAPSHOTS:
        raise ParameterError(
            f"--snapshots = {_shown(count)} is out of range: use an integer >= 1 and <= {MAX_SNAPSHOTS}"
        )


def _simulate(args: argparse.Namespace) -> int:
    _check_snapshots(args.snapshots)
    if args.plot:
        from .plotting import figure_format

        figure_format(args.plot)  # refuse an unknown image type before simulating
    cfg = _run_config(args)
    try:
        traj = simulate(cfg.arm, _simulate_command(args, cfg), cfg.solver, progress=not args.no_progress)
    except SimulationInterrupted as interrupted:
        raise KeyboardInterrupt(_keep_interrupted(interrupted, args.out)) from None
    stats = traj.stats
    ext = extension_time(traj)
    print(
        f"octo-arm simulate: {cfg.arm.muscle.model} muscles, {cfg.arm.geometry.n_segments} segments, "
        f"{cfg.solver.solver.upper()}, ac_a {cfg.wave.ac_a:g}, ac_t {cfg.wave.ac_t:g} s, {cfg.wave.profile} front"
        + (
            f", shear viscosity {cfg.arm.muscle.shear_viscosity:g} N s/m^2 (not the paper's model)"
            if cfg.arm.muscle.shear_viscosity > 0
            else ""
        )
    )
    print(f"  status            {traj.status}")
    print(f"  simulated         {traj.t[-1]:.3f} s of {cfg.solver.duration:g} s")
    frame = traj.t[1] - traj.t[0] if len(traj.t) > 1 else cfg.solver.output_step
    if abs(frame - cfg.solver.output_step) > 1e-9 * cfg.solver.output_step:
        print(
            f"  output step       {frame:.6g} s ({cfg.solver.output_step:g} s does not divide the duration; "
            "frames are equally spaced)"
        )
    wall, build = stats.get("wall_time", float("nan")), stats.get("build_time", 0.0)
    backend = stats.get("backend", cfg.solver.backend)
    if backend == "compiled":
        how = "from cache" if stats.get("compiled_cached") else f"compiled in {stats.get('compile_time', 0.0):.1f} s"
        backend = f"compiled C, {how}"
    print(f"  wall time         {wall:.3f} s (model build {build:.3f} s; {backend})")
    if "steps" in stats:
        print(
            f"  steps             {stats['steps']} ({stats['rhs_evaluations']} rhs, "
            f"{stats['jacobian_evaluations']} Jacobian evaluations)"
        )
    print(f"  max area drift    {traj.area_drift():.2e} (relative)")
    print(
        f"  straight at       {'never' if ext is None else f'{ext:.3f} s'} (straightness >= 0.95; "
        f"final {straightness(traj)[-1]:.3f})"
    )
    if args.out:
        path = traj.to_csv(args.out) if args.out.lower().endswith(".csv") else traj.save(args.out)
        print(f"  trajectory        {path}{' (partial)' if not traj.success else ''}")
    if args.plot:
        from .plotting import plot_snapshots, save_figure

        save_figure(plot_snapshots(traj, args.snapshots), args.plot)
        print(f"  figure            {args.plot}")
    for warning in traj.warnings:
        print(f"octo-arm: warning: {warning}", file=sys.stderr)
    if not traj.success:
        print(f"octo-arm: solver failure: {traj.message}", file=sys.stderr)
        return EXIT_SOLVER_FAILURE
    return 0


def _simulate_command(args: argparse.Namespace, cfg: RunConfig):
    """The wave of the configuration, or the field of --activation-file."""
    if getattr(args, "activation_file", None) is None:
        return TravellingWave(cfg.wave)
    from .model.activation import PiecewiseConstantActivation
    from .optimal_control.task import load_field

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


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import load_sweep, run_sweep

    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        shown = f"an integer of {len(str(args.workers))} digits" if len(str(args.workers)) > 12 else args.workers
        raise ParameterError(f"--workers = {shown} is out of range: use an integer >= 1 and <= {MAX_WORKERS}")
    spec = load_sweep(args.config, args.out)
    todo = len(spec.points)
    result = run_sweep(spec, workers=args.workers, client=args.scheduler, progress=not args.no_progress)
    failed = sum(1 for r in result.rows if r.get("status") != "success")
    print(
        f"octo-arm sweep: {len(result.rows)} of {todo} points done ({len(result.computed)} computed now, "
        f"{len(result.rows) - len(result.computed)} found on disk), {failed} failed; summary {result.summary_path}"
    )
    if result.interrupted:
        print("octo-arm: interrupted; run the same command again to resume", file=sys.stderr)
        return _interrupted_status()
    return EXIT_SOLVER_FAILURE if failed else 0


def amplitude_setup(args: argparse.Namespace):
    """(run config, ReachTarget, AmplitudeOptions) of optimize (T* = --target-time) or amplitude-curve (--from)."""
    from .optimal_control import ReachTarget

    cfg = _run_config(args)
    options = cfg.optimize if args.threshold is None else cfg.optimize.replace(threshold=args.threshold)
    t_star = args.target_time if getattr(args, "target_time", None) is not None else args.t_from
    return cfg, ReachTarget(t_star, cfg.arm, cfg.wave, ac_t=args.ac_t, free_ac_t=args.free_ac_t), options


def _optimize(args: argparse.Namespace) -> int:
    import json

    from .optimal_control import minimal_amplitude
    from .trajectory import atomic_write

    cfg, target, options = amplitude_setup(args)
    result = minimal_amplitude(target, solver_options=cfg.solver, options=options, backend=_chosen_backend(args, cfg))
    print(
        f"octo-arm optimize: {cfg.arm.muscle.model} muscles, {cfg.arm.geometry.n_segments} segments, "
        f"target time {args.target_time:g} s, straightness >= {options.threshold:g}"
    )
    print(f"  status            {result.status}")
    print(f"  ac_a              {_fmt(result.ac_a, '.5g', none='-')}")
    print(f"  ac_t              {result.ac_t:.4g} s{' (optimised)' if args.free_ac_t else ''}")
    print(f"  extended at       {_fmt(result.extension_time, '.3f', ' s')} (verified on a plain simulation)")
    if result.verification.get("bracket") is not None:
        print("  plain runs        a* in [{:.7g}, {:.7g}]".format(*result.verification["bracket"]))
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


def _amplitude_curve(args: argparse.Namespace) -> int:
    import numpy as np

    from .optimal_control import amplitude_curve

    if not 1 <= args.points <= MAX_CURVE_POINTS:
        raise ParameterError(
            f"--points = {_shown(args.points)} is out of range: use an integer >= 1 and <= {MAX_CURVE_POINTS}"
        )
    for flag, value in (("--from", args.t_from), ("--to", args.t_to)):
        if not 0 < value <= 60:
            raise ParameterError(f"{flag} = {value:g} is out of range: use a target time in (0, 60] s")
    if args.t_to < args.t_from:
        raise ParameterError(f"--to = {args.t_to:g} is out of range: use a time >= --from = {args.t_from:g} s")
    if args.plot:
        from .plotting import figure_format

        figure_format(args.plot)
    if args.compare and not args.plot:
        raise ParameterError("--compare needs --plot FILE.png (it adds a curve to the figure)")
    compared = _compared_curve(args.compare) if args.compare else None  # read it before computing
    cfg, target, options = amplitude_setup(args)
    times = np.linspace(args.t_from, args.t_to, args.points)
    try:
        results = amplitude_curve(
            times,
            target,
            solver_options=cfg.solver,
            options=options,
            backend=_chosen_backend(args, cfg),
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
        return _interrupted_status()
    rows = [r if isinstance(r, dict) else r.to_dict() for r in results]
    print(f"octo-arm amplitude-curve: {len(rows)} points, table {args.out} (and {args.out}.json)")
    for r in rows:
        a = "-" if r["ac_a"] is None else f"{r['ac_a']:.4f}"
        print(f"  T* {r['target_time']:.3f} s  {r['status']:<13} ac_a {a}  ac_t {r['ac_t']:.3f} s")
    if args.plot:
        from .plotting import plot_amplitude_curve, save_figure

        other = None
        if compared is not None:
            other = compared["points"]
            if not compared["settings"].get("free_ac_t") and args.free_ac_t:
                rows, other = other, rows
        save_figure(plot_amplitude_curve(rows, other), args.plot)
        print(f"  figure {args.plot}")
    return 0 if all(r["status"] in ("optimal", "passive", "infeasible") for r in rows) else EXIT_SOLVER_FAILURE


def _export(args: argparse.Namespace) -> int:
    from .export import export_from_cli

    result = export_from_cli(_run_config(args), args.format or ["all"], args.out, compile_c=args.compile)
    print(result.summary())
    return 0


def _curves(args: argparse.Namespace) -> int:
    from .plotting import figure_format, plot_muscle_curves, save_figure

    figure_format(args.out)
    cfg = load_config(args.config) if args.config else RunConfig()
    save_figure(plot_muscle_curves(cfg.arm.muscle), args.out)
    print(f"octo-arm curves: wrote {args.out}")
    return 0


def _bend_options(args: argparse.Namespace) -> dict:
    opts = {}
    if args.curvature_threshold is not None:
        if not args.curvature_threshold > 0:
            raise ParameterError(
                f"--curvature-threshold = {args.curvature_threshold} is out of range: use a curvature > 0 [1/m]"
            )
        opts["curvature_threshold"] = args.curvature_threshold
    if args.tip_fraction is not None:
        if not 0 < args.tip_fraction <= 1:
            raise ParameterError(f"--tip-fraction = {args.tip_fraction} is out of range: use a number in (0, 1]")
        opts["tip_fraction"] = args.tip_fraction
    if args.velocity_window is not None:
        if not args.velocity_window > 0:
            raise ParameterError(f"--velocity-window = {args.velocity_window} is out of range: use a time > 0 [s]")
        opts["window"] = args.velocity_window
    return opts


def _load_run(path: str, *, need_params: bool = False):
    from .trajectory import Trajectory

    traj = Trajectory.load(path)
    if need_params and not isinstance(traj.metadata.get("params"), dict):
        raise AnalysisError(
            f"{path!r} has no 'params' in its metadata: the measures need the arm it was simulated with; "
            "rerun the simulation with octo-arm simulate --out to get a complete file"
        )
    return traj


def _fmt(value, spec: str, unit: str = "", none: str = "never") -> str:
    return none if value is None else f"{value:{spec}}{unit}"


def _check_window_fits(opts: dict, traj) -> None:
    """A velocity window longer than the run would be cut to the run without a word: refuse it."""
    span = float(traj.t[-1] - traj.t[0]) if len(traj.t) > 1 else 0.0
    if "window" in opts and opts["window"] > span:
        raise ParameterError(
            f"--velocity-window = {opts['window']:g} s is out of range for this run: use a time in (0, {span:g}] s "
            "(the run's length; the default is 0.1 s)"
        )


def _analyze(args: argparse.Namespace) -> int:
    import json

    from .analysis import reach_metrics
    from .trajectory import atomic_write

    opts = _bend_options(args)
    traj = _load_run(args.run, need_params=True)
    _check_window_fits(opts, traj)
    m = reach_metrics(traj, **opts)
    print(f"octo-arm analyze: {args.run} ({m['status']}, {m['n_segments']} segments, {m['duration']:.3f} s)")
    print(f"  extension time      {_fmt(m['extension_time'], '.3f', ' s')} (straightness >= 0.95)")
    print(f"  final straightness  {m['straightness_final']:.4f}")
    print(f"  final length        {m['final_length']:.4f} m (initial {m['initial_length']:.4f} m)")
    if m["bend_start_fraction"] is None:
        print(f"  bend point          none (curvature never >= {m['bend_curvature_threshold']:.3g} 1/m)")
    else:
        print(
            f"  bend point          from {m['bend_start_fraction']:.2f} to {m['bend_end_fraction']:.2f} of the arm, "
            f"gone at {_fmt(m['bend_disappear_time'], '.3f', ' s')} (curvature < {m['bend_curvature_threshold']:.3g}"
            f" 1/m); peak curvature {m['bend_peak_curvature']:.3g} 1/m"
        )
        print(
            f"  bend peak V_tan     {_fmt(m['bend_peak_velocity'], '.3f', ' m/s', 'n/a')} at "
            f"{_fmt(m['bend_peak_velocity_time'], '.3f', ' s', 'n/a')} (Savitzky-Golay, "
            f"{m['bend_velocity_window']} samples)"
        )
        dev = m["bend_path_deviation"]
        dev = _fmt(None if dev is None else 100 * dev, ".1f", "%", "n/a")
        print(f"  bend path           at most {dev} of its chord off it")
    per, tan = 0.0 - m["drag_work_perpendicular"], 0.0 - m["drag_work_tangential"]  # no "-0" for a still arm
    print(
        f"  drag dissipated     perpendicular {1e3 * per:.4g} mJ, tangential {1e3 * tan:.4g} mJ"
        f"{f' (ratio {per / tan:.2f})' if tan > 0 else ''}; the work is minus this"
    )
    print(
        f"  drag force integral perpendicular {m['drag_force_integral_perpendicular']:.4g} N s, "
        f"tangential {m['drag_force_integral_tangential']:.4g} N s"
    )
    for group, r in m["muscle_length_range"].items():
        print(f"  l/l0 {group:<21s}5-95% {r['p5']:.3f}-{r['p95']:.3f}, min {r['min']:.3f}, max {r['max']:.3f}")
    print(f"  max area drift      {m['area_drift']:.2e} (relative)")
    if args.json:

        def write(tmp: str) -> None:
            with open(tmp, "w") as fh:
                json.dump(m, fh, indent=2)
                fh.write("\n")

        atomic_write(args.json, write)
        print(f"  metrics             {args.json}")
    return 0


def _check_figure_path(path: str) -> None:
    from matplotlib.backend_bases import FigureCanvasBase

    kinds = FigureCanvasBase.get_supported_filetypes()
    suffix = path.rsplit(".", 1)[-1].lower() if "." in path else ""
    if suffix not in kinds:
        raise ParameterError(
            f"--out = {path!r} has no figure format: end it in {', '.join('.' + k for k in sorted(kinds))}"
        )


def _plot(args: argparse.Namespace) -> int:
    from . import plotting

    _check_snapshots(args.snapshots)
    _check_figure_path(args.out)
    plotting.check_dpi(args.dpi)
    opts = _bend_options(args)
    traj = _load_run(args.run)
    _check_window_fits(opts, traj)
    kinds = PLOT_KINDS if args.kind == "all" else (args.kind,)
    stem, suffix = os.path.splitext(args.out)
    for kind in kinds:
        out = f"{stem}-{kind}{suffix}" if args.kind == "all" else args.out
        if kind == "snapshots":
            fig = plotting.plot_snapshots(traj, args.snapshots, layout=args.layout)
        else:
            fig = plotting.plot_kind(traj, kind, n_snapshots=args.snapshots, bend_options=opts)
        plotting.save_figure(fig, out, args.dpi)
        print(f"octo-arm plot: wrote {out} ({kind})")
    return 0


def _animate(args: argparse.Namespace) -> int:
    from .plotting import animate_trajectory, animation_writer, frames_for_speed, gif_frame_rate, playback_speed

    if not 0 < args.fps < float("inf"):
        raise ParameterError(f"--fps = {args.fps} is out of range: use a finite number > 0")
    if args.every < 1:
        raise ParameterError(f"--every = {args.every} is out of range: use an integer >= 1")
    if args.speed is not None and not args.speed > 0:  # before the run is loaded
        raise ParameterError(f"--speed = {args.speed!r} is out of range: use a number > 0 (1: real time)")
    try:
        animation_writer(args.out, args.fps)
    except ValueError as exc:
        raise ParameterError(f"--out = {exc}") from None
    traj = _load_run(args.run)
    if args.speed is not None:
        args.fps, args.every = frames_for_speed(traj, args.speed)
    elif args.out.lower().endswith(".gif"):
        args.fps = gif_frame_rate(args.fps)  # the rate a GIF's whole-centisecond delays really play at
    path = animate_trajectory(traj, args.out, fps=args.fps, every=args.every, progress=not args.no_progress)
    speed = playback_speed(traj, args.fps, args.every)
    print(
        f"octo-arm animate: wrote {path} ({len(range(0, len(traj.t), args.every))} frames at {args.fps:g} fps; "
        f"plays at {speed:.3g} x real time)"
    )
    return 0


def _compared_curve(path: str) -> dict:
    from pathlib import Path

    from .optimal_control import load_curve

    try:
        return load_curve(Path(path).with_name(Path(path).name + ".json"))
    except CurveFileError as exc:
        raise ParameterError(f"--compare = {path!r}: {exc}") from None


def _add_compile_parser(sub) -> None:
    cmp = sub.add_parser(
        "compile",
        help="compile a model's C now (what the 'auto' backend otherwise builds in the background)",
    )
    cmp.add_argument("--config", metavar="FILE.toml", help="TOML file with any parameter (its arm and solver)")
    cmp.add_argument("--muscle", choices=("nonlinear", "linear"), help="muscle model (default nonlinear)")
    cmp.add_argument("--segments", type=int, metavar="N", help="number of compartments, >= 3 (default 20)")
    _add_shear_option(cmp)
    cmp.add_argument("--solver", choices=("idas", "cvodes"), help="the integrator whose equations (default idas)")


def _compile(args: argparse.Namespace) -> int:
    """Build (or find) the compiled library of one model, as a run with ``--backend compiled`` would."""
    from .simulate import Simulator

    cfg = _run_config(args)
    sim = Simulator(cfg.arm, TravellingWave(cfg.wave), cfg.solver.replace(backend="compiled", restart_every=0.0))
    compiled = sim.compiled
    assert compiled is not None  # the compiled backend either compiles or raises CompilerError
    how = "was already cached" if compiled.cached else f"compiled in {compiled.compile_time:.1f} s"
    print(f"octo-arm compile: the {cfg.arm.geometry.n_segments}-segment {cfg.solver.solver.upper()} model {how}")
    print(f"  library           {compiled.library}")
    return 0


def _add_free_form_parser(sub) -> None:
    ffp = sub.add_parser(
        "free-form", help="least-effort free-form activation for a task, certified (docs/optimal_control.md)"
    )
    ffp.add_argument("--target-time", type=float, required=True, metavar="T", help="target time T* [s], > 0")
    ffp.add_argument("--hold", type=float, default=0.2, metavar="H", help="hold window after T* [s] (default 0.2)")
    ffp.add_argument("--task", choices=("hold", "rest", "point"), default="hold", help="what must hold (default hold)")
    ffp.add_argument("--target-x", type=float, metavar="X", help="target point x [m] (--task point)")
    ffp.add_argument("--target-y", type=float, metavar="Y", help="target point y [m] (--task point)")
    ffp.add_argument("--tolerance", type=float, default=0.01, metavar="D", help="point task tolerance [m]")
    ffp.add_argument("--threshold", type=float, default=0.95, metavar="S", help="straightness to hold (default 0.95)")
    ffp.add_argument("--segments", type=int, default=4, metavar="N", help="number of compartments, >= 3 (default 4)")
    ffp.add_argument("--intervals", type=positive_int, default=4, metavar="K", help="control intervals on [0, T*]")
    ffp.add_argument("--mesh", type=positive_int, default=3, metavar="M", help="mesh intervals per control interval")
    ffp.add_argument(
        "--method", choices=("collocation", "multiple-shooting", "single-shooting"), default="collocation"
    )
    ffp.add_argument("--starts", default="wave,pulse,zero", metavar="LIST", help="comma list of wave, pulse, zero")
    ffp.add_argument("--max-iter", type=positive_int, default=300, metavar="K", help="IPOPT iterations per stage")
    ffp.add_argument("--no-mesh-check", action="store_true", help="skip the mesh-doubling check")
    ffp.add_argument("--no-progress", action="store_true", help="no progress bar")
    ffp.add_argument("--json", metavar="FILE", help="write the result as JSON here")
    ffp.add_argument("--field", metavar="FIELD.npz", help="write the field (t_grid, a) here")
    ffp.add_argument("--out", metavar="RUN.npz", help="write the verifying plain simulation here")


def _free_form(args: argparse.Namespace) -> int:
    import json
    import math

    from .optimal_control.free_form_task import START_KINDS, FreeFormFailure, solve_task
    from .optimal_control.task import ControlGrid, Task, save_field
    from .parameters import ArmParameters
    from .trajectory import atomic_write

    starts = tuple(s.strip() for s in args.starts.split(",") if s.strip())
    bad = [s for s in starts if s not in START_KINDS]
    if bad or not starts:
        raise ParameterError(f"--starts = {args.starts!r} is not allowed: use a comma list of {', '.join(START_KINDS)}")
    for name in ("target_time", "hold", "tolerance", "threshold", "target_x", "target_y"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise ParameterError(f"--{name.replace('_', '-')} = {value!r} is not finite: use a number")
    if args.task == "point" and (args.target_x is None or args.target_y is None):
        raise ParameterError("--task point needs --target-x and --target-y [m]")
    if args.task != "point" and (args.target_x is not None or args.target_y is not None):
        raise ParameterError(f"--target-x/--target-y are for --task point, not --task {args.task}")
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
    print(f"octo-arm free-form: {args.segments} segments, {task.describe()}, {args.method}, starts {','.join(starts)}")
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
        )
    except FreeFormFailure as exc:
        advice = "Try: other --starts, more --max-iter or a coarser --mesh"
        print(f"octo-arm: free-form failed: {exc}. {advice}", file=sys.stderr)
        return EXIT_SOLVER_FAILURE
    print(f"  status            {result.status} (IPOPT {result.ipopt_status})")
    wave = _fmt(result.wave_effort, ".6g", " s", "-")
    print(f"  effort            {result.effort:.6g} s (least wave on the same grid: {wave})")
    print(f"  hold min S        {_fmt(result.hold_min_straightness, '.5f', '', '-')} (plain simulation, rtol 1e-8)")
    kkt, mesh = _fmt(result.kkt_error, ".2e", "", "-"), _fmt(result.mesh_change, ".2e", "", "-")
    print(f"  KKT error         {kkt}; mesh change {mesh}")
    print(f"  certified         {result.certification['certified']}")
    print("  minima            " + ", ".join(f"{m['start']}: {m['effort']:.6g} s" for m in result.minima))
    print(f"  wall time         {result.wall_time:.1f} s")
    print(f"  {result.message}")
    if args.json:
        body = json.dumps(result.to_dict(), indent=1)
        atomic_write(args.json, lambda tmp: open(tmp, "w").write(body))
        print(f"  result            {args.json}")
    if args.field:
        save_field(args.field, result.t_grid, result.activation, {"task": result.task, "status": result.status})
        print(f"  field             {args.field}")
    if args.out and result.trajectory is not None:
        print(f"  trajectory        {result.trajectory.save(args.out)}")
    if result.status in ("optimal", "acceptable", "feasible"):
        return 0
    print(f"octo-arm: {result.status}: {result.message}", file=sys.stderr)
    return EXIT_SOLVER_FAILURE


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse output paths that cannot be written, or that would replace an input or another
    output, before any work (a run may take minutes)."""
    claimed: dict[Path, str] = {}
    for name in ("run", "config", "compare"):
        value = getattr(args, name, None)
        if value is not None:
            claimed[Path(value).resolve()] = name if name == "run" else f"--{name}"
            if name == "compare":  # the curve is read from its JSON companion
                claimed[Path(value + ".json").resolve()] = "--compare"
    suffixes: list[tuple[str, str]] = []  # checked once no output collides with another (the clearer error)
    for name in ("out", "plot", "json", "csv"):
        value = getattr(args, name, None)
        if value is None:
            continue
        other = claimed.setdefault(Path(value).resolve(), f"--{name}")
        if other != f"--{name}":
            what = "the input" if other in ("run", "--config", "--compare") else "the output"
            raise ParameterError(
                f"--{name} = {value!r} is {what} {other}: use another path, or one would overwrite the other"
            )
        check_parent(value, f"--{name}", getattr(args, "mkdir", False))
        if name == "out" and args.command in OUTPUT_DIRECTORY_COMMANDS:
            if args.command in WRITTEN_INSIDE:
                _check_inputs_outside(Path(value).resolve(), WRITTEN_INSIDE[args.command], claimed)
            check_output_directory(value, "--out")
            continue
        # an interrupted simulation writes its finished pieces beside --out (always as .npz)
        simulated = (name, args.command) == ("out", "simulate")
        partial = (partial_path(value, ".npz"),) if simulated else ()
        check_output_file(value, f"--{name}", also=partial)
        suffixes.append((name, value))
        if name == "out" and args.command == "amplitude-curve":
            companion = claimed.get(Path(value + ".json").resolve())
            if companion is not None:
                raise ParameterError(
                    f"--out = {value!r} writes {value + '.json'!r}, which is {companion}: use another path"
                )
            check_output_file(value + ".json", "--out")  # the curve's JSON companion
    for name, value in suffixes:
        check_suffix(args.command, name, value)


WRITTEN_INSIDE = {
    "export": ("model_card.json", "casadi", "c"),
    "sweep": ("sweep.json", "summary.csv", "runs", ".sweep.lock"),
}
"""What the commands with an output directory write in it (files, or folders of files)."""


def _check_inputs_outside(directory: Path, written: tuple[str, ...], claimed: dict[Path, str]) -> None:
    """Refuse an output directory in which the command would write over one of its inputs."""
    for path, flag in claimed.items():
        if path.is_relative_to(directory) and path != directory and path.relative_to(directory).parts[0] in written:
            raise ParameterError(
                f"--out = {os.fspath(directory)!r} would write over the input {flag} = {os.fspath(path)!r}: "
                "use another output directory"
            )


INPUT_ERRORS = (ParameterError, TrajectoryFileError, CompilerError, AnalysisError, CurveFileError)
"""Errors in what the user gave: one line on stderr and status 2, no traceback."""


def run_guarded(prog: str, body: Callable[[], object]) -> int:
    """Run ``body`` (a command, or a script's main) and return its exit status.

    Input errors (:data:`INPUT_ERRORS` and OSError, e.g. an unwritable output) print one line
    prefixed with ``prog`` and return 2; Ctrl-C prints the interrupt's message (what was kept
    and how to resume, when the code that stopped says so) and returns 130. Any other
    exception is a bug and keeps its traceback. Anything but an int from ``body`` means success.
    With the environment variable ``OCTO_CASADI_TRACEBACK=1`` every error keeps its traceback
    (for a bug that surfaces as an input error, e.g. inside a script).
    """
    with terminate_as_interrupt():  # SIGTERM stops as Ctrl-C does (status 143)
        return _run_guarded(prog, body)


def _interrupted_status() -> int:
    """130 after Ctrl-C, 143 after SIGTERM (as a shell reports a process killed by either)."""
    return EXIT_TERMINATED if terminated() else EXIT_INTERRUPTED


def _run_guarded(prog: str, body: Callable[[], object]) -> int:
    if os.environ.get("OCTO_CASADI_TRACEBACK") == "1":
        status = body()
        return status if isinstance(status, int) else 0
    try:
        status = body()
    except INPUT_ERRORS as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT_ERROR
    except OSError as exc:
        print(f"{prog}: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return EXIT_INPUT_ERROR
    except KeyboardInterrupt as exc:
        how = "interrupted (SIGTERM)" if terminated() else "interrupted"
        print(f"{prog}: {how}" + (f": {exc}" if str(exc) else ""), file=sys.stderr)
        return _interrupted_status()
    return status if isinstance(status, int) else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``octo-arm`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    handlers = {
        "simulate": _simulate,
        "sweep": _sweep,
        "export": _export,
        "curves": _curves,
        "analyze": _analyze,
        "plot": _plot,
        "animate": _animate,
        "optimize": _optimize,
        "amplitude-curve": _amplitude_curve,
        "free-form": _free_form,
        "compile": _compile,
    }

    handlers.update(MORE_HANDLERS)

    def body() -> int:
        _check_outputs(args)
        with solver_noise_held(), output_to_a_closed_pipe_dropped():
            return handlers[args.command](args)

    return run_guarded("octo-arm", body)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
