"""``octo-arm export`` and ``octo-arm curves`` (octo_casadi.cli.export)."""

from __future__ import annotations

import pytest

from octo_casadi.cli import main


def test_curves_figure(tmp_path) -> None:
    out = tmp_path / "fig4.png"
    assert main(["curves", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000


def test_export_command_writes_card_and_functions(tmp_path, capsys) -> None:
    import json

    out = tmp_path / "exp"
    assert main(["export", "--format", "card", "--format", "casadi", "--segments", "3", "--out", str(out)]) == 0
    card = json.loads((out / "model_card.json").read_text())
    assert card["layout"]["n_segments"] == 3 and card["layout"]["n_q"] == 12
    assert {f.stem for f in (out / "casadi").glob("*.casadi")} >= {"octo_arm_dae", "octo_arm_ode"}
    with pytest.raises(SystemExit) as info:
        main(["export", "--format", "pdf", "--out", str(out)])
    assert info.value.code == 2 and "invalid choice" in capsys.readouterr().err
