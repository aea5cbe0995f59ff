"""The package's rooms: what one module may take from another."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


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
