"""Backend 'auto' without a compiler or a usable cache, and after `octo-arm compile`
(octo_casadi.codegen.backend)."""

from __future__ import annotations

import pytest

import octo_casadi as oc
from octo_casadi import codegen
from octo_casadi.codegen import compiling
from tests.codegen.helpers import ARM

pytestmark = pytest.mark.skipif(codegen.find_compiler() is None, reason="needs a C compiler")


def test_auto_with_an_unusable_cache_runs_on_the_vm_and_names_octo_casadi_cache(tmp_path, monkeypatch, capsys) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("OCTO_CASADI_CACHE", str(blocker))
    sim = oc.Simulator(ARM, options=oc.SolverOptions(duration=0.05, backend="auto"))
    assert sim.compiled is None and sim.run().stats["backend"] == "vm"
    assert "OCTO_CASADI_CACHE" in capsys.readouterr().err


def test_auto_without_a_compiler_is_the_virtual_machine(cache, monkeypatch) -> None:
    monkeypatch.setattr(compiling.shutil, "which", lambda name: None)
    sim = oc.Simulator(ARM, options=oc.SolverOptions(duration=0.05, backend="auto"))
    assert sim.compiled is None and sim.run().stats["backend"] == "vm"
    assert not cache.exists() or not list(cache.iterdir())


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
