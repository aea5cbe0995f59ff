"""Ctrl-C: finished results are kept beside the result file, which is only ever written complete."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from octo_casadi.integration.interrupt import kept_on_interrupt


def test_an_interrupted_run_keeps_its_finished_rows_beside_the_untouched_result(tmp_path) -> None:
    out = tmp_path / "result.json"
    out.write_text('{"rows": ["the committed, complete result"]}')
    rows = [{"n_segments": 10, "value": np.float64(1.5), "bad": float("nan")}]
    with pytest.raises(KeyboardInterrupt, match=r"result\.partial-.*\.json; .*result\.json is unchanged"):
        with kept_on_interrupt(out, rows, "rows"):
            raise KeyboardInterrupt
    (partial,) = tmp_path.glob("result.partial-*.json")
    assert json.loads(partial.read_text()) == [{"n_segments": 10, "value": 1.5, "bad": None}]
    assert out.read_text() == '{"rows": ["the committed, complete result"]}'


@pytest.mark.parametrize("finished", [[], {"rows": [], "other": []}, {}])
def test_nothing_finished_writes_nothing(tmp_path, finished) -> None:
    with pytest.raises(KeyboardInterrupt):
        with kept_on_interrupt(tmp_path / "r.json", finished, "rows"):
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_a_second_interruption_keeps_the_first_partial(tmp_path, monkeypatch) -> None:
    import datetime

    times = iter(["20261213T100000Z", "20261213T100001Z"])

    class Clock(datetime.datetime):
        @classmethod
        def now(cls, tz=None):
            return datetime.datetime.strptime(next(times), "%Y%m%dT%H%M%SZ").replace(tzinfo=tz)

    monkeypatch.setattr(datetime, "datetime", Clock)
    for rows in ([1, 2, 3], [1]):
        with pytest.raises(KeyboardInterrupt), kept_on_interrupt(tmp_path / "r.json", rows, "rows"):
            raise KeyboardInterrupt
    kept = sorted(json.loads(p.read_text()) for p in tmp_path.glob("r.partial-*.json"))
    assert kept == [[1], [1, 2, 3]]


def test_other_errors_pass_through_and_write_nothing(tmp_path) -> None:
    with pytest.raises(ZeroDivisionError), kept_on_interrupt(tmp_path / "r.json", [1], "rows"):
        raise ZeroDivisionError
    assert list(tmp_path.iterdir()) == []


def test_two_runs_interrupted_in_the_same_second_keep_a_partial_each(tmp_path, monkeypatch) -> None:
    """Two processes (two process ids) interrupted at the same UTC second: two partial files, each its own rows."""
    import datetime

    class Noon(datetime.datetime):
        @classmethod
        def now(cls, tz=None):
            return datetime.datetime(2026, 12, 13, 12, 0, 0, tzinfo=tz)

    monkeypatch.setattr(datetime, "datetime", Noon)
    for pid, rows in ((4242, "first"), (4243, "second")):
        monkeypatch.setattr(os, "getpid", lambda pid=pid: pid)
        with pytest.raises(KeyboardInterrupt), kept_on_interrupt(tmp_path / "r.json", [rows], "rows"):
            raise KeyboardInterrupt
    kept = sorted(json.loads(p.read_text())[0] for p in tmp_path.glob("r.partial-20261213T120000Z-*.json"))
    assert kept == ["first", "second"]


_TERMINATED_WHILE_WRITING = """
import os, signal, sys, time
from pathlib import Path
from octo_casadi.cli import run_guarded
from octo_casadi.trajectory import atomic_write

def write(tmp):
    Path(tmp).write_text("half")
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(60)

sys.exit(run_guarded("prog", lambda: atomic_write(sys.argv[1], write)))
"""


def test_sigterm_is_handled_as_ctrl_c_no_temporary_file_and_status_143(tmp_path) -> None:
    """SIGTERM in the middle of an atomic write: the temporary file is removed, the target never
    written, one line, status 143 (as a shell reports SIGTERM) instead of death by the signal."""
    proc = subprocess.run(
        [sys.executable, "-c", _TERMINATED_WHILE_WRITING, str(tmp_path / "out.txt")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 143, proc.stderr
    assert proc.stderr == "prog: interrupted (SIGTERM)\n"
    assert list(tmp_path.iterdir()) == []


def test_sigterm_outside_the_guard_is_left_alone() -> None:
    """Only inside terminate_as_interrupt is SIGTERM turned into an interrupt; the handler is restored."""
    import signal

    from octo_casadi.integration.interrupt import terminate_as_interrupt, terminated

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt), terminate_as_interrupt():
        signal.raise_signal(signal.SIGTERM)
    assert terminated() and signal.getsignal(signal.SIGTERM) is before
