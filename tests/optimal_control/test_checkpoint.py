"""Checkpoints of a free-form solve's starts (octo_casadi.optimal_control.checkpoint).

What could be wrong and is checked:

* a checkpoint directory of another problem is refused, naming it; a file is refused; another
  field given under the same start name is a new start;
* an iterate is kept as a field file ``--start-field`` reads, clipped into [0, 1] (IPOPT relaxes
  the bounds by 1e-8), with its iteration;
* the barrier parameter a warm resume begins at is the central path's complementarity;
* a start stopped by ``max_iter`` keeps its latest iterate and no finished result; run again, it
  resumes warm from that iterate (its record says from which iteration) and converges to the
  minimum of a start that was never stopped; run a third time, the finished start is taken from
  its file without any IPOPT iteration; ``checkpoint_report`` says where the start stood each time;
* (slow) a start stopped in its second smoothing stage resumes in that stage alone.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.optimal_control import ControlGrid, Task, load_field
from octo_casadi.optimal_control.checkpoint import StartCheckpoints, barrier_estimate, checkpoint_report
from tests.problems import small_params

PROBLEM = {"task": "hold", "segments": 4}


def test_another_problems_directory_and_a_file_are_refused(tmp_path):
    StartCheckpoints(tmp_path / "run", PROBLEM)
    StartCheckpoints(tmp_path / "run", dict(PROBLEM))  # the same problem: accepted
    with pytest.raises(oc.ParameterError, match="checkpoint = .*run' holds another problem's starts"):
        StartCheckpoints(tmp_path / "run", PROBLEM | {"segments": 8})
    (tmp_path / "file").write_text("x")
    with pytest.raises(oc.ParameterError, match="checkpoint = .*file' is a file: give a directory"):
        StartCheckpoints(tmp_path / "file", PROBLEM)


def test_an_iterate_is_a_field_file_clipped_into_the_bounds(tmp_path):
    kept = StartCheckpoints(tmp_path, PROBLEM)
    t_grid = np.array([0.0, 0.1, 0.2])
    a = np.array([[-5e-9, 0.5], [1.0 + 5e-9, 0.25]])
    lam_x = np.array([-1e-3, 0.0, 2e-3, 0.0])
    kept.iterate_writer("wave", t_grid)(a, 7, 0.01, {"stage": 1, "lam_g": np.array([0.5]), "lam_x": lam_x})
    t_file, a_file = load_field(kept.iterate_path("wave"))
    assert np.array_equal(t_file, t_grid) and np.array_equal(a_file, np.clip(a, 0, 1))
    it = kept.latest_iterate("wave")
    assert it.iteration == 7 and it.stage == 1 and np.array_equal(it.field, a_file)
    assert np.array_equal(it.lam_x, lam_x) and np.array_equal(it.lam_g, [0.5])
    assert kept.latest_iterate("zero") is None and kept.finished("wave") is None
    kept.done_path("wave").write_bytes(b"not a pickle")
    assert kept.finished("wave") is None  # an unreadable file is not a finished start


def test_another_field_given_under_the_same_name_is_a_new_start(tmp_path):
    one, other = np.zeros((2, 4)), np.full((2, 4), 0.1)
    first = StartCheckpoints(tmp_path, PROBLEM, {"file": one})
    first.iterate_writer("file", np.array([0.0, 0.1, 0.2]))(one, 5, 0.0)
    assert StartCheckpoints(tmp_path, PROBLEM, {"file": one}).latest_iterate("file").iteration == 5
    assert StartCheckpoints(tmp_path, PROBLEM, {"file": other}).latest_iterate("file") is None
    assert first.iterate_path("wave").name == "wave.iterate.npz"  # the standard starts keep their names


def test_the_barrier_estimate_is_the_central_paths_complementarity():
    """On IPOPT's central path z_L (u - 0) = z_U (1 - u) = mu for every control; CasADi's lam_x is
    z_U - z_L. Controls near a bound give mu back; the mid-range ones (near-cancelling) are left out."""
    mu = 3e-4
    u = np.array([1e-3, 0.02, 0.5, 0.6, 0.97])
    lam_x = mu / (1 - u) - mu / u
    assert barrier_estimate(u, lam_x) == pytest.approx(mu, rel=0.05)
    assert barrier_estimate(np.array([0.5]), np.array([0.0])) == 1e-2  # nothing near a bound
    assert barrier_estimate(np.array([1e-12]), np.array([-1.0])) == 1e-9  # clipped from below


def test_a_stopped_start_resumes_from_its_checkpoint_and_a_finished_one_is_kept(tmp_path, monkeypatch):
    from octo_casadi.optimal_control import solve_task
    from octo_casadi.optimal_control.shooting import ShootingTranscription

    task = Task("hold", 0.2, hold=0.05, report_extra=0.0)
    common = {
        "method": "single-shooting",
        "grid": ControlGrid(2),
        "mesh": 1,
        "smoothing": (0.0,),
        "starts": ("wave",),
        "check_mesh": False,
        "checkpoint": tmp_path / "ci",
    }
    stopped = solve_task(task, small_params(4), max_iter=3, **common)
    directory = tmp_path / "ci"
    assert stopped.starts[0]["ipopt_status"] == "Maximum_Iterations_Exceeded"
    _, field = load_field(directory / "wave.iterate.npz")
    with np.load(directory / "wave.iterate.npz") as data:
        assert json.loads(str(data["metadata"]))["iteration"] == 3
    assert not (directory / "wave.done.pickle").exists()
    (row,) = checkpoint_report(directory)
    assert row["start"] == "wave" and row["state"] == "unfinished" and row["iteration"] == 3
    assert np.allclose(field, stopped.activation, atol=1e-8)  # the last iterate is the returned point
    resumed = solve_task(task, small_params(4), max_iter=40, **common)
    rec = resumed.starts[0]
    assert rec["resumed_from_iteration"] == 3 and rec["ipopt_status"] == "Solve_Succeeded", rec
    assert 1e-9 <= rec["resumed_warm_mu"] <= 0.1  # warm: from the iterate's multipliers
    # the resumed start reaches the minimum a start never stopped reaches (1e-5: IPOPT's tol)
    whole = solve_task(task, small_params(4), max_iter=40, **(common | {"checkpoint": None}))
    assert abs(resumed.effort - whole.effort) <= 1e-5 * whole.effort, (resumed.effort, whole.effort)
    assert (directory / "wave.done.pickle").is_file()
    (row,) = checkpoint_report(directory)
    assert row["state"] == "finished" and row["ipopt_status"] == "Solve_Succeeded" and row["effort"] == resumed.effort
    with np.load(directory / "wave.iterate.npz") as data:  # counted on from iteration 3
        assert json.loads(str(data["metadata"]))["iteration"] == 3 + rec["iterations"]
    # a third run takes the finished start as it was: no IPOPT at all
    monkeypatch.setattr(ShootingTranscription, "solve", lambda *a, **k: pytest.fail("solved again"))
    again = solve_task(task, small_params(4), max_iter=40, **common)
    assert again.effort == resumed.effort and again.starts[0] == rec
    with pytest.raises(oc.ParameterError, match="holds another problem's starts"):
        solve_task(Task("hold", 0.2, hold=0.06, report_extra=0.0), small_params(4), max_iter=40, **common)


@pytest.mark.slow
def test_a_start_stopped_in_its_second_smoothing_stage_resumes_in_that_stage(tmp_path):
    """Two smoothing stages (eps = 0.05, then the exact model), each cut at 1 iteration: the kept
    iterate is the second stage's, and the resumed start runs that stage alone."""
    from octo_casadi.optimal_control import solve_task

    task = Task("hold", 0.2, hold=0.05, report_extra=0.0)
    common = {"method": "single-shooting", "grid": ControlGrid(2), "mesh": 1, "smoothing": (0.05, 0.0)}
    common |= {"starts": ("wave",), "check_mesh": False, "checkpoint": tmp_path}
    first = solve_task(task, small_params(4), max_iter=1, **common)
    assert len(first.starts[0]["ipopt_log"]) == 2
    with np.load(tmp_path / "wave.iterate.npz") as data:
        assert json.loads(str(data["metadata"]))["stage"] == 1
    resumed = solve_task(task, small_params(4), max_iter=1, **common)
    rec = resumed.starts[0]
    assert rec["resumed_warm_mu"] is not None and len(rec["ipopt_log"]) == 1  # the exact model's stage only
    with np.load(tmp_path / "wave.iterate.npz") as data:
        assert json.loads(str(data["metadata"]))["stage"] == 1  # still the second stage, counted on
