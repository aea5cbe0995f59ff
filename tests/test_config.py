"""TOML run configuration: every table maps onto its dataclass; mistakes are named."""

from __future__ import annotations

import pytest

from octo_casadi.config import ConfigError, load_config


def write(tmp_path, text: str):
    path = tmp_path / "run.toml"
    path.write_text(text)
    return path


def test_full_config(tmp_path) -> None:
    cfg = load_config(
        write(
            tmp_path,
            """
[geometry]
n_segments = 12
[muscle]
model = "linear"
longitudinal_to_transverse = 2.0
[muscle.nonlinear]
passive_damping = 0.0
[drag]
model = "reynolds"
[initial_shape]
curl_angle = -1.0
[activation]
ac_a = 0.7
profile = "bell"
[solver]
solver = "cvodes"
rtol = 1e-7
""",
        )
    )
    assert cfg.arm.geometry.n_segments == 12
    assert cfg.arm.muscle.model == "linear" and cfg.arm.muscle.longitudinal_to_transverse == 2.0
    assert cfg.arm.muscle.nonlinear.passive_damping == 0.0
    assert cfg.arm.drag.model == "reynolds" and cfg.arm.initial_shape.curl_angle == -1.0
    assert (cfg.wave.ac_a, cfg.wave.profile) == (0.7, "bell")
    assert (cfg.solver.solver, cfg.solver.rtol) == ("cvodes", 1e-7)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[geometry]\nn_segment = 3\n", "geometry: unknown parameter(s) n_segment"),
        ("[muscles]\nmodel = 'linear'\n", "unknown table(s) [muscles]"),
        ("[activation]\nac_a = 3.0\n", "ac_a = 3"),
        ("[solver]\nrtol = 'tight'\n", "rtol = 'tight' is not a number"),
        ("[solver\n", "not valid TOML"),
        ("geometry = 3\n", "'geometry' must be a table"),
        ("[muscle]\nnonlinear = 1\n", "muscle.nonlinear must be a table"),
    ],
)
def test_bad_config_names_the_entry(tmp_path, text: str, expected: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(write(tmp_path, text))
    assert expected in str(info.value)
    assert "run.toml" in str(info.value)


def test_missing_file(tmp_path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.toml")
