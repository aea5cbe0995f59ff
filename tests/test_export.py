"""Model export: .casadi files usable without octo_casadi, generated C, the model card, the loader."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi import codegen
from octo_casadi.config import RunConfig
from octo_casadi.export import CARD_NAME, FUNCTION_DOCS, export_from_cli, load_exported

N = 6
ARM = oc.ArmParameters().replace(geometry=oc.GeometryParameters(n_segments=N))
LENGTH = ARM.geometry.length
TIGHT = oc.SolverOptions(rtol=1e-10, atol=1e-12)
"""The standard reach (1.5 s) at tight tolerances: two evaluation orders then differ at the 1e-9 L level."""
EVAL_RHS = Path(__file__).parent / "c" / "eval_rhs.c"
COMPILER = codegen.find_compiler()
needs_compiler = pytest.mark.skipif(COMPILER is None, reason="needs a C compiler")


def max_distance(a: oc.Trajectory, b: oc.Trajectory) -> float:
    assert a.points.shape == b.points.shape
    return float(np.max(np.linalg.norm(a.points - b.points, axis=-1)))


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "arm"
    return oc.export(ARM, oc.TravellingWave(), out, "all", options=TIGHT)


@pytest.fixture(scope="module")
def reference():
    """The live SX model's standard reach on the CI-sized arm, IDAS at tight tolerances."""
    return oc.simulate(ARM, oc.TravellingWave(), TIGHT)


def random_inputs(fn: ca.Function, rng: np.random.Generator, q0: np.ndarray) -> dict[str, np.ndarray]:
    """Random but physical arguments: postures near q0, arm-like speeds, p within the allowed ranges."""
    args = {}
    for i, name in enumerate(fn.name_in()):
        shape = fn.size_in(i)
        if name == "t":
            val = rng.uniform(0.0, 1.5, shape)
        elif name == "q":
            val = (q0 + 2e-3 * rng.standard_normal(q0.size)).reshape(shape)
        elif name == "x":
            val = np.concatenate([q0 + 2e-3 * rng.standard_normal(q0.size), 0.3 * rng.standard_normal(q0.size)])
        elif name == "p":
            val = np.array([rng.uniform(0.2, 1.0), rng.uniform(0.5, 1.5)])[: shape[0]].reshape(shape)
        elif name in ("a", "u"):
            val = rng.uniform(0.0, 1.0, shape)
        else:  # v [m/s], z [N/m]
            val = 0.3 * rng.standard_normal(shape)
        args[name] = val
    return args


def live_outputs(key: str, args: dict, model: oc.ArmModel) -> dict[str, np.ndarray]:
    """The outputs of exported function ``key``, computed from the live model's own objects."""
    wave = oc.TravellingWave()
    dae, ode = oc.build_dae(model, wave), oc.build_ode(model, wave)
    if key in ("dae", "ode"):
        fn = codegen.dynamics_function((dae if key == "dae" else ode).dae, "live")
        return {k: v.full() for k, v in fn(**args).items()}
    if key in ("pressure", "acceleration"):
        fn = dae.pressure if key == "pressure" else dae.acceleration
        return {"pressure" if key == "pressure" else "qdd": fn(args["t"], args["x"], args["p"], args["u"]).full()}
    if key == "activation":
        a = dae.segment_activation(args["t"], args["p"], args["u"]).full()
        return {"a": a, "a_muscle": model.layout.activation_map @ a}
    if key == "constraint":
        s = model.function("areas")(args["q"]).full()
        G = model.function("constraint_jacobian")(args["q"]).full()
        return {"s": s, "c": s - model.target_area[:, None], "G": G}
    if key == "points":
        px, py = model.points(np.asarray(args["q"]).ravel())
        return {"px": px[:, None], "py": py[:, None]}
    return {k: v.full() for k, v in model.function(key)(**args).items()}


def assert_close(actual, expected, rel: float, what: str) -> None:
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    scale = max(np.max(np.abs(expected)), 1e-300) if expected.size else 1.0
    np.testing.assert_allclose(actual, expected, rtol=rel, atol=rel * scale, err_msg=what)


# ------------------------------------------------------------------ .casadi without octo_casadi

