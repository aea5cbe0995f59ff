"""Trajectory container and its .npz file format: derived quantities, atomic save, robust load."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi import trajectory as trajectory_module
from octo_casadi.trajectory import FORMAT_VERSION, atomic_write
from tests.problems import small_params

N = 4


def synthetic(n_times: int = 3) -> oc.Trajectory:
    """A straight arm translated rigidly along y (a valid trajectory without integrating anything)."""
    g = oc.build_geometry(small_params(N))
    pts = oc.straight_points(g)
    t = np.linspace(0.0, 0.2, n_times)
    shift = np.stack([np.zeros(n_times), 0.01 * t], axis=1)[:, None, :]
    ventral = pts[None, 0::2] + shift
    dorsal = pts[None, 1::2] + shift
    vel = np.zeros_like(ventral)
    vel[..., 1] = 0.01
    return oc.Trajectory(
        t=t,
        ventral=ventral,
        dorsal=dorsal,
        ventral_velocity=vel,
        dorsal_velocity=vel.copy(),
        pressure=np.ones((n_times, N)),
        activation=np.zeros((n_times, N)),
        metadata={"status": "success", "message": "", "stats": {"steps": 7}, "params": {"a": [1, 2.5, None]}},
    )


def test_points_interleave_ventral_and_dorsal():
    """points[:, 2i] is ventral i, points[:, 2i+1] dorsal i (the model's layout); centre line is their mean."""
    tr = synthetic()
    assert tr.points.shape == (3, 2 * (N + 1), 2)
    assert np.array_equal(tr.points[:, 0::2], tr.ventral) and np.array_equal(tr.points[:, 1::2], tr.dorsal)
    assert np.allclose(tr.centreline[..., 1], 0.01 * tr.t[:, None])
    assert tr.n_segments == N


def test_rigid_translation_has_no_area_drift():
    """Areas of a rigidly moved arm are those of the straight arm (trapezoids); area_drift is ~0."""
    tr = synthetic()
    g = oc.build_geometry(small_params(N))
    expected = g.segment_length * 0.5 * (g.width[:-1] + g.width[1:])
    assert np.allclose(tr.areas(), expected[None, :], rtol=1e-12)
    assert tr.area_drift() < 1e-12


def test_area_drift_detects_a_squeezed_compartment():
    """Moving one dorsal mass inwards by 10% of the half-width changes an area, and area_drift sees it."""
    tr = synthetic()
    dorsal = tr.dorsal.copy()
    dorsal[-1, 2, 1] *= 0.9
    squeezed = oc.Trajectory(**{**tr.__dict__, "dorsal": dorsal})
    assert squeezed.area_drift() > 0.01


def test_status_defaults_and_accessors():
    """A trajectory without metadata counts as successful; message and stats default to empty."""
    tr = oc.Trajectory(**{**synthetic().__dict__, "metadata": {}})
    assert tr.success and tr.status == "success" and tr.message == "" and tr.stats == {}


def test_save_load_round_trip(tmp_path):
    """Every array and the metadata survive save/load exactly; the format is recorded."""
    tr = synthetic()
    path = tr.save(tmp_path / "sub" / "traj.npz")  # creates the directory
    assert path == tmp_path / "sub" / "traj.npz"
    back = oc.Trajectory.load(path)
    for name in trajectory_module.ARRAYS:
        assert np.array_equal(getattr(back, name), getattr(tr, name))
    assert back.metadata["params"] == tr.metadata["params"]
    assert back.metadata["format_version"] == FORMAT_VERSION
    assert back.metadata["format"] == "octo_casadi.trajectory"
    assert "format_version" not in tr.metadata  # saving does not modify the trajectory


def test_atomic_save_leaves_no_temporary_files(tmp_path):
    """After saving (and overwriting) only the target file is in the directory."""
    tr = synthetic()
    tr.save(tmp_path / "a.npz")
    tr.save(tmp_path / "a.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz"]


def test_failed_save_keeps_the_old_file(tmp_path, monkeypatch):
    """If writing fails, the previous file is untouched and the temporary file is removed."""
    path = tmp_path / "a.npz"
    synthetic(3).save(path)
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(OSError, match="disk full"):
        synthetic(5).save(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz"]


def test_saved_file_is_a_plain_npz(tmp_path):
    """The file is an ordinary (zip) .npz readable without octo_casadi, metadata a JSON string."""
    path = synthetic().save(tmp_path / "p.npz")
    assert zipfile.is_zipfile(path)
    with np.load(path, allow_pickle=False) as data:
        assert set(data.files) == {"metadata", *trajectory_module.ARRAYS}
        assert json.loads(str(data["metadata"]))["stats"] == {"steps": 7}


def test_atomic_write_under_a_file_names_the_file_that_is_in_the_way(tmp_path):
    blocker = tmp_path / "results"
    blocker.write_text("a file, not a directory")
    with pytest.raises(NotADirectoryError, match=f"{blocker} is not a directory"):
        atomic_write(blocker / "deeper" / "run.json", lambda tmp: Path(tmp).write_text("{}"))
    assert blocker.read_text() == "a file, not a directory"


def test_written_files_get_the_usual_permissions(tmp_path) -> None:
    import os

    from octo_casadi.trajectory import atomic_write

    path = atomic_write(tmp_path / "f.txt", lambda tmp: open(tmp, "w").write("x"))
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
