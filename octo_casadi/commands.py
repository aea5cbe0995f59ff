"""The ``octo-arm`` commands that work on saved results, and the rules for every command's outputs.

* ``octo-arm export-csv RUN.npz --out RUN.csv [--long]``: a trajectory as a CSV table (see
  :mod:`octo_casadi.tabular`), for R, Excel or pandas.
* ``octo-arm compare A.npz B.npz ... [--out FIG.png] [--json FILE] [--csv FILE]``: runs side by
  side, a figure and a table of their reach metrics (:mod:`octo_casadi.compare`).
* ``octo-arm sweep-plot DIR --metric M --out FIG.png``: a sweep's metric against its swept parameter.
* ``octo-arm view RUN.npz --out RUN.html``: an interactive viewer in one self-contained HTML file.
* ``octo-arm cite [RUN.npz ...] [--optimize] [--analysis] [--out FILE.bib]``: BibTeX for what was used.
* ``octo-arm sweep-index DIR [--where NAME=VALUE ...]``: a sweep's points by their parameters, with
  the files that hold each one.

Output rules (checked for every command before any work, see :func:`check_parent` and
:func:`check_suffix`): an output's folder must exist unless ``--mkdir`` is given, and its suffix
must name the format that is written.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from pathlib import Path

from .parameters import ParameterError

__all__ = ["MORE_HANDLERS", "OUTPUT_DIRECTORY_COMMANDS", "add_commands", "check_parent", "check_suffix", "version_text"]

OUTPUT_DIRECTORY_COMMANDS = ("sweep", "export")
"""Commands whose ``--out`` is a folder (created if missing, inside an existing parent)."""

OUTPUT_SUFFIXES: dict[tuple[str, str], tuple[str, ...]] = {
    ("simulate", "out"): (".npz", ".csv"),
    ("optimize", "out"): (".npz",),
    ("amplitude-curve", "out"): (".csv",),
    ("export-csv", "out"): (".csv",),
    ("view", "out"): (".html", ".htm"),
    ("cite", "out"): (".bib",),
    ("*", "json"): (".json",),
    ("*", "csv"): (".csv",),
}
"""The suffixes each command's output options accept (figures and animations are checked by their writers)."""


def version_text() -> str:
    """``octo-arm --version``: this package's version and CasADi's."""
    import casadi

    from .trajectory import package_version

    return f"octo-arm {package_version()} (CasADi {casadi.__version__}, Python {sys.version.split()[0]})"


def check_parent(path: str, option: str, mkdir: bool) -> None:
    """Refuse an output whose folder does not exist (one line naming ``option``) unless ``mkdir``.

    Nothing is created here: with ``mkdir`` the missing folders are made when the output is
    written (:func:`~octo_casadi.trajectory.atomic_write`), so a command refused by a later
    check leaves no empty folder behind. Whether they can be made is checked with the file
    (:func:`~octo_casadi.trajectory.check_output_file`).
    """
    parent = Path(os.path.abspath(path)).parent
    if parent.is_dir():
        return
    if parent.exists():
        raise ParameterError(f"{option} = {path!r} cannot be written: {str(parent)!r} is not a folder")
    if not mkdir:
        raise ParameterError(
            f"{option} = {path!r} cannot be written: the folder {str(parent)!r} does not exist "
            "(create it, or add --mkdir)"
        )
    blocker = next((d for d in parent.parents if d.exists()), None)
    if blocker is not None and not blocker.is_dir():
        raise ParameterError(f"{option} = {path!r}: --mkdir cannot create {str(parent)!r}: {str(blocker)!r} is a file")


FIGURE_OUTPUTS = {("simulate", "plot"), ("plot", "out"), ("compare", "out"), ("sweep-plot", "out")}
FIGURE_OUTPUTS |= {("curves", "out"), ("amplitude-curve", "plot")}
"""The output options that write a figure: any format matplotlib writes (.png, .pdf, .svg, ...)."""


def _figure_suffixes() -> tuple[str, ...]:
    from matplotlib.backend_bases import FigureCanvasBase

    kinds = sorted(FigureCanvasBase.get_supported_filetypes(), key=lambda k: (k not in ("png", "pdf", "svg"), k))
    return tuple("." + k for k in kinds)


def check_suffix(command: str, option: str, path: str) -> None:
    """Refuse an output whose suffix is not one the command writes for ``option`` (e.g. an .npz named .csv)."""
    if (command, option) in FIGURE_OUTPUTS:
        allowed = _figure_suffixes()
        if not path.lower().endswith(allowed):
            raise ParameterError(
                f"--{option} = {path!r} does not name a figure format: end it in .png, .pdf or .svg "
                f"(or {', '.join(allowed[3:])})"
            )
        return
    allowed = OUTPUT_SUFFIXES.get((command, option)) or OUTPUT_SUFFIXES.get(("*", option))
    if allowed and not path.lower().endswith(allowed):
        raise ParameterError(
            f"--{option} = {path!r} does not name what is written here: end it in {' or '.join(allowed)}"
        )


