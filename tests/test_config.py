"""TOML run configuration: every table maps onto its dataclass; mistakes are named."""

from __future__ import annotations

from octo_casadi.config import load_config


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
