"""The package's face and rooms: what ``import octo_casadi`` loads, the names it offers, and what one
module may take from another."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import octo_casadi as oc

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("scipy.signal", "scipy.interpolate", "matplotlib", "dask", "octo_casadi.optimal_control")


def _modules_after(code: str) -> set[str]:
    """The modules loaded by a fresh interpreter that runs ``code``."""
    probe = code + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd=ROOT)
    return set(json.loads(out.stdout.splitlines()[-1]))


def test_import_loads_no_heavy_module() -> None:
    loaded = _modules_after("import octo_casadi")
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


def test_heavy_modules_are_loaded_where_used() -> None:
    # the lazy names resolve, and pull in what they need only then
    loaded = _modules_after("import octo_casadi as oc\noc.bend_point")
    assert "scipy.signal" not in loaded  # bend_point's module, not its scipy, until it runs
    loaded = _modules_after(
        "import numpy as np\nfrom octo_casadi.analysis import tangential_velocity\n"
        "tangential_velocity(np.linspace(0, 1, 20), np.zeros((20, 2)), window=0.3)"
    )
    assert "scipy.signal" in loaded


def test_all_names_resolve_and_old_names_keep_working() -> None:
    for name in oc.__all__:
        assert getattr(oc, name) is not None
    # names the package exported before its __all__ was trimmed, now building blocks in subpackages
    for name, home in [
        ("build_ode", "formulation"),
        ("consistent_state", "formulation"),
        ("build_geometry", "geometry"),
        ("straight_points", "geometry"),
        ("ArmModel", "model"),
        ("activation_from_metadata", "model"),
        ("segment_radius", "drag_experiment"),
        ("ExportedSimulator", "export"),
    ]:
        assert name not in oc.__all__
        module = __import__(f"octo_casadi.{home}", fromlist=[name])
        assert getattr(oc, name) is getattr(module, name)
    assert callable(oc.simulate) and oc.export is oc.export_model  # the functions, not their modules
    assert set(oc.__all__) <= set(dir(oc))


def test_every_name_the_readme_uses_is_there() -> None:
    used = set(re.findall(r"\boc\.([A-Za-z_]\w*)", (ROOT / "README.md").read_text()))
    assert used, "the README's examples use octo_casadi as oc"
    missing = [name for name in sorted(used) if not hasattr(oc, name)]
    assert not missing, missing


def test_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no_such_name"):
        oc.no_such_name  # noqa: B018


def test_plotting_and_citations_resolve_on_first_use() -> None:
    loaded = _modules_after("import octo_casadi as oc\nassert '@article' in oc.citations()")
    assert "matplotlib" not in loaded
    loaded = _modules_after("import octo_casadi as oc\noc.plotting.plot_snapshots")
    assert "matplotlib" in loaded


def test_every_parameter_name_is_imported_from_the_package() -> None:
    """octo_casadi.parameters is a package of small modules; every name it had as one module is still
    importable from it, and each class has one home (the optimal-control package re-exports the same object)."""
    import octo_casadi
    import octo_casadi.optimal_control
    import octo_casadi.parameters as parameters

    for name in (
        "ADDED_LATER LARGEST_INTEGER MAX_OUTPUT_TIMES AmplitudeOptions ArmParameters ConstraintParameters "
        "DragParameters EnvironmentParameters GeometryParameters InitialShapeParameters LinearMuscleParameters "
        "MuscleParameters NonlinearMuscleParameters ParameterError PerturbationParameters SolverOptions "
        "WaveParameters check_optional_types describe_parameters param parameters_from_dict with_added_later"
    ).split():
        assert name in parameters.__all__ and getattr(parameters, name) is not None, name
    assert octo_casadi.optimal_control.AmplitudeOptions is parameters.AmplitudeOptions
    assert octo_casadi.AmplitudeOptions is parameters.AmplitudeOptions
    assert parameters.AmplitudeOptions.__module__ == "octo_casadi.parameters.options"
    for path in (ROOT / "octo_casadi" / "parameters").glob("*.py"):
        assert len(path.read_text().splitlines()) < 400, path.name


def underscore_imports(source: str) -> list[tuple[int, str, str]]:
    """(line, module, name) of every ``from module import _name`` in ``source`` (dunder names allowed)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            module = "." * node.level + (node.module or "")
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.endswith("__"):
                    found.append((node.lineno, module, alias.name))
    return found


