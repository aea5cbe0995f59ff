"""The starts of a free-form solve on processes (octo_casadi.optimal_control.parallel_starts).

What could be wrong and is checked, on the CI hold task cut at a few IPOPT iterations:

* a start solved in a worker process gives the answer it gives in the driver (the worker
  rebuilds the transcription from parameters: a different problem would show here);
* the records come back in the order the starts were asked for, whichever finished first;
* Ctrl-C in the driver stops the workers at once (none is left running) instead of waiting
  for their starts to end;
* ``--workers`` out of range is refused in one line.
"""

from __future__ import annotations

import functools
import multiprocessing
import signal

import numpy as np
import pytest

from octo_casadi.cli import main
from octo_casadi.optimal_control import ControlGrid, Objective, Task, free_form_task, solve_task
from octo_casadi.optimal_control.parallel_starts import StartSpec, run_starts_in_processes
from octo_casadi.optimal_control.verification import pulse_field
from tests.problems import small_params

TASK = Task("hold", 0.2, hold=0.05, report_extra=0.0)
BUILD = free_form_task.build_transcription


def solve(workers: int):
    return solve_task(
        TASK,
        small_params(4),
        method="single-shooting",
        grid=ControlGrid(2),
        mesh=1,
        smoothing=(0.0,),
        starts=("zero", "pulse"),
        max_iter=3,
        check_mesh=False,
        workers=workers,
    )


def test_starts_on_two_processes_give_the_answers_of_one_after_the_other(monkeypatch):
    """The workers map their Hessians on one thread, and so does the serial solve here. Even so
    the answers after 3 iterations are not equal bit for bit: a start solved after another on the
    same transcription differs from one solved on a fresh one (measured: 2.5e-4 relative in the
    pulse start's effort; what carries over between solves is not traced). A worker solving a
    different problem (another objective scale: 3%, another start: 70%) would differ far more."""
    parallel = solve(2)
    monkeypatch.setattr(free_form_task, "build_transcription", functools.partial(BUILD, threads=1))
    serial = solve(1)
    assert [r["start"] for r in parallel.starts] == ["zero", "pulse"]
    for a, b in zip(serial.starts, parallel.starts, strict=True):
        assert a["start"] == b["start"] and a["status"] == b["status"] and a["iterations"] == b["iterations"]
        assert b["effort"] == pytest.approx(a["effort"], rel=1e-3)
        assert b["hold_min_straightness"] == pytest.approx(a["hold_min_straightness"], abs=1e-3)
    # the first start of each (zero) ran on a fresh transcription in both: the same numbers
    assert parallel.starts[0]["effort"] == serial.starts[0]["effort"]
    assert parallel.status == serial.status and not parallel.certification["interrupted"]


def test_ctrl_c_in_the_driver_stops_the_workers_at_once():
    """The first reported iteration raises KeyboardInterrupt (what Ctrl-C does in the driver): it
    propagates, the workers (each still in its IPOPT run of up to 200 iterations) are killed rather
    than waited for, and none is left alive. Judged by the workers' exit codes, not by a clock."""
    n_segments = 4
    grid = ControlGrid(2)
    t_grid = grid.times(TASK)
    solve_kw = {"smoothing": (0.0,), "max_iter": 200, "print_level": 0, "objective_scale": 0.1, "deferred_eig": True}
    spec = StartSpec(TASK, small_params(n_segments), "single-shooting", grid, 1, Objective(), "mesh", solve_kw)
    fields = {"pulse": pulse_field(t_grid, n_segments, TASK), "zero": np.zeros((len(t_grid) - 1, n_segments))}
    before = {p.pid for p in multiprocessing.active_children()}
    workers: list[multiprocessing.Process] = []

    def tick(k: int, f: float, start: str) -> None:
        workers.extend(p for p in multiprocessing.active_children() if p.pid not in before)
        raise KeyboardInterrupt

    done: dict = {}
    with pytest.raises(KeyboardInterrupt):
        run_starts_in_processes(spec, fields, 2, tick, done)
    assert workers  # an iteration was reported while the workers ran
    assert done == {}  # no start had finished: nothing is made up
    assert all(p.exitcode == -signal.SIGKILL for p in workers), [p.exitcode for p in workers]
    alive = [p for p in multiprocessing.active_children() if p.pid not in before and p.is_alive()]
    assert alive == []


@pytest.mark.parametrize("value", ["0", "65", "x"])
def test_cli_free_form_refuses_a_bad_workers_count_in_one_line(value, capsys):
    with pytest.raises(SystemExit) as info:
        code = main(["free-form", "--target-time", "0.5", "--workers", value, "--no-progress"])
        raise SystemExit(code)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--workers" in err[0]


def test_solve_task_refuses_a_bad_workers_count():
    with pytest.raises(ValueError, match="workers = 0 is out of range"):
        solve_task(TASK, small_params(4), method="single-shooting", workers=0)


def test_a_start_whose_worker_died_says_why_and_what_to_try():
    from concurrent.futures.process import BrokenProcessPool

    from octo_casadi.optimal_control.parallel_starts import failed_start

    rec = failed_start("pulse", BrokenProcessPool("A process in the process pool was terminated abruptly"))
    assert rec["start"] == "pulse" and rec["status"] == "solver_failed" and not rec["verified"]
    assert 'if __name__ == "__main__":' in rec["message"] and "workers=1" in rec["message"]
    other = failed_start("zero", ValueError("bad"))
    assert other["message"] == "its worker process raised ValueError: bad"
