"""A sweep's output directory: one base per directory, its lock, damaged runs and
manifests (octo_casadi.sweep.directory)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from octo_casadi.config import ConfigError, RunConfig
from octo_casadi.parameters import GeometryParameters
from octo_casadi.sweep import SweepPoint, SweepSpec, load_sweep, run_sweep
from octo_casadi.trajectory import Trajectory
from tests.sweep.helpers import BASE, spec, start_sweep


def test_output_directory_of_another_base_is_refused_and_kept(tmp_path) -> None:
    """Keys hash only the overrides: a changed [base] must not pick up the old runs."""
    point = (SweepPoint.from_dict({"activation.ac_a": 0.5}),)
    first = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    assert first.computed
    other = RunConfig(arm=BASE.arm.replace(geometry=GeometryParameters(n_segments=5)), solver=BASE.solver)
    with pytest.raises(ConfigError, match="another base configuration.*geometry.n_segments"):
        run_sweep(SweepSpec(other, point, tmp_path / "out", True), workers=1, progress=False)
    again = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)  # the same base resumes
    assert not again.computed and again.rows == first.rows


def test_manifest_without_a_later_parameter_resumes_only_at_its_earlier_value(tmp_path) -> None:
    """A sweep directory written before drag.radius existed ran with 'current', today's default: it
    resumes without recomputing. Without solver.state_order it ran in the model's order: refused."""
    point = (SweepPoint.from_dict({"activation.ac_a": 0.5}),)
    first = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    assert first.computed
    manifest = tmp_path / "out" / "sweep.json"
    held = json.loads(manifest.read_text())
    del held["base"]["drag"]["radius"]
    manifest.write_text(json.dumps(held))
    again = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    assert again.computed == [] and len(again.rows) == 1
    del held["base"]["solver"]["state_order"]
    manifest.write_text(json.dumps(held))
    with pytest.raises(ConfigError, match="another base configuration") as refused:
        run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    assert "solver.state_order" in str(refused.value) and "drag.radius" not in str(refused.value)


_AT_THE_SIGNALS = """
import sys, time
from pathlib import Path
from octo_casadi.cli import main
here, name, config = Path(sys.argv[1]), sys.argv[2], sys.argv[3]
for attempt in range(int(sys.argv[4])):
    (here / f"ready{attempt}-{name}").touch()
    while not (here / f"go{attempt}").exists():
        time.sleep(0.0005)
    out = str(here / f"out{attempt}")
    status = main(["sweep", "--config", config, "--out", out, "--workers", "1", "--no-progress"])
    print(f"attempt {attempt} status {status}", flush=True)
"""
"""Imports octo_casadi once, then for each attempt: says it is ready, waits for the signal, runs a sweep."""


def test_two_sweeps_with_different_bases_started_together_cannot_both_be_accepted(tmp_path) -> None:
    """Two processes start sweeps of different bases on one directory at the same instant (twice
    over): one runs, the other is refused with status 2, and the directory holds the accepted
    sweep's run only."""
    attempts = 2
    procs = {}
    for name, drag in (("drag", ""), ("free", "[base.drag]\nc_tan = 0.0\nc_per = 0.0\n")):
        cfg = tmp_path / f"{name}.toml"
        cfg.write_text(
            '[base.geometry]\nn_segments = 4\n[base.solver]\nduration = 0.1\nbackend = "vm"\n'
            + drag
            + '[grid]\n"activation.ac_a" = [0.5]\n'
        )
        cmd = [sys.executable, "-c", _AT_THE_SIGNALS, str(tmp_path), name, str(cfg), str(attempts)]
        procs[name] = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for attempt in range(attempts):
        ready = [tmp_path / f"ready{attempt}-{name}" for name in procs]
        deadline = time.time() + 300
        while time.time() < deadline and not all(r.exists() for r in ready):
            assert all(p.poll() is None for p in procs.values()), [p.communicate() for p in procs.values()]
            time.sleep(0.005)
        (tmp_path / f"go{attempt}").touch()
    outputs = {name: p.communicate(timeout=300) for name, p in procs.items()}
    for attempt in range(attempts):
        status = {n: int(re.search(rf"attempt {attempt} status (\d+)", o).group(1)) for n, (o, _) in outputs.items()}
        assert sorted(status.values()) == [0, 2], outputs
        (accepted,) = [n for n, s in status.items() if s == 0]
        runs = list((tmp_path / f"out{attempt}" / "runs").glob("[!.]*.json"))
        assert len(runs) == 1
        c_tan = json.loads(runs[0].read_text())["config"]["drag"]["c_tan"]
        assert (c_tan == 0.0) == (accepted == "free")
    refusals = "".join(err for _, err in outputs.values())
    assert refusals.count("in use by another sweep") + refusals.count("another base configuration") == attempts