def test_the_scan_finds_an_underscore_import() -> None:
    source = "from .simulate import Simulator, _pieces\nfrom __future__ import annotations\nimport os\n"
    assert underscore_imports(source) == [(1, ".simulate", "_pieces")]


def test_no_module_imports_another_modules_underscore_name() -> None:
    """A name another module relies on is public: an underscore name stays inside its module."""
    offenders = [
        f"{path.relative_to(ROOT)}:{line}: from {module} import {name}"
        for folder in ("octo_casadi", "tests")
        for path in sorted((ROOT / folder).rglob("*.py"))
        for line, module, name in underscore_imports(path.read_text())
    ]
    assert not offenders, "underscore names imported across modules:\n" + "\n".join(offenders)


# --- the tests mirror the package ---------------------------------------------------------------
# octo_casadi/<sub>/<module>.py is tested in tests/<sub>/test_<module>.py. The modules below have no
# mirror of their own: the value names the test file that covers them (it must name the module or
# one of its public names), or is None when there is no behaviour to test (or a known gap, said so).
NOT_MIRRORED: dict[str, str | None] = {
    "_version.py": None,  # the version string, checked by `octo-arm --version` in tests/cli/test_parser.py
    "constants.py": None,  # two numbers
    "bibliography.py": "tests/cli/test_results.py",  # `octo-arm cite` and oc.citations()
    "calibration.py": "tests/model/test_muscles.py",  # the passive-muscle calibration of Y05 Fig. 4
    "compare.py": "tests/plotting/test_figures.py",  # plot_comparison and `octo-arm compare`
    "drag_experiment.py": "tests/test_reproduction.py",  # the paper's drag measurement (Fig. 3)
    "files.py": "tests/test_trajectory.py",  # atomic writes; the output checks in test_bad_input
    "import_guard.py": "tests/test_bad_input.py",  # Ctrl-C during the package's import
    "lazy.py": "tests/test_package.py",  # the lazy names of octo_casadi and octo_casadi.analysis
    "cli/free_form.py": "tests/optimal_control/test_free_form_task.py",  # `octo-arm free-form` and its files
    "cli/sweep.py": "tests/sweep/test_run.py",  # `octo-arm sweep`: its statuses, resuming, Ctrl-C
    "analysis/errors.py": "tests/analysis/test_metrics.py",  # AnalysisError
    "integration/engine.py": "tests/test_simulate.py",  # every Simulator run goes through it
    "integration/options.py": "tests/test_simulate.py",  # the step rule, pieces and statistics
    "model/arm.py": "tests/baseline/test_numpy_model.py",  # every force against the NumPy oracle
    "model/perturbation.py": "tests/test_perturbation.py",  # the perturbation, from the model to the CLI
    "parameters/muscles.py": "tests/model/test_muscles.py",  # the muscles at work (Y05 Eqs. 10-11); defaults: test_arm
    "parameters/options.py": "tests/test_bad_input.py",  # the ranges of WaveParameters, SolverOptions, AmplitudeOptions
    "parameters/perturbation.py": "tests/test_perturbation.py",  # PerturbationParameters, from the model to the CLI
    "optimal_control/curve.py": "tests/optimal_control/test_amplitude.py",  # the amplitude-time curve
    "optimal_control/freeform.py": "tests/optimal_control/test_free_form_task.py",  # solve_free_form
    "optimal_control/reach_constraint.py": "tests/optimal_control/test_amplitude.py",  # IPOPT's reach callbacks
    "optimal_control/reduced_space.py": "tests/optimal_control/test_free_form_task.py",  # the reduced-space route
    "optimal_control/shooting_hessian.py": "tests/optimal_control/test_shooting.py",  # single shooting's Hessian
    "optimal_control/multiple_shooting_hessian.py": "tests/optimal_control/test_shooting.py",  # its Hessian
    "optimal_control/verification.py": "tests/optimal_control/test_free_form_task.py",  # verify_field, wave_reference
    "optimal_control/mesh_continuation.py": "tests/optimal_control/test_collocation.py",  # refinement_path
    "optimal_control/warm_start.py": "tests/optimal_control/test_collocation.py",  # the mesh transfer, the march
    "optimal_control/iterates.py": "tests/test_progress.py",  # IPOPT's iterations on a bar
    "optimal_control/measure.py": "tests/optimal_control/test_amplitude.py",  # the reach measure
    "optimal_control/sensitivity.py": "tests/optimal_control/test_amplitude.py",  # exact gradients
    "plotting/curves.py": "tests/plotting/test_figures.py",  # `octo-arm curves` and its axis units
    "optimal_control/task.py": "tests/optimal_control/test_free_form_task.py",  # Task and ControlGrid
}
# Test files of no single module: tables across the package, and the repository's other parts.
CROSS_CUTTING = {
    "test_bad_input.py",  # bad input, table by table (issue #7)
    "test_reproduction.py",  # the paper's claims
    "test_perturbation.py",  # the perturbation through the model, the export, the gradients, the CLI
    "test_package.py",  # the package's face and rooms
    "test_docs.py",  # the documentation site
    "test_examples.py",  # the notebooks in examples/
    "test_benchmark.py",  # scripts/benchmark.py
    "test_summaries.py",  # the results' .summary() texts, across modules
}


