"""Names of a package resolved on first use (PEP 562).

A package that lists its names by home module here imports a module only when one of its names
is first asked for, so that ``import octo_casadi`` (and every command-line call or sweep worker)
does not pay for SciPy's signal processing, Matplotlib or the optimal-control stack it does not use.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_names(
    package: str,
    homes: dict[str, tuple[str, ...]],
    namespace: dict[str, Any],
    submodules: tuple[str, ...] = (),
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of ``package`` (its ``__name__``) whose ``namespace`` is
    its ``globals()``: each name of ``homes[module]`` comes from ``package.module`` on first use
    (and is then kept in the namespace), each of ``submodules`` is that submodule itself."""
    module_of = {name: module for module, names in homes.items() for name in names}

    def getattr_(name: str) -> Any:
        if name in submodules:
            return importlib.import_module(f".{name}", package)
        module = module_of.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{module}", package), name)
        namespace[name] = value
        return value

    def dir_() -> list[str]:
        return sorted(set(namespace) | set(module_of) | set(submodules))

    return getattr_, dir_
