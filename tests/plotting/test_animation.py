"""The animation (octo_casadi.plotting.animation): its stated playback speed and frame rate are the ones
a GIF plays at, every frame is there, no empty band, the legend avoids the arm."""

from __future__ import annotations

import numpy as np
import pytest

from octo_casadi import plotting
from octo_casadi.cli import main
from octo_casadi.plotting.figures import emptiest_corner


def test_animation_states_its_playback_speed_and_holds_every_frame(run, tmp_path, capsys) -> None:
    from PIL import Image

    traj, path = run
    out = tmp_path / "run.gif"
    assert main(["animate", str(path), "--out", str(out), "--every", "5", "--fps", "10", "--no-progress"]) == 0
    text = capsys.readouterr().out
    speed = 10 * 5 * 0.01  # frames/s x output steps per frame x output step [s]
    assert f"plays at {speed:.3g} x real time" in text
    assert plotting.playback_speed(traj, 10, 5) == pytest.approx(speed)
    with Image.open(out) as gif:
        assert gif.n_frames == len(range(0, len(traj.t), 5))
        assert gif.size[0] >= 700  # no longer a thumbnail
        assert gif.info["duration"] == 100
        gif.seek(0)
        first = np.asarray(gif.convert("RGB")).copy()
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"))
    assert (first != last).any(axis=2).mean() > 0.005  # the arm moved between the first and last frame


@pytest.mark.parametrize("speed", [1.0, 0.25, 0.33])
def test_speed_picks_a_frame_rate_a_gif_can_play(run, speed) -> None:
    traj, _ = run
    fps, every = plotting.frames_for_speed(traj, speed)
    assert fps <= plotting.MAX_GIF_FPS and 1000.0 / fps == pytest.approx(round(1000.0 / fps / 10) * 10)
    assert plotting.playback_speed(traj, fps, every) == pytest.approx(speed, rel=0.05)


def test_animate_at_real_time(run, tmp_path, capsys) -> None:
    from PIL import Image

    traj, path = run
    out = tmp_path / "rt.gif"
    assert main(["animate", str(path), "--out", str(out), "--speed", "1", "--no-progress"]) == 0
    assert "plays at 1 x real time" in capsys.readouterr().out
    with Image.open(out) as gif:
        played = gif.n_frames * gif.info["duration"] / 1000.0  # [s]
    assert played == pytest.approx(traj.t[-1] - traj.t[0], abs=0.05)
    assert main(["animate", str(path), "--out", str(out), "--speed", "0"]) == 2
    assert "--speed" in capsys.readouterr().err


@pytest.mark.parametrize("fps", [30.0, 60.0, 7.0])
def test_a_gif_states_the_frame_rate_it_plays_at(run, tmp_path, capsys, fps) -> None:
    """GIF delays are whole hundredths of a second (and browsers slow anything under 0.02 s down), so
    --fps 30 plays at 100/3 frames/s and --fps 60 at 50: the stated speed is the stored delay's."""
    traj, path = run
    out = tmp_path / "r.gif"
    assert main(["animate", str(path), "--out", str(out), "--fps", str(fps), "--every", "10", "--no-progress"]) == 0
    from PIL import Image

    with Image.open(out) as gif:
        delay = gif.info["duration"] / 1000.0  # [s]
    assert delay >= 0.02 and round(delay * 100) == pytest.approx(delay * 100)
    played = 10 * float(np.median(np.diff(traj.t))) / delay  # simulated seconds per second of playback
    assert f"plays at {played:.3g} x real time" in capsys.readouterr().out


def test_animation_frames_have_no_empty_band_and_the_legend_avoids_the_arm(run, tmp_path) -> None:
    """The frame starts at its title (it once had a 0.8 in blank band above it), and the legend goes
    into the corner the arm visits least (it sat on the reached arm's tip in the lower right)."""
    from PIL import Image

    traj, path = run
    out = tmp_path / "r.gif"
    assert main(["animate", str(path), "--out", str(out), "--every", "10", "--no-progress"]) == 0
    with Image.open(out) as gif:
        first = np.asarray(gif.convert("RGB"))
    ink_rows = np.flatnonzero((first < 200).any(axis=(1, 2)))
    assert ink_rows[0] < 0.15 * 90  # [px] at the animation's 90 dpi: within 0.15 in of the top
    lo, hi = np.array([0.0, 0.0]), np.array([1.0, 1.0])
    reached = np.array([[[x, 0.05] for x in np.linspace(0.3, 1.0, 8)]])  # along the bottom, to the right
    assert emptiest_corner(reached, lo, hi) == "upper right"
    curled = np.array([[[0.1, 0.9], [0.9, 0.1], [0.95, 0.95]]])
    assert emptiest_corner(curled, lo, hi) == "lower left"
