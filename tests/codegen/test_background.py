"""The background build of 'auto': detached, at lower priority, found by a later run
(octo_casadi.codegen.background)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import types

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi import codegen
from octo_casadi.codegen import background
from tests.codegen.helpers import ARM, build_elsewhere, tiny

pytestmark = pytest.mark.skipif(codegen.find_compiler() is None, reason="needs a C compiler")


def test_auto_runs_on_the_vm_and_a_later_run_uses_the_library_built_meanwhile(cache) -> None:
    opts = oc.SolverOptions(duration=0.05, backend="auto")
    cold = oc.Simulator(ARM, options=opts)
    assert cold.compiled is None
    first = cold.run()
    assert first.stats["backend"] == "vm"
    logs = list(cache.glob("*.log"))
    assert len(logs) == 1  # one background build started
    deadline = time.monotonic() + 600
    while not list(cache.glob("*.json")):  # the record lands when the library is complete
        assert time.monotonic() < deadline, logs[0].read_text()
        time.sleep(0.2)
    assert "ready" in _wait_for_text(logs[0], "ready", deadline)
    warm = oc.Simulator(ARM, options=opts)
    assert warm.compiled is not None and warm.compiled.cached
    second = warm.run()
    assert second.stats["backend"] == "compiled"
    assert np.max(np.abs(second.points - first.points)) < 1e-5 * ARM.geometry.length
    assert not list(cache.glob(".job-*")) and not list(cache.glob(".build-*"))


def _wait_for_text(path, text: str, deadline: float) -> str:
    while text not in path.read_text():
        assert time.monotonic() < deadline, path.read_text()
        time.sleep(0.1)
    return path.read_text()


@pytest.mark.skipif(not hasattr(os, "nice"), reason="needs os.nice")
def test_the_background_build_runs_at_lower_priority_from_its_start(cache, monkeypatch) -> None:
    """The detached build's process is lowered before Python starts in it (so its imports yield to
    the run it was started beside), by BACKGROUND_NICENESS."""
    started = []

    class Recorder:
        def __init__(self, cmd, **kwargs) -> None:
            started.append((cmd, kwargs))

    monkeypatch.setattr(background.subprocess, "Popen", Recorder)
    assert codegen.build_in_background(tiny()) is not None
    monkeypatch.undo()  # the real Popen again (background.subprocess is the subprocess module)
    [(cmd, kwargs)] = started
    assert cmd[1:3] == ["-m", "octo_casadi.codegen"]
    probe = [sys.executable, "-c", "import os; print(os.nice(0))"]
    seen = subprocess.run(probe, preexec_fn=kwargs["preexec_fn"], capture_output=True, text=True, check=True)
    assert int(seen.stdout) == min(os.nice(0) + codegen.BACKGROUND_NICENESS, 19)


@pytest.mark.skipif(not background.AUTOGROUP.exists(), reason="needs Linux's autogroup scheduler")
def test_the_background_builds_own_session_is_lowered_too_and_never_the_callers(cache) -> None:
    """Where the scheduler groups by session, the build's new session is a group as heavy as the
    user's whole session unless its niceness is lowered as well; the caller's group stays as it was."""
    probe = [sys.executable, "-c", "print(open('/proc/self/autogroup').read(), end='')"]
    mine = background.AUTOGROUP.read_text()
    if len(mine.split()) != 3:  # some sandboxed kernels show the file but keep it empty
        pytest.skip(f"/proc/self/autogroup reads {mine!r}, not '/autogroup-N nice K'")
    run = dict(preexec_fn=background._lower_priority, capture_output=True, text=True, check=True)
    detached = subprocess.run(probe, start_new_session=True, **run).stdout
    assert detached.split()[-1] == str(codegen.BACKGROUND_NICENESS) and detached.split()[0] != mine.split()[0]
    same_session = subprocess.run(probe, **run).stdout
    assert same_session == mine and background.AUTOGROUP.read_text() == mine


def test_builds_asked_for_in_a_deferred_block_start_as_it_ends_each_checked_again(cache, monkeypatch) -> None:
    """In a deferred_builds block a build is promised (its log) but started only as the block ends,
    and not at all if another process built the library meanwhile; outside, builds start at once."""
    started: list[str] = []
    record = types.SimpleNamespace(**{**vars(subprocess), "Popen": lambda cmd, **kwargs: started.append(cmd[-1])})
    monkeypatch.setattr(background, "subprocess", record)  # the build's Popen only (build_elsewhere runs one)
    with codegen.deferred_builds():
        assert codegen.build_in_background(tiny()) is not None
        with codegen.deferred_builds():  # nested: the outer block starts them
            assert codegen.build_in_background(tiny("other")) is not None
        assert started == []
        build_elsewhere()  # tiny's library, built by another process while the block ran
    assert len(started) == 1 and "/.job-other_" in started[0]
    assert codegen.build_in_background(tiny("third")) is not None
    assert len(started) == 2 and "/.job-third_" in started[1]
