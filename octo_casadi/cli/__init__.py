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
* ``octo-arm free-form --target-time T``: the least-effort free-form activation for a task, certified.
* ``octo-arm compile``: a model's C built now; and the commands on saved results
  (:mod:`octo_casadi.cli.results`: export-csv, compare, sweep-plot, sweep-index, view, cite).

Errors in the input print one line naming the parameter and exit with status 2; a solver
failure prints its diagnosis, still writes the partial trajectory, and exits with status 1.
Ctrl-C keeps what is finished and exits with status 130; SIGTERM does the same with status 143.

The package: :mod:`~octo_casadi.cli.parser` (every flag), :mod:`~octo_casadi.cli.guard` (exit
codes, :func:`run_guarded`), :mod:`~octo_casadi.cli.outputs` (the checks of output paths before
any work), :mod:`~octo_casadi.cli.settings` (flags to a run configuration), and one module per
command or small group of commands, each printing what the library's result says of itself.
"""

from __future__ import annotations

from collections.abc import Sequence

from .export import compile_command, curves_command, export_command
from .free_form import free_form_command
from .guard import INPUT_ERRORS, run_guarded
from .optimize import amplitude_curve_command, optimize_command
from .outputs import check_outputs
from .parser import build_parser, positive_int
from .results import RESULTS_HANDLERS
from .saved_runs import analyze_command, animate_command, plot_command
from .settings import amplitude_setup
from .simulate import simulate_command
from .sweep import sweep_command
from .terminal import output_to_a_closed_pipe_dropped, solver_noise_held

__all__ = ["INPUT_ERRORS", "amplitude_setup", "build_parser", "main", "positive_int", "run_guarded"]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``octo-arm`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    handlers = {
        "simulate": simulate_command,
        "sweep": sweep_command,
        "export": export_command,
        "curves": curves_command,
        "analyze": analyze_command,
        "plot": plot_command,
        "animate": animate_command,
        "optimize": optimize_command,
        "amplitude-curve": amplitude_curve_command,
        "free-form": free_form_command,
        "compile": compile_command,
    }

    handlers.update(RESULTS_HANDLERS)

    def body() -> int:
        check_outputs(args)
        with solver_noise_held(), output_to_a_closed_pipe_dropped():
            return handlers[args.command](args)

    return run_guarded("octo-arm", body)
