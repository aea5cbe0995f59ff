"""Compiling into the cache: the compiled model agrees with the virtual machine, keyed by model,
the compiler missing, the time estimate (octo_casadi.codegen.compiling)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi import codegen
from octo_casadi.codegen import compiling
from tests.codegen.helpers import ARM, tiny

pytestmark = pytest.mark.skipif(codegen.find_compiler() is None, reason="needs a C compiler")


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
    monkeypatch.setattr(compiling.shutil, "which", lambda name: None)
    with pytest.raises(codegen.CompilerError, match="no C compiler found.*backend='vm'"):
        oc.Simulator(ARM, options=oc.SolverOptions(backend="compiled"))


def test_a_build_says_what_it_compiles_and_estimates_from_the_closest_recorded_build(cache, capsys) -> None:
    fn = tiny()
    ops = fn.n_instructions() + fn.jacobian().n_instructions()
    cache.mkdir(parents=True)
    # two earlier builds: the one closest in size sets the rate (2 s per instruction), not the far one
    for name, instructions, seconds in (("near", ops, 2.0 * ops), ("far", 1000 * ops, 1.0)):
        (cache / f"{name}.json").write_text(json.dumps({"instructions": instructions, "compile_time": seconds}))
    codegen.compile_function(fn, what="the tiny test function")
    err = capsys.readouterr().err
    assert "compiling the tiny test function (tiny: equations and Jacobian" in err
    assert f"about {2.0 * ops:.0f} s" in err
