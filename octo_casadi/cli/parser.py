"""The ``octo-arm`` argument parser: every command's flags, and the option groups they share.

Each command's function reads what is parsed here: ``simulate``, ``sweep`` and ``free-form`` in
the modules of those names, ``optimize`` and ``amplitude-curve`` in ``optimize``, ``export``,
``compile`` and ``curves`` in ``export``, ``analyze``, ``plot`` and ``animate`` in ``saved_runs``,
the commands on saved results in ``results``. The values are checked by the library the command
calls (:func:`~octo_casadi.cli.settings.flags_named` puts the flags' names in its errors), or,
for what only the command line has (e.g. ``--snapshots`` when no figure is drawn), by the command.
"""

from __future__ import annotations

import argparse
import sys

from ..constants import PLOT_KINDS
from ..parameters import LARGEST_INTEGER
from .guard import EXIT_INPUT_ERROR
from .settings import CLI_RESTART_EVERY

__all__ = ["PLOT_KINDS", "build_parser", "positive_int", "version_text"]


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


def version_text() -> str:
    """``octo-arm --version``: this package's version and CasADi's."""
    import casadi

    from ..trajectory import package_version

    return f"octo-arm {package_version()} (CasADi {casadi.__version__}, Python {sys.version.split()[0]})"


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
    _add_results_parsers(sub)
    for command in sub.choices.values():
        command.add_argument("--mkdir", action="store_true", help="create the output's missing parent folders")
    return parser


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
    _add_shear_option(ffp)
    ffp.add_argument("--intervals", type=positive_int, default=4, metavar="K", help="control intervals on [0, T*]")
    ffp.add_argument("--mesh", type=positive_int, default=3, metavar="M", help="mesh intervals per control interval")
    ffp.add_argument("--method", choices=("collocation", "multiple-shooting", "single-shooting"), default="collocation")
    ffp.add_argument(
        "--continuation",
        choices=("mesh", "reduced-space"),
        default="mesh",
        help="collocation: reach --mesh over coarser meshes (default), or by an SQP in the controls then IPOPT",
    )
    ffp.add_argument("--starts", default="wave,pulse,zero", metavar="LIST", help="comma list of wave, pulse, zero")
    ffp.add_argument(
        "--start-field",
        metavar="FIELD.npz",
        help="one more start, named 'file': a field written by --field on the same control grid "
        "(another segment count is carried over along the arm)",
    )
    ffp.add_argument("--max-iter", type=positive_int, default=300, metavar="K", help="IPOPT iterations per stage")
    ffp.add_argument(
        "--ipopt",
        action="append",
        default=[],
        metavar="OPTION=VALUE",
        help="a further IPOPT option for every start and the mesh check, e.g. mu_strategy=adaptive (repeatable)",
    )
    ffp.add_argument(
        "--hessian-refresh",
        type=positive_int,
        default=1,
        metavar="R",
        help="single shooting: the exact Hessian at every R-th iteration, SR1 updates in between (default 1)",
    )
    ffp.add_argument(
        "--hessian-secant-tol",
        type=float,
        metavar="TOL",
        help="with --hessian-refresh R > 1: refresh early when the updated Hessian's relative secant error exceeds TOL",
    )
    ffp.add_argument(
        "--checkpoint",
        metavar="DIR",
        help="keep each start in DIR as it runs; run again with the same DIR to resume (finished starts are kept)",
    )
    ffp.add_argument(
        "--workers",
        type=positive_int,
        metavar="N",
        help="processes the starts run on (default: one per start; 1: one after the other in this process)",
    )
    ffp.add_argument("--no-mesh-check", action="store_true", help="skip the mesh-doubling check")
    ffp.add_argument("--no-progress", action="store_true", help="no progress bar")
    ffp.add_argument("--json", metavar="FILE", help="write the result as JSON here")
    ffp.add_argument("--field", metavar="FIELD.npz", help="write the field (t_grid, a) here")
    ffp.add_argument("--out", metavar="RUN.npz", help="write the verifying plain simulation here")


def _add_results_parsers(sub) -> None:
    """The commands that work on saved results (:mod:`octo_casadi.cli.results`)."""
    cmp_ = sub.add_parser("compare", help="runs side by side: bend paths, V_tan, straightness and a metrics table")
    cmp_.add_argument("runs", nargs="+", metavar="RUN.npz", help="trajectories written by 'octo-arm simulate --out'")
    cmp_.add_argument("--out", metavar="FIG.png", help="write the overlay figure here")
    cmp_.add_argument("--json", metavar="FILE.json", help="also write the metrics table as JSON")
    cmp_.add_argument("--csv", metavar="FILE.csv", help="also write the metrics table as CSV")
    cmp_.add_argument("--dpi", type=float, default=120.0, help="raster resolution [dpi] (default 120; 300 to print)")

    view = sub.add_parser("view", help="an interactive viewer of a saved run: one self-contained HTML file")
    view.add_argument("run", metavar="RUN.npz", help="trajectory written by 'octo-arm simulate --out'")
    view.add_argument("--out", required=True, metavar="RUN.html", help="write the page here")

    cite = sub.add_parser("cite", help="BibTeX for the model, CasADi, SUNDIALS and whatever else a run used")
    cite.add_argument("runs", nargs="*", metavar="RUN.npz", help="runs whose integrators to cite (default: IDAS)")
    cite.add_argument("--optimize", action="store_true", help="also IPOPT (octo-arm optimize, amplitude-curve)")
    cite.add_argument("--analysis", action="store_true", help="also the Savitzky-Golay filter (analyze, plot)")
    cite.add_argument("--out", metavar="FILE.bib", help="write the BibTeX here instead of printing it")

    spl = sub.add_parser("sweep-plot", help="a sweep's metric against its swept parameter")
    spl.add_argument("sweep", metavar="DIR", help="the output folder of 'octo-arm sweep'")
    spl.add_argument("--metric", required=True, metavar="M", help="a column of summary.csv, e.g. extension_time")
    spl.add_argument("--parameter", metavar="NAME", help="the swept parameter on the x axis (default: the first)")
    spl.add_argument("--out", required=True, metavar="FIG.png", help="write the figure here")
    spl.add_argument("--dpi", type=float, default=120.0, help="raster resolution [dpi] (default 120; 300 to print)")

    six = sub.add_parser("sweep-index", help="a sweep's points by their parameters, with the file of each")
    six.add_argument("sweep", metavar="DIR", help="the output folder of 'octo-arm sweep'")
    six.add_argument("--where", action="append", metavar="NAME=VALUE", help="only points with this value (repeatable)")

    csv_ = sub.add_parser("export-csv", help="write a saved run as a CSV table (tip, bend point, every mass)")
    csv_.add_argument("run", metavar="RUN.npz", help="trajectory written by 'octo-arm simulate --out'")
    csv_.add_argument("--out", required=True, metavar="RUN.csv", help="write the table here")
    csv_.add_argument(
        "--long", action="store_true", help="tidy layout: one row per time and point (default: one row per time)"
    )
