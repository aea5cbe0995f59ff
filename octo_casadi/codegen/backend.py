"""Backend resolution: 'vm', 'compiled' or 'auto' (SolverOptions.backend) to a compiled function or
CasADi's virtual machine."""

from __future__ import annotations

import sys

import casadi as ca

from .background import build_in_background, builds_deferred
from .cache import CompiledFunction, CompilerError
from .compiling import compile_function, find_cached

BACKENDS = ("vm", "compiled", "auto")


def resolve_backend(
    fn: ca.Function,
    backend: str,
    *,
    what: str | None = None,
    progress: bool = True,
    jacobian: ca.Function | None = None,
) -> CompiledFunction | None:
    """The compiled function the backend asks for, or None for CasADi's virtual machine.

    'vm': None. 'compiled': :func:`compile_function` (builds now if need be). 'auto': the cached
    library if there is one, else None, having started a background build for later runs
    (:func:`build_in_background`; a line on stderr says so unless not ``progress``). ``jacobian``:
    a Jacobian of our own for the library (:func:`compile_function`'s).
    """
    if backend == "vm":
        return None
    if backend == "compiled":
        return compile_function(fn, what=what, progress=progress, jacobian=jacobian)
    if backend != "auto":
        raise ValueError(f"backend = {backend!r} is not allowed: use one of {', '.join(BACKENDS)}")
    try:
        found = find_cached(fn, jacobian=jacobian)
        log = build_in_background(fn, what=what, jacobian=jacobian) if found is None else None
    except CompilerError as err:  # an unusable cache: 'auto' still runs, and says why it cannot compile
        print(f"octo_casadi: {err}; this run uses CasADi's virtual machine", file=sys.stderr, flush=True)
        return None
    if found is None:
        if log is not None and progress:
            print(
                f"octo_casadi: this run uses CasADi's virtual machine; {what or fn.name()}: compiling in the "
                f"background{' after this run' if builds_deferred() else ''} for later runs (log {log})",
                file=sys.stderr,
                flush=True,
            )
    return found
