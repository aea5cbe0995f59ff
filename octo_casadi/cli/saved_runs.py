"""The commands that read one saved run and measure or draw it:

* ``octo-arm analyze RUN.npz [--json FILE]``: the reach metrics (see
  :func:`octo_casadi.analysis.reach_metrics` and docs/analysis.md), optionally as JSON.
* ``octo-arm plot RUN.npz --kind KIND --out FILE``: a figure (snapshots, bend-path, velocity,
  activation, muscle-lengths).
* ``octo-arm animate RUN.npz --out FILE.gif``: the movement as an animation (.mp4 with ffmpeg).
"""

from __future__ import annotations

import argparse
import os

from ..analysis import AnalysisError
from ..parameters import ParameterError
from .parser import PLOT_KINDS
from .simulate import check_snapshots

__all__ = ["analyze_command", "animate_command", "plot_command"]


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
    from ..trajectory import Trajectory

    traj = Trajectory.load(path)
    if need_params and not isinstance(traj.metadata.get("params"), dict):
        raise AnalysisError(
            f"{path!r} has no 'params' in its metadata: the measures need the arm it was simulated with; "
            "rerun the simulation with octo-arm simulate --out to get a complete file"
        )
    return traj


def _check_window_fits(opts: dict, traj) -> None:
    """A velocity window longer than the run would be cut to the run without a word: refuse it."""
    span = float(traj.t[-1] - traj.t[0]) if len(traj.t) > 1 else 0.0
    if "window" in opts and opts["window"] > span:
        raise ParameterError(
            f"--velocity-window = {opts['window']:g} s is out of range for this run: use a time in (0, {span:g}] s "
            "(the run's length; the default is 0.1 s)"
        )


def analyze_command(args: argparse.Namespace) -> int:
    import json

    from ..analysis import metrics_summary, reach_metrics
    from ..trajectory import atomic_write

    opts = _bend_options(args)
    traj = _load_run(args.run, need_params=True)
    _check_window_fits(opts, traj)
    m = reach_metrics(traj, **opts)
    print(f"octo-arm analyze: {args.run} ({m['status']}, {m['n_segments']} segments, {m['duration']:.3f} s)")
    print(metrics_summary(m))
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


def plot_command(args: argparse.Namespace) -> int:
    from .. import plotting

    check_snapshots(args.snapshots)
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


def animate_command(args: argparse.Namespace) -> int:
    from ..plotting import animate_trajectory, animation_writer, frames_for_speed, gif_frame_rate, playback_speed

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
