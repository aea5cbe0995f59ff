"""The HTML viewer: one self-contained file whose slider moves the arm, checked in headless Chromium."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.cli import main
from octo_casadi.trajectory import Trajectory
from octo_casadi.viewer import viewer_html
from tests.problems import quick_reach

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    traj = quick_reach(duration=0.4)
    return traj, traj.save(tmp_path_factory.mktemp("run") / "run.npz")


def _data(page: str) -> dict:
    return json.loads(re.search(r'<script id="run-data" type="application/json">(.*?)</script>', page, re.S)[1])


def test_view_writes_one_self_contained_page_holding_the_run(run, tmp_path, capsys) -> None:
    traj, path = run
    out = tmp_path / "run.html"
    assert main(["view", str(path), "--out", str(out)]) == 0
    assert "open it in any browser" in capsys.readouterr().out
    page = out.read_text()
    assert not re.search(r"<link|\bsrc=|\bhref=|@import|url\(http", page)  # nothing fetched from anywhere
    data = _data(page)
    np.testing.assert_allclose(data["ventral"], traj.ventral, atol=1e-6)
    np.testing.assert_allclose(data["activation"], traj.activation, atol=1e-6)
    bend = oc.bend_point(traj)
    assert [b is not None for b in data["bend"]] == bend.present.tolist()
    assert "6 segments" in page and "ac_t 0.3 s" in page
    assert main(["view", str(path), "--out", str(tmp_path / "run.png")]) == 2
    assert ".html" in capsys.readouterr().err


def _chromium(tmp_path, *args: str) -> subprocess.CompletedProcess:
    profile = tmp_path / "profile"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
    cmd += ["--no-first-run", f"--user-data-dir={profile}", "--virtual-time-budget=3000", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")
def test_the_slider_moves_the_arm_in_a_browser(run, tmp_path) -> None:
    from PIL import Image

    traj, _ = run
    page = tmp_path / "run.html"
    page.write_text(viewer_html(traj))
    data = _data(page.read_text())
    k = 25
    dom = _chromium(tmp_path, "--dump-dom", f"{page.as_uri()}#frame={k}").stdout
    assert f'data-frame="{k}"' in dom, dom[-2000:]
    assert f"t = {traj.t[k]:.3f} s" in dom

    def drawn(i: int, html_text: str) -> np.ndarray:
        points = re.search(rf'<polygon[^>]*data-segment="{i}"[^>]*points="([^"]+)"', html_text)
        if points is None:  # attribute order is the browser's
            points = re.search(rf'<polygon[^>]*points="([^"]+)"[^>]*data-segment="{i}"', html_text)
        return np.array([[float(c) for c in p.split(",")] for p in points[1].split()])

    # segment 3's outline as the page draws it at frame k: the trajectory's corners mapped to the screen
    v, d = traj.ventral[k], traj.dorsal[k]
    corners = np.array([v[2], v[3], d[3], d[2]])
    sx = data["margin"] + (corners[:, 0] - data["lo"][0]) * data["scale"]
    sy = data["height"] - data["margin"] - (corners[:, 1] - data["lo"][1]) * data["scale"]
    np.testing.assert_allclose(drawn(3, dom), np.column_stack([sx, sy]), atol=0.02)
    first = _chromium(tmp_path, "--dump-dom", f"{page.as_uri()}#frame=0").stdout
    assert not np.allclose(drawn(6, first), drawn(6, dom))  # the slider moved the tip
    shot = tmp_path / "shot.png"
    _chromium(tmp_path, f"--screenshot={shot}", "--window-size=1000,700", f"{page.as_uri()}#frame={k}")
    with Image.open(shot) as im:
        pixels = np.asarray(im.convert("RGB"))
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 20  # a drawing, not a blank page
    warm = (pixels[..., 0] > 180) & (pixels[..., 2] < 150)  # the activated (red-orange) compartments
    assert warm.sum() > 100


def test_the_page_loads_a_run_with_no_bend(tmp_path) -> None:
    traj = oc.simulate(
        oc.ArmParameters(geometry=oc.GeometryParameters(n_segments=4)),
        oc.TravellingWave(ac_a=0.0),
        oc.SolverOptions(duration=0.05),
    )
    data = _data(viewer_html(Trajectory.load(traj.save(tmp_path / "still.npz"))))
    assert len(data["t"]) == len(traj.t) and all(isinstance(b, list | type(None)) for b in data["bend"])
