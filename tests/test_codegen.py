"""Compiled backend: generated C gives the SX model's trajectory, is cached, and fails clearly."""

from __future__ import annotations

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi import codegen

pytestmark = pytest.mark.skipif(codegen.find_compiler() is None, reason="needs a C compiler")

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
