"""The compiled-model cache of one test (OCTO_CASADI_CACHE in its tmp_path)."""

from __future__ import annotations

import pytest


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("OCTO_CASADI_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"
