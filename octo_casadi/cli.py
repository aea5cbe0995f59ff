"""The ``octo-arm`` command line: parses, validates, calls the public API, prints.

Commands:

* ``octo-arm simulate``: one reach (default: the paper's standard reach) with a summary,
  optionally writing the trajectory (``--out RUN.npz``) and a snapshot figure (``--plot FILE``).
* ``octo-arm sweep --config SWEEP.toml``: many simulations in parallel, resumable, with a
  summary table (see :mod:`octo_casadi.sweep`).
* ``octo-arm curves --out FILE``: the muscle force-length and force-velocity curves (Y05 Fig. 4).

Errors in the input print one line naming the parameter and exit with status 2; a solver
failure prints its diagnosis, still writes the partial trajectory, and exits with status 1.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace

from .analysis import extension_time, straightness
from .codegen import CompilerError, find_compiler
from .config import RunConfig, load_config
from .model.activation import TravellingWave
from .parameters import ParameterError
from .simulate import simulate
from .trajectory import TrajectoryFileError

__all__ = ["main"]

EXIT_INPUT_ERROR = 2
EXIT_SOLVER_FAILURE = 1


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line, like our own input errors."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_INPUT_ERROR, f"{self.prog}: error: {message}\n")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="octo-arm", description="Dynamic model of the octopus arm (Yekutieli et al. 2005).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="simulate one reaching movement")
    sim.add_argument("--config", metavar="FILE.toml", help="TOML file with any parameter (see docs/model.md)")
    sim.add_argument("--muscle", choices=("nonlinear", "linear"), help="muscle model (default nonlinear)")
    sim.add_argument("--segments", type=int, metavar="N", help="number of compartments, >= 2 (default 20)")
    sim.add_argument("--ac-a", type=float, metavar="A", help="activation amplitude in [0, 1] (default 0.625)")
    sim.add_argument("--ac-t", type=float, metavar="S", help="activation travelling time [s], > 0 (default 1.0)")
    sim.add_argument("--profile", choices=("constant", "bell"), help="front velocity profile (default constant)")
    sim.add_argument("--duration", type=float, metavar="S", help="simulated time [s] (default 1.5)")
    sim.add_argument("--solver", choices=("idas", "cvodes"), help="integrator (default idas)")
    sim.add_argument(
        "--backend",
        choices=("compiled", "vm"),
        help="compiled C (cached per model; default when a C compiler is found) or CasADi's virtual machine",
    )
    sim.add_argument("--rtol", type=float, help="relative tolerance (default 1e-6)")
    sim.add_argument("--atol", type=float, help="absolute tolerance [m, m/s] (default 1e-8)")
    sim.add_argument("--out", metavar="RUN.npz", help="write the trajectory here")
    sim.add_argument("--plot", metavar="FILE.png", help="write a snapshot figure here")
    sim.add_argument("--snapshots", type=int, default=8, metavar="K", help="frames in the figure (default 8)")

    swp = sub.add_parser("sweep", help="run a grid or list of simulations in parallel, resumably")
    swp.add_argument("--config", required=True, metavar="SWEEP.toml", help="sweep file (see docs/sweeps.md)")
    swp.add_argument("--out", metavar="DIR", help="output directory (default: from the file, or <name>_out)")
    swp.add_argument("--workers", type=int, metavar="N", help="local processes (default: all cores)")
    swp.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler instead")
    swp.add_argument("--no-progress", action="store_true", help="no progress bar")

    cur = sub.add_parser("curves", help="plot the muscle force-length and force-velocity curves (Fig. 4)")
    cur.add_argument("--config", metavar="FILE.toml", help="TOML file with muscle parameters")
    cur.add_argument("--out", required=True, metavar="FILE.png", help="write the figure here")
    return parser


def _config_sets_backend(args: argparse.Namespace) -> bool:
    if not getattr(args, "config", None):
        return False
    import tomllib

    with open(args.config, "rb") as fh:
        return "backend" in tomllib.load(fh).get("solver", {})


def _run_config(args: argparse.Namespace) -> RunConfig:
    cfg = load_config(args.config) if args.config else RunConfig()
    arm, wave, solver = cfg.arm, cfg.wave, cfg.solver
    if getattr(args, "muscle", None):
        arm = replace(arm, muscle=arm.muscle.replace(model=args.muscle))
    if getattr(args, "segments", None) is not None:
        arm = replace(arm, geometry=arm.geometry.replace(n_segments=args.segments))
    wave_changes = {
        k: getattr(args, a)
        for k, a in (("ac_a", "ac_a"), ("ac_t", "ac_t"), ("profile", "profile"))
        if getattr(args, a, None) is not None
    }
    solver_changes = {
        k: getattr(args, k)
        for k in ("duration", "solver", "rtol", "atol", "backend")
        if getattr(args, k, None) is not None
    }
    if (
        getattr(args, "command", "") == "simulate"
        and "backend" not in solver_changes
        and not _config_sets_backend(args)
    ):
        # the command line's default: compiled when a C compiler is there, else the virtual machine
        solver_changes["backend"] = "compiled" if find_compiler() else "vm"
    return RunConfig(arm=arm, wave=wave.replace(**wave_changes), solver=solver.replace(**solver_changes))


def _simulate(args: argparse.Namespace) -> int:
    if args.snapshots < 1:
        raise ParameterError(f"--snapshots = {args.snapshots} is out of range: use an integer >= 1")
    cfg = _run_config(args)
    traj = simulate(cfg.arm, TravellingWave(cfg.wave), cfg.solver)
    stats = traj.stats
    ext = extension_time(traj)
    print(
        f"octo-arm simulate: {cfg.arm.muscle.model} muscles, {cfg.arm.geometry.n_segments} segments, "
        f"{cfg.solver.solver.upper()}, ac_a {cfg.wave.ac_a:g}, ac_t {cfg.wave.ac_t:g} s, {cfg.wave.profile} front"
    )
    print(f"  status            {traj.status}")
    print(f"  simulated         {traj.t[-1]:.3f} s of {cfg.solver.duration:g} s")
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
        path = traj.save(args.out)
        print(f"  trajectory        {path}{' (partial)' if not traj.success else ''}")
    if args.plot:
        from .plotting import plot_snapshots, save_figure

        save_figure(plot_snapshots(traj, args.snapshots, layout="panels"), args.plot)
        print(f"  figure            {args.plot}")
    if not traj.success:
        print(f"octo-arm: solver failure: {traj.message}", file=sys.stderr)
        return EXIT_SOLVER_FAILURE
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import load_sweep, run_sweep

    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers = {args.workers} is out of range: use an integer >= 1")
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
        return 130
    return EXIT_SOLVER_FAILURE if failed else 0


def _curves(args: argparse.Namespace) -> int:
    from .plotting import plot_muscle_curves, save_figure

    cfg = load_config(args.config) if args.config else RunConfig()
    save_figure(plot_muscle_curves(cfg.arm.muscle), args.out)
    print(f"octo-arm curves: wrote {args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``octo-arm`` console script; returns the exit status."""
    args = _build_parser().parse_args(argv)
    handlers = {"simulate": _simulate, "sweep": _sweep, "curves": _curves}
    try:
        return handlers[args.command](args)
    except (ParameterError, TrajectoryFileError, CompilerError) as exc:
        print(f"octo-arm: error: {exc}", file=sys.stderr)
        return EXIT_INPUT_ERROR
    except OSError as exc:
        print(f"octo-arm: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return EXIT_INPUT_ERROR
    except KeyboardInterrupt:
        print("octo-arm: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
