"""The documentation site: every object the API reference names exists and has a docstring, the
public functions of the documented modules too, and (when MkDocs is installed) the site builds with --strict."""

from __future__ import annotations

import importlib
import inspect
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
API = ROOT / "docs" / "api.md"


def _documented() -> list[str]:
    return re.findall(r"^::: ([\w.]+)", API.read_text(), flags=re.M)


def _resolve(dotted: str):
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for name in parts[k:]:
            obj = getattr(obj, name)
        return obj
    raise ImportError(dotted)


@pytest.mark.parametrize("dotted", _documented())
def test_every_documented_object_has_a_docstring(dotted: str) -> None:
    obj = _resolve(dotted)
    assert inspect.getdoc(obj), f"{dotted} has no docstring"
    if inspect.ismodule(obj):
        for name in getattr(obj, "__all__", []):
            member = getattr(obj, name)
            if inspect.isfunction(member) or inspect.isclass(member):
                assert inspect.getdoc(member), f"{dotted}.{name} has no docstring"


def test_every_page_of_docs_is_in_the_site_navigation() -> None:
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = sorted(p.name for p in (ROOT / "docs").glob("*.md"))
    missing = [p for p in pages if p not in nav]
    assert not missing, f"docs pages not in mkdocs.yml's nav: {missing}"


@pytest.mark.skipif(shutil.which("mkdocs") is None, reason="mkdocs is not installed (pip install '.[docs]')")
def test_the_site_builds_strictly(tmp_path) -> None:
    pytest.importorskip("mkdocstrings")
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={**__import__("os").environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert (tmp_path / "site" / "api" / "index.html").is_file()


def test_every_test_the_documentation_names_exists() -> None:
    """`tests/<file>` and `tests/<file>::<test>` in the README and docs/ name files and tests that exist
    (the tests mirror the package, and a moved or renamed test must take its references along)."""
    missing = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for path, test in re.findall(r"\b(tests/[\w/]+\.(?:py|c))(?:::(\w+))?", page.read_text()):
            if not (ROOT / path).is_file():
                missing.append(f"{page.name}: {path}")
            elif test and not re.search(rf"^def {test}\(", (ROOT / path).read_text(), flags=re.M):
                missing.append(f"{page.name}: {path}::{test}")
    assert not missing, missing
