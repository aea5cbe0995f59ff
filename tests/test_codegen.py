"""Compiled backend: generated C gives the SX model's trajectory, is cached, and fails clearly."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi import codegen

pytestmark = pytest.mark.skipif(codegen.find_compiler() is None, reason="needs a C compiler")

ROOT = Path(__file__).resolve().parents[1]
ARM = oc.ArmParameters().replace(geometry=oc.GeometryParameters(n_segments=5))


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("OCTO_CASADI_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.mark.parametrize("solver", ["idas", "cvodes"])
def test_compiled_matches_virtual_machine(cache, solver) -> None:
    opts = oc.SolverOptions(solver=solver, duration=0.4, rtol=1e-8, atol=1e-10)
    vm = oc.simulate(ARM, oc.TravellingWave(ac_t=0.3), opts)
    sim = oc.Simulator(ARM, oc.TravellingWave(ac_t=0.3), opts.replace(backend="compiled"))
    compiled = sim.run()
    assert compiled.stats["backend"] == "compiled" and not compiled.stats["compiled_cached"]
    # same equations, different rounding: they differ by the integration error only (~1e-8 L at rtol 1e-8)
    assert np.max(np.abs(compiled.points - vm.points)) < 1e-6 * ARM.geometry.length
    np.testing.assert_allclose(compiled.pressure, vm.pressure, rtol=1e-5, atol=1e-6 * np.abs(vm.pressure).max())


def test_cache_is_reused_and_keyed_by_model(cache) -> None:
    opts = oc.SolverOptions(duration=0.05, backend="compiled")
    first = oc.Simulator(ARM, options=opts)
    again = oc.Simulator(ARM, options=opts)
    assert not first.compiled.cached and again.compiled.cached
    assert again.compiled.library == first.compiled.library and again.compiled.compile_time == 0.0
    other = oc.Simulator(ARM.replace(drag=ARM.drag.replace(c_tan=0.05)), options=opts)
    assert other.compiled.library != first.compiled.library  # a different model never loads a stale library
    assert len(list(cache.glob("*.so"))) == 2 and not list(cache.glob("tmp*"))


def test_missing_compiler_is_a_clear_error(cache, monkeypatch) -> None:
    monkeypatch.setattr(codegen.shutil, "which", lambda name: None)
    with pytest.raises(codegen.CompilerError, match="no C compiler found.*backend='vm'"):
        oc.Simulator(ARM, options=oc.SolverOptions(backend="compiled"))


# ------------------------------------------------------------------ the cache: damage, kills, concurrency
def _tiny(name: str = "tiny") -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.sin(x) * ca.sum1(x)])


def _evaluates(compiled: codegen.CompiledFunction) -> bool:
    x = np.array([0.1, 0.2, 0.3])
    return bool(np.allclose(np.asarray(compiled.function(x)).ravel(), np.sin(x) * x.sum()))


@pytest.mark.parametrize(
    "damage",
    [
        pytest.param(lambda lib: lib.write_bytes(lib.read_bytes()[: lib.stat().st_size // 2]), id="truncated"),
        pytest.param(lambda lib: lib.write_bytes(b"\x7fELF garbage" * 1000), id="garbage"),
        pytest.param(lambda lib: lib.write_bytes(b""), id="zero-bytes"),
        pytest.param(lambda lib: lib.with_suffix(".json").unlink(), id="no-record"),
    ],
)
def test_a_damaged_library_is_rebuilt_not_loaded(cache, damage) -> None:
    library = _build_elsewhere()  # built by another process: this one never mapped it
    damage(library)
    again = codegen.compile_function(_tiny())  # a truncated library, if loaded, would kill the process (SIGBUS)
    assert not again.cached and again.library == library and _evaluates(again)
    assert codegen.compile_function(_tiny()).cached  # and the rebuilt one is trusted next time


TINY_BUILD = (
    "from tests.test_codegen import _tiny\nfrom octo_casadi import codegen\n"
    "c = codegen.compile_function(_tiny())\nprint(c.cached, c.library)\n"
)


def _build_elsewhere() -> Path:
    """The tiny function's library, built into the cache by a separate process."""
    run = subprocess.run([sys.executable, "-c", TINY_BUILD], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    return Path(run.stdout.split()[-1])


def test_a_damaged_library_in_a_fresh_process_does_not_crash_it(cache) -> None:
    arm_run = (
        "import octo_casadi as oc\n"
        "arm = oc.ArmParameters().replace(geometry=oc.GeometryParameters(n_segments=3))\n"
        "t = oc.simulate(arm, options=oc.SolverOptions(duration=0.02, backend='compiled'))\n"
        "print(t.stats['compiled_cached'])\n"
    )
    run = subprocess.run([sys.executable, "-c", arm_run], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    (library,) = cache.glob("*.so")
    library.write_bytes(library.read_bytes()[:4096])  # truncated: mapping it would raise SIGBUS
    run = subprocess.run([sys.executable, "-c", arm_run], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split()[-1] == "False" and "compiling the 3-segment model" in run.stderr


def test_leftovers_of_killed_builds_are_removed(cache) -> None:
    library = _build_elsewhere()
    stem = library.stem
    library.with_suffix(".json").unlink()  # forces a rebuild
    mine = cache / f".build-{stem}-99999"
    mine.mkdir()
    (mine / "equations.c").write_text("half a file")
    legacy = cache / "tmpabc123"  # an older version's build folder
    legacy.mkdir()
    os.utime(legacy, (time.time() - 2 * codegen.STALE_AFTER,) * 2)
    recent = cache / "tmpfresh"  # may belong to a build of an older version running now
    recent.mkdir()
    assert not codegen.compile_function(_tiny()).cached
    assert not mine.exists() and not legacy.exists() and recent.exists()


SLOW_CC = """#!/bin/sh
touch "$MARK"
sleep 60
exec {cc} "$@"
"""


def test_sigkill_during_a_compile_leaves_nothing_to_trip_over(cache, tmp_path) -> None:
    slow = tmp_path / "slowcc"
    slow.write_text(SLOW_CC.format(cc=codegen.find_compiler()))
    slow.chmod(0o755)
    mark = tmp_path / "compiling"
    env = {**os.environ, "CC": str(slow), "MARK": str(mark)}
    code = "from tests.test_codegen import _tiny\nfrom octo_casadi import codegen\ncodegen.compile_function(_tiny())\n"
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, cwd=ROOT, start_new_session=True)
    deadline = time.monotonic() + 300
    while not mark.exists():
        assert proc.poll() is None and time.monotonic() < deadline, "the build never reached the compiler"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # mid-compile, with its compilers: the lock dies, the build folder stays
    proc.wait()
    assert list(cache.glob(".build-*")) and not list(cache.glob("*.so"))
    compiled = codegen.compile_function(_tiny())  # the lock is free: no wait, the library is built
    assert not compiled.cached and _evaluates(compiled)
    assert not list(cache.glob(".build-*")) and not list(cache.glob("tmp*"))


def test_concurrent_processes_build_a_library_once(cache) -> None:
    procs = [
        subprocess.Popen([sys.executable, "-c", TINY_BUILD], cwd=ROOT, stdout=subprocess.PIPE, text=True)
        for _ in range(3)
    ]
    outs = [p.communicate(timeout=600)[0].split()[-2] for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert outs.count("False") == 1, outs  # one built it, the others waited for it or found it
    assert len(list(cache.glob("*.so"))) == 1 and not list(cache.glob(".build-*"))


def test_an_unusable_cache_is_an_error_naming_octo_casadi_cache(tmp_path, monkeypatch) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("OCTO_CASADI_CACHE", str(blocker))
    with pytest.raises(codegen.CompilerError, match=f"{blocker}.*OCTO_CASADI_CACHE"):
        codegen.compile_function(_tiny())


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


def test_auto_with_an_unusable_cache_runs_on_the_vm_and_names_octo_casadi_cache(tmp_path, monkeypatch, capsys) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("OCTO_CASADI_CACHE", str(blocker))
    sim = oc.Simulator(ARM, options=oc.SolverOptions(duration=0.05, backend="auto"))
    assert sim.compiled is None and sim.run().stats["backend"] == "vm"
    assert "OCTO_CASADI_CACHE" in capsys.readouterr().err


def test_auto_without_a_compiler_is_the_virtual_machine(cache, monkeypatch) -> None:
    monkeypatch.setattr(codegen.shutil, "which", lambda name: None)
    sim = oc.Simulator(ARM, options=oc.SolverOptions(duration=0.05, backend="auto"))
    assert sim.compiled is None and sim.run().stats["backend"] == "vm"
    assert not cache.exists() or not list(cache.iterdir())


def test_a_build_says_what_it_compiles_and_estimates_from_the_closest_recorded_build(cache, capsys) -> None:
    fn = _tiny()
    ops = fn.n_instructions() + fn.jacobian().n_instructions()
    cache.mkdir(parents=True)
    # two earlier builds: the one closest in size sets the rate (2 s per instruction), not the far one
    for name, instructions, seconds in (("near", ops, 2.0 * ops), ("far", 1000 * ops, 1.0)):
        (cache / f"{name}.json").write_text(json.dumps({"instructions": instructions, "compile_time": seconds}))
    codegen.compile_function(fn, what="the tiny test function")
    err = capsys.readouterr().err
    assert "compiling the tiny test function (tiny: equations and Jacobian" in err
    assert f"about {2.0 * ops:.0f} s" in err


def test_octo_arm_compile_builds_the_library_that_auto_then_uses(cache, capsys) -> None:
    """`octo-arm compile` builds eagerly what 'auto' would build in the background; a later
    simulate of the same model finds it (no background build), a second compile finds it too."""
    from octo_casadi.cli import main

    assert main(["compile", "--segments", "3"]) == 0
    first = capsys.readouterr().out
    assert "3-segment IDAS model compiled in" in first
    (library,) = cache.glob("octo_arm_dae_3_*.so")
    assert main(["compile", "--segments", "3"]) == 0
    assert "was already cached" in capsys.readouterr().out
    arm = oc.ArmParameters(geometry=oc.GeometryParameters(n_segments=3))
    traj = oc.Simulator(arm, options=oc.SolverOptions(backend="auto", duration=0.05)).run()
    assert traj.stats["backend"] == "compiled" and traj.stats["compiled_library"] == str(library)
    assert not list(cache.glob("*.log"))  # 'auto' found the library: no background build


@pytest.mark.skipif(not hasattr(os, "nice"), reason="needs os.nice")
def test_the_background_build_runs_at_lower_priority_from_its_start(cache, monkeypatch) -> None:
    """The detached build's process is lowered before Python starts in it (so its imports yield to
    the run it was started beside), by BACKGROUND_NICENESS."""
    started = []

    class Recorder:
        def __init__(self, cmd, **kwargs) -> None:
            started.append((cmd, kwargs))

    monkeypatch.setattr(codegen.subprocess, "Popen", Recorder)
    assert codegen.build_in_background(_tiny()) is not None
    monkeypatch.undo()  # the real Popen again (codegen.subprocess is the subprocess module)
    [(cmd, kwargs)] = started
    assert cmd[1:3] == ["-m", "octo_casadi.codegen"]
    probe = [sys.executable, "-c", "import os; print(os.nice(0))"]
    seen = subprocess.run(probe, preexec_fn=kwargs["preexec_fn"], capture_output=True, text=True, check=True)
    assert int(seen.stdout) == min(os.nice(0) + codegen.BACKGROUND_NICENESS, 19)
