"""``octo-arm export --format casadi|c|card|all --out DIR``: the model for other tools
(docs/export.md); ``octo-arm compile``: a model's C built now (what the 'auto' backend
otherwise builds in the background); ``octo-arm curves --out FILE``: the muscle
force-length and force-velocity curves (Y05 Fig. 4)."""

from __future__ import annotations

import argparse

from ..config import RunConfig, load_config
from ..model.activation import TravellingWave
from .settings import run_config

__all__ = ["compile_command", "curves_command", "export_command"]


def export_command(args: argparse.Namespace) -> int:
    from ..export import export_from_cli

    result = export_from_cli(run_config(args), args.format or ["all"], args.out, compile_c=args.compile)
    print(result.summary())
    return 0


def curves_command(args: argparse.Namespace) -> int:
    from ..plotting import figure_format, plot_muscle_curves, save_figure

    figure_format(args.out)
    cfg = load_config(args.config) if args.config else RunConfig()
    save_figure(plot_muscle_curves(cfg.arm.muscle), args.out)
    print(f"octo-arm curves: wrote {args.out}")
    return 0


def compile_command(args: argparse.Namespace) -> int:
    """Build (or find) the compiled library of one model, as a run with ``--backend compiled`` would."""
    from ..simulate import Simulator

    cfg = run_config(args)
    sim = Simulator(cfg.arm, TravellingWave(cfg.wave), cfg.solver.replace(backend="compiled", restart_every=0.0))
    compiled = sim.compiled
    assert compiled is not None  # the compiled backend either compiles or raises CompilerError
    how = "was already cached" if compiled.cached else f"compiled in {compiled.compile_time:.1f} s"
    print(f"octo-arm compile: the {cfg.arm.geometry.n_segments}-segment {cfg.solver.solver.upper()} model {how}")
    print(f"  library           {compiled.library}")
    return 0
