"""The ``octo-arm`` commands that work on saved results.

* ``octo-arm export-csv RUN.npz --out RUN.csv [--long]``: a trajectory as a CSV table (see
  :mod:`octo_casadi.tabular`), for R, Excel or pandas.
* ``octo-arm compare A.npz B.npz ... [--out FIG.png] [--json FILE] [--csv FILE]``: runs side by
  side, a figure and a table of their reach metrics (:mod:`octo_casadi.compare`).
* ``octo-arm sweep-plot DIR --metric M --out FIG.png``: a sweep's metric against its swept parameter.
* ``octo-arm view RUN.npz --out RUN.html``: an interactive viewer in one self-contained HTML file.
* ``octo-arm cite [RUN.npz ...] [--optimize] [--analysis] [--out FILE.bib]``: BibTeX for what was used.
* ``octo-arm sweep-index DIR [--where NAME=VALUE ...]``: a sweep's points by their parameters, with
  the files that hold each one.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from pathlib import Path

from ..parameters import ParameterError

__all__ = ["RESULTS_HANDLERS"]


def _export_csv(args: argparse.Namespace) -> int:
    from ..trajectory import Trajectory

    traj = Trajectory.load(args.run)
    layout = "long" if args.long else "wide"
    path = traj.to_csv(args.out, layout)
    print(f"octo-arm export-csv: wrote {path} ({layout}, {len(traj.t)} times, {traj.n_segments} segments)")
    return 0


def _load_runs(paths: list[str]):
    from ..trajectory import Trajectory

    return [Trajectory.load(p) for p in paths]


def _write_text(path: str, text: str) -> None:
    from ..trajectory import atomic_write

    def write(tmp: str) -> None:
        with open(tmp, "w", newline="") as fh:
            fh.write(text)

    atomic_write(path, write)


def _compare(args: argparse.Namespace) -> int:
    from ..compare import metrics_table, plot_comparison, run_names, table_csv, table_json, table_text

    if args.out:
        from ..plotting import check_dpi, figure_format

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
        from ..plotting import save_figure

        save_figure(plot_comparison(trajs, names), args.out, args.dpi)
        print(f"  figure         {args.out}")
    return 0


def _sweep_plot(args: argparse.Namespace) -> int:
    from ..compare import plot_sweep_metric
    from ..plotting import check_dpi, figure_format, save_figure

    figure_format(args.out)
    check_dpi(args.dpi)
    save_figure(plot_sweep_metric(args.sweep, args.metric, args.parameter), args.out, args.dpi)
    print(f"octo-arm sweep-plot: wrote {args.out} ({args.metric})")
    return 0


def _sweep_index(args: argparse.Namespace) -> int:
    from ..compare import read_sweep_summary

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
    from ..bibliography import citations

    text = citations(_load_runs(args.runs), optimize=args.optimize, analysis=args.analysis) + "\n"
    if args.out:
        _write_text(args.out, text)
        print(f"octo-arm cite: wrote {args.out}")
    else:
        print(text, end="")
    return 0


def _view(args: argparse.Namespace) -> int:
    from ..trajectory import Trajectory
    from ..viewer import write_viewer

    traj = Trajectory.load(args.run)
    path = write_viewer(traj, args.out)
    size = os.path.getsize(path) / 1024
    print(f"octo-arm view: wrote {path} ({len(traj.t)} frames, {size:.0f} kB; open it in any browser)")
    return 0


RESULTS_HANDLERS: dict[str, Callable[[argparse.Namespace], int]] = {
    "export-csv": _export_csv,
    "compare": _compare,
    "sweep-plot": _sweep_plot,
    "sweep-index": _sweep_index,
    "cite": _cite,
    "view": _view,
}