CLEAN_SCRIPT = textwrap.dedent(
    """
    import importlib.abc, json, sys, hashlib
    from pathlib import Path

    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] == "octo_casadi":
                raise ImportError("octo_casadi must not be imported here")
            return None

    sys.meta_path.insert(0, Block())
    import casadi as ca
    import numpy as np

    root = Path(sys.argv[1])
    card = json.loads((root / "model_card.json").read_text())
    inputs = np.load(sys.argv[2])
    results, hashes = {}, {}
    for key, entry in card["functions"].items():
        fn = ca.Function.load(str(root / entry["file"]))
        hashes[key] = hashlib.sha256(fn.serialize().encode()).hexdigest()
        assert fn.name() == entry["name"] and fn.name_in() == [i["name"] for i in entry["inputs"]], key
        out = fn(**{name: inputs[key + "/" + name] for name in fn.name_in()})
        for name in fn.name_out():
            results[key + "/" + name] = np.array(out[name].full())
    integ = card["integrator"]
    num = card["numeric"]
    F = ca.Function.load(str(root / integ["file"]))
    hashes["integrator"] = hashlib.sha256((root / integ["file"]).read_bytes()).hexdigest()
    res = F(x0=num["x0"], z0=num["z0"], p=card["activation"]["p_values"])
    results["integrator/xf"] = np.array(res["xf"].full())
    np.savez(sys.argv[3], **results)
    Path(sys.argv[4]).write_text(json.dumps({"hashes": hashes, "octo_casadi_loaded": "octo_casadi" in sys.modules}))
    """
)


