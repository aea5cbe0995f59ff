"""The movement as an animation (GIF through Pillow, MP4 through ffmpeg), written atomically, and the
frame rates and playback speeds a GIF can really play at."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import PolyCollection

from ..analysis import BendPoint, bend_point
from ..model.layout import ArmLayout
from ..trajectory import Trajectory
from .figures import ACTIVATION_CMAP, emptiest_corner, outline_limits, run_title, trim_height


def animation_writer(path, fps: float):
    """The matplotlib writer for an animation file: Pillow for .gif, ffmpeg for .mp4 (if on PATH)."""
    import shutil

    from matplotlib import animation

    suffix = str(path).rsplit(".", 1)[-1].lower() if "." in str(path) else ""
    if suffix == "gif":
        return animation.PillowWriter(fps=fps)
    if suffix == "mp4":
        if shutil.which("ffmpeg") is None:
            raise ValueError(f"{str(path)!r}: writing .mp4 needs ffmpeg on PATH; use a .gif")
        return animation.FFMpegWriter(fps=fps)
    raise ValueError(f"{str(path)!r}: an animation is written as .gif (or .mp4 with ffmpeg on PATH)")


def playback_speed(trajectory: Trajectory, fps: float, every: int = 1) -> float:
    """How fast an animation plays relative to real time: simulated seconds per second of playback [-]
    (1 is real time, 0.2 five times slower)."""
    step = float(np.median(np.diff(trajectory.t))) if len(trajectory.t) > 1 else 0.0
    return fps * every * step


MAX_GIF_FPS = 25.0
"""Fastest frame rate :func:`frames_for_speed` picks (a GIF's delays are whole hundredths of a second;
browsers slow down anything under 0.02 s)."""


def gif_frame_rate(fps: float) -> float:
    """The frame rate [1/s] a GIF written at ``fps`` plays at: its frame delays are whole hundredths
    of a second, and browsers slow anything under 0.02 s down to 0.1 s, so at most 50 frames/s."""
    return 100.0 / max(2, round(100.0 / fps))


def frames_for_speed(trajectory: Trajectory, speed: float) -> tuple[float, int]:
    """``(fps, every)`` that play ``trajectory`` at ``speed`` times real time (1: real time), at most
    :data:`MAX_GIF_FPS` frames/s and with a frame delay of whole hundredths of a second, so the
    stated speed is the one a GIF plays at (:func:`playback_speed` gives it exactly)."""
    from ..parameters import ParameterError

    if not speed > 0:
        raise ParameterError(f"--speed = {speed!r} is out of range: use a number > 0 (1: real time)")
    step = float(np.median(np.diff(trajectory.t))) if len(trajectory.t) > 1 else 0.01
    every = 1
    while True:
        delay = max(1, round(100.0 * every * step / speed))  # [1/100 s]
        if 100.0 / delay <= MAX_GIF_FPS or every >= len(trajectory.t):
            return 100.0 / delay, every
        every += 1


def _rendered_frames(trajectory: Trajectory, frames: np.ndarray, bend: BendPoint, fps: float, every: int, dpi: int):
    """Yield each frame as an (H, W, 3) uint8 array: the static parts (axes, colourbar, title) are drawn
    once, then per frame only the arm, the bend point and the clock are drawn over a copy of them (blitting)."""
    corners = ArmLayout(trajectory.n_segments).compartment_corners
    pts = trajectory.points
    cmap, norm = plt.get_cmap(ACTIVATION_CMAP), matplotlib.colors.Normalize(0.0, 1.0)
    lo, hi = outline_limits(pts)
    height = 8.0 * (hi[1] - lo[1]) / (hi[0] - lo[0])
    fig, ax = plt.subplots(figsize=(9.0, min(max(height, 2.5), 9.0) + 2.0), dpi=dpi, layout="constrained")
    try:
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), xlabel="x [m]", ylabel="y [m]")
        ax.set_aspect("equal", adjustable="box")
        speed = playback_speed(trajectory, fps, every)
        how = "real time" if abs(speed - 1) < 1e-9 else f"{speed:.2g} x real time"
        ax.set_title(f"{run_title(trajectory)}\nplayback {how} ({fps:g} frames/s)", fontsize=10)
        fig.colorbar(
            matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap),
            ax=ax,
            label="activation [-]",
            location="bottom",
            shrink=0.5,
            aspect=40,
        )
        coll = PolyCollection(pts[0][corners], edgecolors="k", linewidths=0.4, animated=True)
        ax.add_collection(coll)
        (trail,) = ax.plot([], [], "-", color="k", lw=1.0, animated=True, label="bend point path")
        (dot,) = ax.plot([], [], "o", color="gold", mec="k", ms=7, zorder=5, animated=True, label="bend point")
        ax.legend(handles=[trail, dot], loc=emptiest_corner(pts[frames], lo, hi), fontsize=8)
        clock = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top", fontsize=11, animated=True)
        trim_height(fig, ax)  # every frame has this size: no empty band above the title
        canvas = fig.canvas
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        for i in frames:
            canvas.restore_region(background)
            coll.set_verts(pts[i][corners])
            coll.set_facecolor(cmap(norm(trajectory.activation[i])))
            seen = bend.present[: i + 1]
            trail.set_data(bend.position[: i + 1][seen, 0], bend.position[: i + 1][seen, 1])
            shown = bend.position[i : i + 1] if bend.present[i] else np.empty((0, 2))
            dot.set_data(shown[:, 0], shown[:, 1])
            clock.set_text(f"t = {trajectory.t[i]:.2f} s")
            for artist in (coll, trail, dot, clock):
                ax.draw_artist(artist)
            yield np.asarray(canvas.buffer_rgba())[..., :3].copy()
    finally:
        plt.close(fig)


def _write_gif(frames, tmp: str, fps: float) -> None:
    """Frames to a GIF with one palette (taken from the first frame, which holds every static colour)."""
    from PIL import Image

    images = []
    palette = None
    for rgb in frames:
        image = Image.fromarray(rgb)
        if palette is None:
            palette = image.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
        images.append(image.quantize(palette=palette, dither=Image.Dither.NONE))
    duration = 10 * round(100.0 / gif_frame_rate(fps))  # [ms], whole 1/100 s: what a GIF stores
    images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0)


def _write_mp4(frames, tmp: str, fps: float) -> None:
    """Frames to an H.264 MP4 through ffmpeg's standard input (raw RGB)."""
    import shutil
    import subprocess

    proc = None
    try:
        for rgb in frames:
            if proc is None:
                h, w = rgb.shape[:2]
                cmd = [shutil.which("ffmpeg") or "ffmpeg", "-y", "-loglevel", "error", "-f", "rawvideo"]
                cmd += ["-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-"]
                cmd += ["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p", "-f", "mp4", tmp]
                proc = subprocess.Popen(cmd, stdin=subprocess.PIPE)
            proc.stdin.write(rgb.tobytes())
    finally:
        if proc is not None:
            proc.stdin.close()
            if proc.wait() != 0:
                raise OSError(f"ffmpeg failed writing {tmp} (status {proc.returncode})")


