"""Sweep points, sweep files and their validation (octo_casadi.sweep.spec)."""

from __future__ import annotations

import pytest

from octo_casadi.config import ConfigError
from octo_casadi.parameters import ParameterError
from octo_casadi.sweep import SweepSpec, apply_overrides, load_sweep, run_sweep
from octo_casadi.sweep import worker as worker_module
from octo_casadi.sweep.keys import config_to_dict, run_key
from octo_casadi.sweep.spec import overrides_applied
from tests.sweep.helpers import BASE, POINTS


def test_overrides_are_validated() -> None:
    cfg = apply_overrides(BASE, {"drag.c_tan": 0.1, "muscle.linear.damping": 1.0, "solver.rtol": 1e-7})
    assert (cfg.arm.drag.c_tan, cfg.arm.muscle.linear.damping, cfg.solver.rtol) == (0.1, 1.0, 1e-7)
    with pytest.raises(ConfigError, match="drag.c_tn"):
        apply_overrides(BASE, {"drag.c_tn": 0.1})
    with pytest.raises(ConfigError, match="ac_a = 2"):
        apply_overrides(BASE, {"activation.ac_a": 2.0})


def test_points_applied_to_one_base_dictionary_leave_it_as_it_was(tmp_path) -> None:
    """Each worker applies every point to its base's dictionary made once: a point must not leave
    its values (a nested table's included) in it for the next point."""
    base = config_to_dict(BASE)
    kept = repr(base)
    first = overrides_applied(base, {"muscle.linear.damping": 1.0, "activation.ac_a": 0.5})
    second = overrides_applied(base, {"drag.c_tan": 0.1})
    assert repr(base) == kept
    assert (first.arm.muscle.linear.damping, first.wave.ac_a) == (1.0, 0.5)
    assert (second.arm.muscle.linear.damping, second.wave.ac_a) == (BASE.arm.muscle.linear.damping, BASE.wave.ac_a)
    assert run_key(second) == run_key(apply_overrides(BASE, {"drag.c_tan": 0.1}))
    rows = [worker_module.run_point(base, p, str(tmp_path), False, "vm") for p in ({"activation.ac_a": 0.3}, {})]
    assert [r["key"] for r in rows] == [run_key(apply_overrides(BASE, p)) for p in ({"activation.ac_a": 0.3}, {})]


def test_sweep_file(tmp_path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(
        '[base.geometry]\nn_segments = 4\n[grid]\n"activation.ac_t" = [0.5, 0.6]\n'
        '[[points]]\n"drag.c_per" = 0.0\n[output]\ndir = "res"\n'
    )
    s = load_sweep(path)
    assert s.base.arm.geometry.n_segments == 4
    assert len(s.points) == 3 and s.output_dir == tmp_path / "res"
    path.write_text('[grid]\n"activation.ac_x" = [1]\n')
    with pytest.raises(ConfigError, match="activation.ac_x"):
        load_sweep(path)
    path.write_text('[grid]\n"activation.ac_t" = 0.5\n')
    with pytest.raises(ConfigError, match="non-empty list"):
        load_sweep(path)
    # a sweep runs simulations: optimizer settings would be silently ignored, so they are refused
    path.write_text('[grid]\n"optimize.threshold" = [0.9]\n')
    with pytest.raises(ConfigError, match="optimize.threshold.*does not use"):
        load_sweep(path)
    path.write_text("[base.optimize]\nthreshold = 0.9\n")
    with pytest.raises(ConfigError, match="base.optimize"):
        load_sweep(path)


@pytest.mark.parametrize(
    "text, match",
    [
        ('[points]\n"activation.ac_a" = 0.5\n', "array of tables"),
        ("[output]\ndir = 3\n", "dir = 3"),
        (  # a grid too large to run: refused with its size before its points are built
            '[grid]\n"activation.ac_t" = ['
            + ", ".join(["0.5"] * 10000)
            + ']\n"activation.ac_a" = ['
            + ", ".join(["0.5"] * 10000)
            + "]\n",
            r"has 100,000,000 points \(\[grid\] 10000 x 10000 and 0 \[\[points\]\]\); a sweep takes at most 100,000",
        ),
        ('[output]\nsave_trajectories = "false"\n', "save_trajectories = 'false'"),
    ],
)
def test_malformed_sweep_files_name_the_entry(tmp_path, text, match) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_sweep(path)


def test_unwritable_output_dir_of_a_sweep_file_is_named(tmp_path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    cfg = tmp_path / "s.toml"
    cfg.write_text(f'[grid]\n"activation.ac_a" = [0.5]\n[output]\ndir = "{blocker / "out"}"\n')
    with pytest.raises(ParameterError, match=r"\[output\] dir = .* cannot be written"):
        load_sweep(cfg)


def test_sweeps_run_on_auto_by_default_and_the_backend_is_not_a_point_parameter(tmp_path, monkeypatch) -> None:
    """A sweep's default backend is 'auto' (compiled when cached), whatever the API's default of the
    base; a sweep file's [base.solver] backend chooses it; a point cannot vary it."""
    assert SweepSpec(BASE, POINTS, tmp_path / "out").backend == "auto"
    path = tmp_path / "s.toml"
    path.write_text('[base.geometry]\nn_segments = 4\n[grid]\n"activation.ac_t" = [0.5, 0.6]\n')
    assert load_sweep(path).backend == "auto"
    path.write_text('[base.solver]\nbackend = "vm"\n[grid]\n"activation.ac_t" = [0.5, 0.6]\n')
    assert load_sweep(path).backend == "vm"
    with pytest.raises(ConfigError, match="solver.backend"):
        apply_overrides(BASE, {"solver.backend": "compiled"})
    with pytest.raises(ParameterError, match="backend = 'fast'"):
        SweepSpec(BASE, POINTS, tmp_path / "out", backend="fast")
    from octo_casadi.codegen import background, compiling

    monkeypatch.setattr(compiling, "find_compiler", lambda: None)  # 'auto' then runs on the VM, builds nothing
    monkeypatch.setattr(background, "find_compiler", lambda: None)
    monkeypatch.setattr(worker_module, "_SIMULATORS", {})
    run_sweep(SweepSpec(BASE, POINTS[:1], tmp_path / "out", False), workers=1, progress=False)
    [(_, _, solver)] = worker_module._SIMULATORS
    assert solver.backend == "auto" and BASE.solver.backend == "vm"
