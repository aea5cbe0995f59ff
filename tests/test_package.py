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
