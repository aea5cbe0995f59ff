"""``octo-arm animate``'s speed: the frame renderer against matplotlib's own animation loop, in one run.

The baseline is what ``animate_trajectory`` did before: ``FuncAnimation`` with ``PillowWriter``, which
redraws the whole figure for every frame (axes, ticks, layout) at 480 px wide. The current renderer
draws the static parts once and only the arm, the bend point and the clock per frame (blitting) at
810 px wide, and writes the GIF with one palette. Both write the same frames of the standard reach
(151 frames, 0.01 s apart) to a GIF; the ratio is of wall times measured in this run.

    python scripts/benchmark_animate.py [--frames-every K] [--repeat R]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

import octo_casadi as oc  # noqa: E402
from octo_casadi.cli import run_guarded  # noqa: E402
from octo_casadi.model.layout import ArmLayout  # noqa: E402
from octo_casadi.plotting import ACTIVATION_CMAP, animate_trajectory  # noqa: E402


def matplotlib_loop(traj: oc.Trajectory, path: Path, every: int, fps: float = 20.0) -> None:
    """The former renderer: FuncAnimation + PillowWriter, a full redraw per frame (480x190 px)."""
    bend = oc.bend_point(traj)
    frames = np.arange(0, len(traj.t), every)
    corners = ArmLayout(traj.n_segments).compartment_corners
    pts = traj.points
    cmap, norm = plt.get_cmap(ACTIVATION_CMAP), matplotlib.colors.Normalize(0.0, 1.0)
    xy = pts.reshape(-1, 2)
    lo, hi = xy.min(0), xy.max(0)
    fig, ax = plt.subplots(figsize=(6, 6 * (hi[1] - lo[1]) / (hi[0] - lo[0]) + 0.8), dpi=80, layout="constrained")
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), xlabel="x [m]", ylabel="y [m]", aspect="equal")
    coll = PolyCollection(pts[0][corners], edgecolors="k", linewidths=0.4)
    ax.add_collection(coll)
    (trail,) = ax.plot([], [], "-", color="k", lw=1.0)
    (dot,) = ax.plot([], [], "o", color="gold", mec="k", ms=6, zorder=5)
    label = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top", fontsize=9)

    def draw(i: int):
        coll.set_verts(pts[i][corners])
        coll.set_facecolor(cmap(norm(traj.activation[i])))
        seen = bend.present[: i + 1]
        trail.set_data(bend.position[: i + 1][seen, 0], bend.position[: i + 1][seen, 1])
        dot.set_data(bend.position[i : i + 1, 0], bend.position[i : i + 1, 1])
        label.set_text(f"t = {traj.t[i]:.2f} s")
        return coll, trail, dot, label

    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False, repeat=False)
    anim.save(path, writer=animation.PillowWriter(fps=fps), dpi=80)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames-every", type=int, default=1, metavar="K", help="one frame per K output times")
    parser.add_argument("--repeat", type=int, default=1, metavar="R", help="alternate the two R times, keep the best")
    args = parser.parse_args()
    traj = oc.simulate()
    n = len(range(0, len(traj.t), args.frames_every))
    best = {"matplotlib loop (before)": float("inf"), "blitting renderer (now)": float("inf")}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            matplotlib_loop(traj, Path(tmp) / "before.gif", args.frames_every)
            best["matplotlib loop (before)"] = min(best["matplotlib loop (before)"], time.perf_counter() - t0)
            t0 = time.perf_counter()
            animate_trajectory(traj, Path(tmp) / "now.gif", every=args.frames_every, progress=False)
            best["blitting renderer (now)"] = min(best["blitting renderer (now)"], time.perf_counter() - t0)
    before, now = best.values()
    print(f"octo-arm animate, standard reach, {n} frames to GIF (best of {args.repeat}):")
    for name, seconds in best.items():
        print(f"  {name:<26} {seconds:6.2f} s  ({n / seconds:5.1f} frames/s)")
    print(f"  speed-up                   {before / now:6.1f} x (target >= 3)")


if __name__ == "__main__":
    raise SystemExit(run_guarded("benchmark_animate", main))