def test_casadi_export_loads_without_octo_casadi(exported, reference, tmp_path) -> None:
    """Every .casadi file, loaded by a fresh `python -I` that cannot import octo_casadi, gives the
    live model's outputs at random states to 1e-12, its hash matches the card's, and the
    serialized integrator reproduces octo_casadi.simulate."""
    rng = np.random.default_rng(6)
    model = oc.build_arm_model(ARM)
    inputs, expected = {}, {}
    for key, fn in exported.functions.items():
        args = random_inputs(fn, rng, model.q0)
        inputs.update({f"{key}/{k}": v for k, v in args.items()})
        expected.update({f"{key}/{k}": v for k, v in live_outputs(key, args, model).items()})
    np.savez(tmp_path / "inputs.npz", **inputs)
    script = tmp_path / "clean.py"
    script.write_text(CLEAN_SCRIPT)
    proc = subprocess.run(
        [sys.executable, "-I", str(script), str(exported.directory), str(tmp_path / "inputs.npz"),
         str(tmp_path / "out.npz"), str(tmp_path / "info.json")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    info = json.loads((tmp_path / "info.json").read_text())
    assert info["octo_casadi_loaded"] is False
    card = exported.card
    for key, digest in info["hashes"].items():
        expected_digest = card["integrator" if key == "integrator" else "functions"]
        expected_digest = expected_digest["sha256"] if key == "integrator" else expected_digest[key]["sha256"]
        assert digest == expected_digest, key
    got = np.load(tmp_path / "out.npz")
    assert set(expected) == {f"{k}/{o}" for k, fn in exported.functions.items() for o in fn.name_out()}
    assert set(expected) <= set(got.files)
    for name, value in expected.items():
        assert_close(got[name], value, 1e-12, name)
    # the shipped integrator is the one octo_casadi.simulate runs
    columns = np.asarray(card["simulation"]["output_index"][1:]) - 1  # xf holds the grid after t0
    q = got["integrator/xf"][: 4 * N, columns].T
    assert np.max(np.abs(q[:, 0::2] - reference.points[1:, 2:, 0])) < 1e-10 * LENGTH
    assert np.max(np.abs(q[:, 1::2] - reference.points[1:, 2:, 1])) < 1e-10 * LENGTH


# ------------------------------------------------------------------ the model card


def test_card_layout_agrees_with_the_functions(exported) -> None:
    card = json.loads((exported.directory / CARD_NAME).read_text())
    lay, num, fns = card["layout"], card["numeric"], exported.functions
    model = oc.build_arm_model(ARM)
    assert lay["q_names"] == model.layout.q_names() and len(lay["q_names"]) == fns["dae"].size1_in("x") // 2
    assert len(lay["x_names"]) == fns["dae"].size1_in("x") == len(num["x0"])
    assert len(lay["z_names"]) == fns["dae"].size1_in("z") == N and fns["ode"].size1_in("z") == 0
    assert lay["p_names"] == ["ac_a", "ac_t"] and lay["p_units"] == ["-", "s"]
    assert len(lay["muscle_names"]) == fns["muscles"].size1_out("tension") == 3 * N + 1
    # the named index of the tip's dorsal x coordinate picks that coordinate
    i = lay["q_names"].index(f"x_dorsal_{N}")
    k = lay["point_names"].index(f"dorsal_{N}")
    q0 = np.asarray(num["q0"])
    px, py = (np.asarray(v).ravel() for v in fns["points"](q0))
    assert q0[i] == px[k] == model.points(q0)[0][model.layout.point(N, "dorsal")]
    assert num["x0"][lay["x_names"].index(f"vx_dorsal_{N}")] == 0.0
    q1 = q0.copy()
    q1[i] += 1e-3
    dx, dy = (np.asarray(a).ravel() - np.asarray(b).ravel() for a, b in zip(fns["points"](q1), (px, py), strict=True))
    assert dx[k] == pytest.approx(1e-3) and np.count_nonzero(dx) == 1 and not dy.any()
    # and the tip moves the tip compartment's area only: its constraint row
    G = fns["constraint"](q0)[2].full()
    assert np.flatnonzero(G[:, i]).tolist() == [N - 1]
    assert lay["compartment_corners"][N - 1][2] == k  # corners (ventral j, ventral j+1, dorsal j+1, dorsal j)
    assert np.allclose(np.asarray(fns["constraint"](q0)[1]).ravel(), 0.0, atol=1e-18)
    assert lay["z_names"][N - 1] == f"pressure_{N - 1}"
    assert lay["muscle_names"][lay["muscle_endpoints"].index([2 * N - 1, 2 * N + 1])] == f"longitudinal_dorsal_{N - 1}"
    # inputs and outputs are documented with units
    for key, entry in card["functions"].items():
        assert [io["name"] for io in entry["inputs"]] == list(FUNCTION_DOCS[key]["inputs"])
        assert all(io["unit"] for io in entry["inputs"] + entry["outputs"]), key


def test_card_provenance_versions_and_hashes(exported) -> None:
    card = exported.card
    rows = {r["name"]: r for r in card["parameters"]}
    assert rows["geometry.n_segments"]["value"] == N and rows["geometry.length"]["unit"] == "m"
    assert "Y05" in rows["drag.c_per"]["source"] and rows["activation.ac_t"]["unit"] == "s"
    assert rows["solver.rtol"]["value"] == 1e-10
    assert card["versions"]["casadi"] == ca.__version__
    for key, fn in exported.functions.items():
        assert card["functions"][key]["sha256"] == hashlib.sha256(fn.serialize().encode()).hexdigest()
    for name, digest in card["files"].items():
        assert hashlib.sha256((exported.directory / name).read_bytes()).hexdigest() == digest, name
    assert set(card["files"]) == set(exported.files) - {CARD_NAME}
    # the card rebuilds the same model with octo_casadi itself
    params = oc.parameters.parameters_from_dict(oc.ArmParameters, card["octo_casadi"]["params"])
    assert params == ARM


# ------------------------------------------------------------------ the loader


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
    # the initial posture moves between 3e-9 and 1.1e-8 L (measured): a wrong order would still agree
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


def test_export_from_cli_and_bad_input(tmp_path) -> None:
    cfg = RunConfig(arm=ARM.replace(geometry=ARM.geometry.replace(n_segments=3)))
    res = export_from_cli(cfg, ["card"], tmp_path / "card_only")
    assert set(res.files) == {CARD_NAME} and res.card["layout"]["n_segments"] == 3
    assert "1 files" in res.summary()
    res = export_from_cli(cfg, ["all"], tmp_path / "all")
    assert res.formats == ("casadi", "c", "card")
    assert {"c/octo_arm_dae.c", "c/octo_arm_dae.h", "casadi/octo_arm_integrator.casadi"} <= set(res.files)
    assert oc.export is oc.export_model
    with pytest.raises(oc.ParameterError, match="export format = 'matlab'"):
        export_from_cli(cfg, ["matlab"], tmp_path / "bad")
    with pytest.raises(FileNotFoundError, match="model_card.json"):
        load_exported(tmp_path / "nothing")
    with pytest.raises(FileNotFoundError, match="export with the 'casadi' format"):
        load_exported(export_from_cli(cfg, ["card"], tmp_path / "card2").directory, backend="casadi")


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


# ------------------------------------------------------------------ generated C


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


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("OCTO_CASADI_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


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
