"""export_model and `octo-arm export` (octo_casadi.export.writer): formats and bad input."""

from __future__ import annotations

import pytest

import octo_casadi as oc
from octo_casadi.config import RunConfig
from octo_casadi.export import CARD_NAME, export_from_cli, load_exported
from tests.export.exports import (
    ARM,
)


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