def test_a_directory_in_use_by_a_running_sweep_is_refused_and_resumes_afterwards(tmp_path) -> None:
    """While a sweep runs (another process), a second one on its directory, even with the same base,
    is refused at once; once the first has finished, the second resumes without recomputing."""
    cfg = tmp_path / "busy.toml"
    cfg.write_text(
        '[base.geometry]\nn_segments = 4\n[base.solver]\nduration = 0.3\nbackend = "vm"\n'
        '[grid]\n"activation.ac_t" = [0.20, 0.21, 0.22, 0.23, 0.24, 0.25]\n[output]\ndir = "out"\n'
    )
    proc, runs = start_sweep(cfg, 1, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        if proc.poll() is None:
            with pytest.raises(ConfigError, match="is in use by another sweep"):
                run_sweep(load_sweep(cfg), workers=1, progress=False)
    finally:
        _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    again = run_sweep(load_sweep(cfg), workers=1, progress=False)
    assert again.computed == [] and len(again.rows) == 6


def _cut(path: Path) -> None:
    path.write_bytes(path.read_bytes()[:200])


@pytest.mark.parametrize(
    "damage",
    [
        pytest.param(lambda r: r.write_text("[1, 2]"), id="record-a-list"),
        pytest.param(lambda r: r.write_text('"row"'), id="record-a-string"),
        pytest.param(lambda r: r.write_text('{"row": [1]}'), id="row-a-list"),
        pytest.param(lambda r: r.write_text('{"row": '), id="record-truncated"),
        pytest.param(lambda r: _cut(r.with_suffix(".npz")), id="npz-cut"),
        pytest.param(lambda r: r.with_suffix(".npz").unlink(), id="npz-missing"),
    ],
)
def test_a_damaged_run_is_computed_again_not_trusted(tmp_path, damage) -> None:
    """A record of the wrong JSON type, or a truncated trajectory, is not a finished point: the next
    sweep computes it again (and only it) and the summary is whole."""
    point = (SweepPoint.from_dict({"activation.ac_a": 0.5}), SweepPoint.from_dict({"activation.ac_a": 0.6}))
    first = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    record = tmp_path / "out" / "runs" / f"{point[0].key_for(BASE)}.json"
    damage(record)
    again = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    assert again.computed == [point[0].key_for(BASE)]
    timeless = [[{k: v for k, v in r.items() if k != "wall_time"} for r in rs] for rs in (first.rows, again.rows)]
    assert timeless[0] == timeless[1]
    Trajectory.load(record.with_suffix(".npz"))


@pytest.mark.parametrize(
    ("manifest", "match"),
    [
        ("[1, 2]", r"not a sweep manifest \(a JSON object with a 'base' table; found list\)"),
        ('{"base": 3}', r"not a sweep manifest .*found int"),
        ('"base"', r"not a sweep manifest .*found str"),
        ('{"base": ', r"not a sweep manifest"),
    ],
)
def test_a_damaged_manifest_is_refused_and_the_runs_kept(tmp_path, manifest, match, capsys) -> None:
    """sweep.json of the wrong JSON type: one line naming it (status 2 from the command), runs untouched."""
    from octo_casadi.cli import main

    point = (SweepPoint.from_dict({"activation.ac_a": 0.5}),)
    run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    (tmp_path / "out" / "sweep.json").write_text(manifest)
    kept = sorted(p.name for p in (tmp_path / "out" / "runs").iterdir())
    with pytest.raises(ConfigError, match=match):
        run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    cfg = tmp_path / "s.toml"
    cfg.write_text('[base.geometry]\nn_segments = 4\n[grid]\n"activation.ac_a" = [0.5]\n')
    assert main(["sweep", "--config", str(cfg), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "sweep.json" in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert sorted(p.name for p in (tmp_path / "out" / "runs").iterdir()) == kept
