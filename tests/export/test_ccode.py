"""Generated C (octo_casadi.export.ccode): the compiled model agrees with the SX model, as a library and a program."""

from __future__ import annotations

import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.export import load_exported
from tests.export.exports import (
    ARM,
    COMPILER,
    LENGTH,
    TIGHT,
    assert_close,
    max_distance,
    needs_compiler,
    random_inputs,
)

EVAL_RHS = Path(__file__).parent / "c" / "eval_rhs.c"


def _compile(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(args, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope="module")
def compiled(exported, tmp_path_factory):
    """The generated DAE compiled the two plain ways, in parallel: a shared library and a static object."""
    c = exported.directory / "c"
    build = tmp_path_factory.mktemp("build")
    jobs = [
        _compile([COMPILER, "-O2", "-shared", "-fPIC", "octo_arm_dae.c", "-o", "octo_arm_dae.so", "-lm"], c),
        _compile([COMPILER, "-O2", "-c", str(c / "octo_arm_dae.c"), "-o", str(build / "octo_arm_dae.o")], build),
    ]
    for job in jobs:
        _, err = job.communicate(timeout=300)
        assert job.returncode == 0, err
    return {"library": c / "octo_arm_dae.so", "object": build / "octo_arm_dae.o", "build": build}


@needs_compiler
def test_c_library_matches_the_live_functions(exported, compiled, cache) -> None:
    fn = exported.functions["dae"]
    ext = ca.external(fn.name(), str(compiled["library"]))
    jac, ext_jac = fn.jacobian(), ca.external("jac_" + fn.name(), str(compiled["library"]))
    rng = np.random.default_rng(7)
    q0 = oc.build_arm_model(ARM).q0
    for _ in range(5):
        args = random_inputs(fn, rng, q0)
        for name, value in fn(**args).items():
            assert_close(ext(**args)[name].full(), value.full(), 1e-12, name)
        jargs = [args[n] for n in fn.name_in()] + [np.zeros(fn.size_out(i)) for i in range(fn.n_out())]
        for got, want in zip(ext_jac(*jargs), jac(*jargs), strict=True):
            assert_close(ca.DM(got).full(), ca.DM(want).full(), 1e-12, "jacobian")


@needs_compiler
def test_c_standard_reach_matches_the_sx_model(exported, compiled, reference, cache) -> None:
    # the library compiled beside the source (the fixture) is not in the card, so it is not loaded:
    # the listed, hash-checked source is compiled into the cache
    sim = load_exported(exported.directory, backend="c")
    assert sim.backend == "c" and sim.compile_time > 0 and "External" in sim.dynamics.class_name()
    traj = sim.run()
    assert traj.success and traj.t[-1] == pytest.approx(1.5)
    assert max_distance(traj, reference) < 1e-8 * LENGTH  # measured 1.4e-9 L


@needs_compiler
def test_c_program_evaluates_the_rhs(exported, compiled) -> None:
    build = compiled["build"]
    exe = build / "eval_rhs"
    proc = subprocess.run(
        [COMPILER, "-O2", "-I", str(exported.directory / "c"), str(EVAL_RHS), str(compiled["object"]),
         "-o", str(exe), "-lm"],
        capture_output=True,
        text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    fn = exported.functions["dae"]
    card = exported.card
    x = np.asarray(card["numeric"]["x0"]) + 1e-3 * np.random.default_rng(8).standard_normal(card["layout"]["n_x"])
    args = {"t": 0.37, "x": x, "z": np.asarray(card["numeric"]["z0"]), "p": [0.7, 0.9], "u": np.zeros(0)}
    values = np.concatenate([np.atleast_1d(np.asarray(args[n], dtype=float)).ravel() for n in fn.name_in()])
    (build / "state.txt").write_text(" ".join(f"{v:.17g}" for v in values))
    run = subprocess.run([str(exe), str(build / "state.txt")], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    printed = {}
    for line in run.stdout.splitlines():
        name, count, *nums = line.split()
        assert int(count) == len(nums)
        printed[name] = np.array([float(v) for v in nums])
    assert list(printed) == fn.name_out()
    expected = fn(**args)
    for name in ("ode", "alg"):
        assert printed[name].size == expected[name].numel() > 0
        assert_close(printed[name], expected[name].full().ravel(), 1e-12, name)
    # a truncated input file is refused
    (build / "short.txt").write_text("0.1 0.2")
    assert subprocess.run([str(exe), str(build / "short.txt")], capture_output=True).returncode == 2


@needs_compiler
@pytest.mark.slow
def test_c_standard_reach_20_segments(tmp_path, cache) -> None:
    """The paper's 20-segment arm from generated C (compiled at -O2 by the loader, ~10 s)."""
    res = oc.export_model(None, None, tmp_path / "e20", ("c", "card"), options=TIGHT)
    sim = load_exported(res.directory, backend="c")
    assert sim.compile_time > 0
    traj = sim.run()
    ref = oc.simulate(None, None, TIGHT)
    assert traj.success and max_distance(traj, ref) < 1e-8 * LENGTH


@needs_compiler
@pytest.mark.slow
def test_c_ode_matches_cvodes(tmp_path, cache) -> None:
    """The eliminated-pressure ODE from C (its dense Jacobian takes ~30 s to compile at -O2)."""
    opts = TIGHT.replace(solver="cvodes", duration=0.5)
    res = oc.export_model(ARM, None, tmp_path / "ode", ("c", "card"), options=opts, compile_c=True)
    assert set(res.libraries) == {"dae", "ode", "functions"}
    traj = load_exported(res.directory).run()
    assert traj.stats["backend"] == "export:c"
    ref = oc.simulate(ARM, None, opts)
    assert traj.success and max_distance(traj, ref) < 1e-8 * LENGTH