def animate_trajectory(
    trajectory: Trajectory,
    path,
    *,
    fps: float = 20.0,
    every: int = 1,
    bend: BendPoint | None = None,
    progress: bool = True,
    dpi: int = 90,
):
    """Write the movement as an animation, atomically: arm outline coloured by activation, the bend point
    (``bend``, computed if not given) and its path so far, one frame per ``every`` output times; the title
    gives the run's parameters and the playback speed relative to real time (:func:`playback_speed`).

    ``path`` ends in .gif (Pillow) or .mp4 (ffmpeg, if on PATH); a tqdm bar counts the frames unless
    ``progress`` is False. Returns the path.
    """
    from pathlib import Path

    from tqdm import tqdm

    from ..trajectory import atomic_write

    if every < 1:
        raise ValueError(f"every = {every!r} is out of range: use an integer >= 1")
    if not fps > 0:
        raise ValueError(f"fps = {fps!r} is out of range: use a number > 0")
    animation_writer(path, fps)  # refuses an unknown suffix, or .mp4 without ffmpeg
    bend = bend if bend is not None else bend_point(trajectory)
    frames = np.arange(0, len(trajectory.t), every)
    mp4 = str(path).lower().endswith(".mp4")
    if not mp4:
        fps = gif_frame_rate(fps)  # the title states the rate the GIF plays at
    with tqdm(total=len(frames), desc="octo-arm animate", unit="frame", disable=not progress) as bar:

        def counted():
            for rgb in _rendered_frames(trajectory, frames, bend, fps, every, dpi):
                bar.update(1)
                yield rgb

        atomic_write(path, lambda tmp: (_write_mp4 if mp4 else _write_gif)(counted(), tmp, fps))
    return Path(path)