def _modules() -> list[Path]:
    package = ROOT / "octo_casadi"
    return sorted(p.relative_to(package) for p in package.rglob("*.py") if p.name not in ("__init__.py", "__main__.py"))


def _mirror(module: Path) -> Path:
    return Path("tests") / module.parent / f"test_{module.name}"


def _public_names(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = {n.name for n in tree.body if isinstance(n, ast.FunctionDef | ast.ClassDef)}
    names |= {t.id for n in tree.body if isinstance(n, ast.Assign) for t in n.targets if isinstance(t, ast.Name)}
    return {name for name in names if not name.startswith("_")}


def test_every_module_has_a_test_module_that_mirrors_it() -> None:
    missing = [
        f"octo_casadi/{m}: add {_mirror(m)} (or an entry in NOT_MIRRORED)"
        for m in _modules()
        if not (ROOT / _mirror(m)).is_file() and m.as_posix() not in NOT_MIRRORED
    ]
    assert not missing, "modules without tests that mirror them:\n" + "\n".join(missing)


def test_not_mirrored_entries_are_true() -> None:
    modules = {m.as_posix(): m for m in _modules()}
    for name, covering in NOT_MIRRORED.items():
        assert name in modules, f"NOT_MIRRORED names octo_casadi/{name}, which does not exist"
        assert not (ROOT / _mirror(modules[name])).is_file(), f"{_mirror(modules[name])} exists: drop {name}"
        if covering is not None:
            text = (ROOT / covering).read_text()
            names = _public_names(ROOT / "octo_casadi" / name) | {Path(name).stem}
            assert any(re.search(rf"\b{re.escape(n)}\b", text) for n in names), f"{covering} does not test {name}"


def test_every_test_module_mirrors_a_module() -> None:
    modules = {m.as_posix() for m in _modules()}
    strays = [
        str(path.relative_to(ROOT))
        for path in sorted((ROOT / "tests").rglob("test_*.py"))
        if str(path.relative_to(ROOT / "tests").parent / path.name.removeprefix("test_")).removeprefix("./")
        not in modules
        and (path.parent != ROOT / "tests" or path.name not in CROSS_CUTTING)
    ]
    assert not strays, (
        "test files that mirror no module of octo_casadi (move to tests/<sub>/test_<module>.py, or add"
        " a cross-cutting table to CROSS_CUTTING):\n" + "\n".join(strays)
    )


def test_test_folders_are_packages() -> None:
    # two test files of one name in two folders (tests/model/test_layout.py, a tests/test_layout.py)
    # would otherwise collide at collection
    folders = {p.parent for p in (ROOT / "tests").rglob("test_*.py")}
    assert all((folder / "__init__.py").is_file() for folder in folders), sorted(map(str, folders))


PUBLIC_STDLIB_UNDERSCORE_NAMES = {"os._exit"}
"""Documented standard-library names that start with an underscore (os._exit: leave at once)."""


def test_no_module_reads_another_objects_private_attributes() -> None:
    """The package's rule against importing underscore names, for attribute access too (e.g. the
    velocity figure used BendPoint._phase2_start): only self and cls reach their own private names."""
    import ast
    from pathlib import Path

    offenders = []
    for path in sorted(Path(oc.__file__).parent.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
                if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                    if ast.unparse(node) in PUBLIC_STDLIB_UNDERSCORE_NAMES:
                        continue
                    offenders.append(f"{path.name}:{node.lineno} {ast.unparse(node)}")
    assert offenders == []