# --- export-csv ------------------------------------------------------------------------------------


def _export_csv(args: argparse.Namespace) -> int:
    from .trajectory import Trajectory

    traj = Trajectory.load(args.run)
    layout = "long" if args.long else "wide"
    path = traj.to_csv(args.out, layout)
    print(f"octo-arm export-csv: wrote {path} ({layout}, {len(traj.t)} times, {traj.n_segments} segments)")
    return 0


def _load_runs(paths: list[str]):
    from .trajectory import Trajectory

    return [Trajectory.load(p) for p in paths]


def _write_text(path: str, text: str) -> None:
    from .trajectory import atomic_write

    def write(tmp: str) -> None:
        with open(tmp, "w", newline="") as fh:
            fh.write(text)

    atomic_write(path, write)


def _compare(args: argparse.Namespace) -> int:
    from .compare import metrics_table, plot_comparison, run_names, table_csv, table_json, table_text

    if args.out:
        from .plotting import check_dpi, figure_format

        figure_format(args.out)
        check_dpi(args.dpi)
    if len(args.runs) < 2:
        raise ParameterError(f"compare needs at least two runs, got {len(args.runs)}: give two or more RUN.npz")
    trajs = _load_runs(args.runs)
    names = run_names(args.runs)
    rows = metrics_table(trajs, names)
    print(f"octo-arm compare: {len(trajs)} runs")
    print(table_text(rows, names))
    if args.json:
        _write_text(args.json, table_json(rows, names))
        print(f"  metrics JSON   {args.json}")
    if args.csv:
        _write_text(args.csv, table_csv(rows, names))
        print(f"  metrics CSV    {args.csv}")
    if args.out:
        from .plotting import save_figure

        save_figure(plot_comparison(trajs, names), args.out, args.dpi)
        print(f"  figure         {args.out}")
    return 0


def _sweep_plot(args: argparse.Namespace) -> int:
    from .compare import plot_sweep_metric
    from .plotting import check_dpi, figure_format, save_figure

    figure_format(args.out)
    check_dpi(args.dpi)
    save_figure(plot_sweep_metric(args.sweep, args.metric, args.parameter), args.out, args.dpi)
    print(f"octo-arm sweep-plot: wrote {args.out} ({args.metric})")
    return 0


def _sweep_index(args: argparse.Namespace) -> int:
    from .compare import read_sweep_summary

    swept, _, rows = read_sweep_summary(args.sweep)
    wanted: dict[str, str] = {}
    for item in args.where or []:
        name, sep, value = item.partition("=")
        if not sep or name not in swept:
            raise ParameterError(
                f"--where = {item!r} is not allowed: use NAME=VALUE with NAME one of {', '.join(swept)}"
            )
        wanted[name] = value
    runs = Path(args.sweep) / "runs"

    def matches(row: dict[str, str]) -> bool:
        for name, value in wanted.items():
            try:
                if float(row[name]) != float(value):
                    return False
            except ValueError:
                if row[name] != value:
                    return False
        return True

    chosen = [r for r in rows if matches(r)]
    print(f"octo-arm sweep-index: {len(chosen)} of {len(rows)} points in {args.sweep}")
    header = [*swept, "status", "file"]
    body = []
    for r in chosen:
        npz, summary = runs / f"{r['key']}.npz", runs / f"{r['key']}.json"
        body.append([*(r[s] for s in swept), r["status"], str(npz if npz.exists() else summary)])
    widths = [max(len(row[i]) for row in [header, *body]) for i in range(len(header))]
    for row in [header, *body]:
        print("  " + "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())
    return 0 if chosen else 1


def _cite(args: argparse.Namespace) -> int:
    from .bibliography import citations

    text = citations(_load_runs(args.runs), optimize=args.optimize, analysis=args.analysis) + "\n"
    if args.out:
        _write_text(args.out, text)
        print(f"octo-arm cite: wrote {args.out}")
    else:
        print(text, end="")
    return 0


def _view(args: argparse.Namespace) -> int:
    from .trajectory import Trajectory
    from .viewer import write_viewer

    traj = Trajectory.load(args.run)
    path = write_viewer(traj, args.out)
    size = os.path.getsize(path) / 1024
    print(f"octo-arm view: wrote {path} ({len(traj.t)} frames, {size:.0f} kB; open it in any browser)")
    return 0


def add_commands(sub) -> None:
    """Add this module's commands to the ``octo-arm`` sub-command parser ``sub``."""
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


MORE_HANDLERS: dict[str, Callable[[argparse.Namespace], int]] = {
    "export-csv": _export_csv,
    "compare": _compare,
    "sweep-plot": _sweep_plot,
    "sweep-index": _sweep_index,
    "cite": _cite,
    "view": _view,
}
