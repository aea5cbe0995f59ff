"""Fixtures of the export tests: one tight-tolerance export of the CI-sized arm and its live reference run."""

from __future__ import annotations

import pytest

import octo_casadi as oc
from tests.export.exports import ARM, TIGHT


@pytest.fixture(scope="package")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "arm"
    return oc.export(ARM, oc.TravellingWave(), out, "all", options=TIGHT)


@pytest.fixture(scope="package")
def reference():
    """The live SX model's standard reach on the CI-sized arm, IDAS at tight tolerances."""
    return oc.simulate(ARM, oc.TravellingWave(), TIGHT)


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("OCTO_CASADI_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"
