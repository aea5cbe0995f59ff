"""From flags to settings (octo_casadi.cli.settings): the flags override the ``--config`` file, and
an error names the class users construct."""

from __future__ import annotations

import pytest

import octo_casadi as oc
from octo_casadi.cli import main
from octo_casadi.trajectory import Trajectory
from tests.cli.helpers import one_line_error as _one_line_error


def test_flags_override_config(tmp_path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        "[geometry]\nn_segments = 5\n[solver]\nsolver = 'cvodes'\nduration = 0.2\n[activation]\nac_a = 0.3\n"
    )
    out = tmp_path / "r.npz"
    assert main(["simulate", "--config", str(cfg), "--segments", "4", "--muscle", "linear", "--out", str(out)]) == 0
    meta = Trajectory.load(out).metadata
    assert meta["params"]["geometry"]["n_segments"] == 4
    assert meta["params"]["muscle"]["model"] == "linear"
    assert meta["solver"]["solver"] == "cvodes"
    assert meta["activation"]["wave"]["ac_a"] == 0.3


def test_shear_viscosity_flag_overrides_config_and_is_announced(tmp_path, capsys) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text("[geometry]\nn_segments = 4\n[muscle]\nshear_viscosity = 2.0\n[solver]\nduration = 0.2\n")
    out = tmp_path / "r.npz"
    assert main(["simulate", "--config", str(cfg), "--shear-viscosity", "9", "--out", str(out)]) == 0
    assert Trajectory.load(out).metadata["params"]["muscle"]["shear_viscosity"] == 9.0
    assert "shear viscosity 9 N s/m^2 (not the paper's model)" in capsys.readouterr().out
    assert main(["simulate", "--config", str(cfg), "--out", str(out)]) == 0
    assert Trajectory.load(out).metadata["params"]["muscle"]["shear_viscosity"] == 2.0


def test_wave_errors_use_the_name_users_construct(capsys) -> None:
    for make in (lambda: oc.TravellingWave(ac_a=3), lambda: oc.WaveParameters(ac_a=3)):
        with pytest.raises(oc.ParameterError, match=r"^TravellingWave\.ac_a = 3 is out of range"):
            make()
    with pytest.raises(oc.ParameterError, match=r"^TravellingWave: unknown parameter\(s\) speed"):
        oc.TravellingWave(speed=1)
    assert main(["simulate", "--ac-t", "-1"]) == 2
    assert "TravellingWave.ac_t = -1 s" in _one_line_error(capsys)
