"""The cache under damage, kills and concurrency; an unusable cache (octo_casadi.codegen.cache)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from octo_casadi import codegen
from tests.codegen.helpers import ROOT, TINY_BUILD, build_elsewhere, evaluates, tiny

pytestmark = pytest.mark.skipif(codegen.find_compiler() is None, reason="needs a C compiler")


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
    library = build_elsewhere()  # built by another process: this one never mapped it
    damage(library)
    again = codegen.compile_function(tiny())  # a truncated library, if loaded, would kill the process (SIGBUS)
    assert not again.cached and again.library == library and evaluates(again)
    assert codegen.compile_function(tiny()).cached  # and the rebuilt one is trusted next time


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
    library = build_elsewhere()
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
    assert not codegen.compile_function(tiny()).cached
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
    code = "from tests.codegen.helpers import tiny\nfrom octo_casadi import codegen\ncodegen.compile_function(tiny())\n"
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, cwd=ROOT, start_new_session=True)
    deadline = time.monotonic() + 300
    while not mark.exists():
        assert proc.poll() is None and time.monotonic() < deadline, "the build never reached the compiler"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # mid-compile, with its compilers: the lock dies, the build folder stays
    proc.wait()
    assert list(cache.glob(".build-*")) and not list(cache.glob("*.so"))
    compiled = codegen.compile_function(tiny())  # the lock is free: no wait, the library is built
    assert not compiled.cached and evaluates(compiled)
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
        codegen.compile_function(tiny())
