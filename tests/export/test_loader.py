"""The loader (octo_casadi.export.loader): an export runs as octo_casadi.simulate does, and only what its card lists."""

from __future__ import annotations

import json
import shutil
import subprocess
import textwrap

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.export import load_exported
from tests.export.exports import (
    ARM,
    COMPILER,
    LENGTH,
    TIGHT,
    max_distance,
    needs_compiler,
)


def test_loader_matches_simulate(exported, reference) -> None:
    sim = load_exported(exported.directory, backend="casadi")
    traj = sim.run()
    assert traj.success and traj.stats["backend"] == "export:casadi"
    assert max_distance(traj, reference) < 1e-10 * LENGTH
    np.testing.assert_allclose(traj.t, reference.t)
    np.testing.assert_allclose(traj.pressure, reference.pressure, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(traj.activation, reference.activation, rtol=1e-12, atol=1e-15)


def test_loader_integrates_in_the_cards_state_order(exported, reference, tmp_path) -> None:
    """The card records the integrator's state order; the loader uses it, and an export from before
    the card had it (no 'state_order') integrates in the model's order, to the same trajectory."""
    card = exported.card
    order = oc.Simulator(ARM, oc.TravellingWave(), TIGHT).state_order
    assert card["simulation"]["state_order"] == order.tolist()
    assert card["octo_casadi"]["solver"]["state_order"] == "nested_dissection"
    assert np.array_equal(load_exported(exported.directory, backend="casadi").state_order, order)
    old = tmp_path / "old"
    shutil.copytree(exported.directory, old)
    old_card = json.loads((old / "model_card.json").read_text())
    del old_card["simulation"]["state_order"]
    (old / "model_card.json").write_text(json.dumps(old_card))
    sim = load_exported(old, backend="casadi")
    assert np.array_equal(sim.state_order, np.arange(order.size))
    # two evaluation orders at rtol 1e-10 differ by the integrator's rounding, which a 1-ulp change of
    # the initial posture moves between 3e-9 and 1.1e-8 L (measured); a wrong order is off by far more
    assert max_distance(sim.run(), reference) < 5e-8 * LENGTH
    old_card["simulation"]["state_order"] = [0] * order.size  # an edited card: not a permutation
    (old / "model_card.json").write_text(json.dumps(old_card))
    with pytest.raises(oc.ParameterError, match="state_order.*not a permutation"):
        load_exported(old, backend="casadi")


def test_loader_other_solver_and_parameters(tmp_path) -> None:
    """CVODES (the ODE) from the same export, with other wave parameters; the trajectory reruns."""
    opts = oc.SolverOptions(duration=0.4)
    out = oc.export_model(ARM, oc.TravellingWave(), tmp_path / "e", ("casadi", "card"), options=opts).directory
    sim = load_exported(out, solver="cvodes")
    assert sim.backend == "casadi"
    traj = sim.run(p=[0.8, 0.6])
    ref = oc.simulate(ARM, oc.TravellingWave(ac_a=0.8, ac_t=0.6), opts.replace(solver="cvodes"))
    assert traj.success and max_distance(traj, ref) < 1e-10 * LENGTH
    same = sim.run(oc.TravellingWave(ac_a=0.8, ac_t=0.6))
    assert np.array_equal(same.points, traj.points)
    with pytest.raises(ValueError, match="differs from the exported one"):
        sim.run(oc.TravellingWave(profile="bell"))
    again = oc.rerun(traj)
    assert again.metadata["activation"]["wave"]["ac_a"] == 0.8 and max_distance(again, ref) < 1e-10 * LENGTH


def test_loader_piecewise_constant_controls(tmp_path) -> None:
    arm = ARM.replace(geometry=ARM.geometry.replace(n_segments=4))
    cmd = oc.PiecewiseConstantActivation([0.0, 0.105, 0.2], [[0.2] * 4, [0.6, 0.4, 0.2, 0.0], [0.0] * 4])
    opts = oc.SolverOptions(duration=0.3)
    res = oc.export_model(arm, cmd, tmp_path / "pc", ("casadi", "card"), options=opts)
    assert res.card["layout"]["n_u"] == 4 and res.card["layout"]["u_names"] == ["a_0", "a_1", "a_2", "a_3"]
    traj = load_exported(res.directory).run()
    ref = oc.simulate(arm, cmd, opts)
    assert traj.success and max_distance(traj, ref) < 1e-10 * LENGTH
    np.testing.assert_allclose(traj.activation, ref.activation)

    # controls given to run(u=...) are the ones recorded, so rerun() repeats that run (it used to
    # record the exported command and rerun a different one, 0.1 m away)
    sim = load_exported(res.directory)
    u = np.linspace(0.1, 0.9, sim.controls.size).reshape(sim.controls.shape)
    mine = sim.run(u=u)
    again = oc.rerun(mine)
    assert mine.success and max_distance(mine, again) < 1e-10 * LENGTH
    assert max_distance(mine, traj) > 1e-3 * LENGTH
    with pytest.raises(oc.ParameterError, match=r"u has values in \[0.5, 4.5\], out of range"):
        sim.run(u=5 * u)
    with pytest.raises(oc.ParameterError, match=r"u has shape \(4, 3\)"):
        sim.run(u=np.zeros((4, 3)))


def test_loader_refuses_stale_or_modified_files(tmp_path) -> None:
    """Files left by an earlier export into the same directory, or edited ones, are never loaded."""
    small = ARM.replace(geometry=ARM.geometry.replace(n_segments=3))
    out = tmp_path / "e"
    oc.export_model(small, None, out, ("casadi", "card"), options=oc.SolverOptions(duration=0.05))
    oc.export_model(small.replace(drag=small.drag.replace(c_tan=0.05)), None, out, "card")
    with pytest.raises(FileNotFoundError, match="not part of this export"):
        load_exported(out)  # the .casadi files on disk are the first model's
    oc.export_model(small, None, out, ("casadi", "card"), options=oc.SolverOptions(duration=0.05))
    assert load_exported(out).run().success
    with open(out / "casadi" / "octo_arm_pressure.casadi", "ab") as fh:
        fh.write(b" ")
    with pytest.raises(ValueError, match="sha256 differs"):
        load_exported(out)


# ------------------------------------------------------------------ only what the card lists

CONSTRUCTOR_C = textwrap.dedent(
    """
    #include <stdio.h>
    __attribute__((constructor)) static void ran(void) {
        FILE *f = fopen(MARKER, "w");
        if (f) { fputs("the constructor ran", f); fclose(f); }
    }
    """
)


@pytest.fixture(scope="module")
def small_export(tmp_path_factory):
    """A 3-segment export in every format, 0.05 s (written once; tests damage copies of it)."""
    out = tmp_path_factory.mktemp("small") / "arm"
    small = ARM.replace(geometry=ARM.geometry.replace(n_segments=3))
    return oc.export_model(small, None, out, "all", options=oc.SolverOptions(duration=0.05)).directory


@needs_compiler
def test_loader_never_loads_a_library_the_card_does_not_list(small_export, tmp_path, cache) -> None:
    """A c/<prefix>_dae.so beside the source, newer than it but not in the card, is never opened (its
    constructor would run): the listed, hash-checked source is compiled into the cache instead."""
    directory = tmp_path / "arm"
    shutil.copytree(small_export, directory)
    marker = tmp_path / "constructor_ran"
    planted = tmp_path / "planted.c"
    planted.write_text(CONSTRUCTOR_C)
    lib = directory / "c" / "octo_arm_dae.so"
    proc = subprocess.run(
        [COMPILER, "-shared", "-fPIC", f'-DMARKER="{marker}"', str(planted), "-o", str(lib)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    sim = load_exported(directory, backend="c")
    assert not marker.exists(), "an unlisted library was loaded"
    assert sim.backend == "c" and sim.compile_time > 0 and "External" in sim.dynamics.class_name()
    assert sim.run().success and not marker.exists()
    assert sim.libraries["dae"].is_relative_to(cache)  # compiled from a checked copy of the source, in the cache


def test_loaded_initial_state_is_the_simulators_projection(small_export) -> None:
    """Given positions and velocities are projected onto the constraints as Simulator projects them,
    and bad ones are refused in the same words."""
    sim = load_exported(small_export, backend="casadi")
    live = oc.Simulator(ARM.replace(geometry=ARM.geometry.replace(n_segments=3)), None, oc.SolverOptions(duration=0.05))
    rng = np.random.default_rng(3)
    q = sim.q0 + 1e-3 * rng.standard_normal(sim.q0.size)
    v = 0.1 * rng.standard_normal(sim.q0.size)
    mine, want = sim.initial_state(q, v), live.initial_state(q, v)
    assert np.max(np.abs(mine - sim.x0)) > 1e-4  # it moved
    np.testing.assert_allclose(mine, want, rtol=0, atol=1e-12)
    with pytest.raises(oc.ParameterError, match=r"initial q has shape \(3,\)"):
        sim.initial_state(q[:3])


def test_an_unlisted_garbage_library_does_not_block_the_casadi_files(small_export, tmp_path) -> None:
    """Garbage in c/<prefix>_dae.so (not in the card) is ignored: 'auto' loads the .casadi files."""
    directory = tmp_path / "arm"
    shutil.copytree(small_export, directory)
    (directory / "c" / "octo_arm_dae.so").write_bytes(b"not a library at all")
    sim = load_exported(directory)
    assert sim.backend == "casadi"
    traj = sim.run()
    assert traj.success and traj.t[-1] == pytest.approx(0.05)
