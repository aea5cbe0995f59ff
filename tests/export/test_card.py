"""The model card (octo_casadi.export.card): layout, units, provenance, versions and hashes."""

from __future__ import annotations

import hashlib
import json

import casadi as ca
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.export import CARD_NAME, FUNCTION_DOCS
from tests.export.exports import (
    ARM,
    N,
)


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
