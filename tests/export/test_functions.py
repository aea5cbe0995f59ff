"""The exported functions (octo_casadi.export.functions): .casadi files usable without octo_casadi."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np

import octo_casadi as oc
from octo_casadi import codegen
from tests.export.exports import (
    ARM,
    LENGTH,
    N,
    assert_close,
    random_inputs,
)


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
