"""The background build of backend 'auto': a detached, low-priority process (``python -m
octo_casadi.codegen JOB``, :func:`main`) that builds a library into the cache for later runs."""

from __future__ import annotations

import contextlib
import functools
import json
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import casadi as ca

from .cache import CompilerError, Entry, cache_error, locked
from .compiling import compile_function, find_compiler, prepare

BACKGROUND_NICENESS = 10
"""How much lower the background build's priority is than its parent's (our choice: the run it was
started beside comes first, about ten to one for a core, yet on a busy machine the build still
advances; 19 would leave it about 1 part in 70)."""


def build_in_background(
    fn: ca.Function,
    *,
    with_jacobian: bool = True,
    directory: Path | None = None,
    what: str | None = None,
    jacobian: ca.Function | None = None,
) -> Path | None:
    """Start a detached process that builds ``fn``'s library into the cache; returns its log file.

    None if the library is already cached, another process is building it, or there is no compiler;
    :class:`CompilerError` if the cache directory cannot be used. The build runs at low priority,
    outlives this process, and is atomic and lock-protected like :func:`compile_function`; a later
    run finds the library. In a :func:`deferred_builds` block the process starts as the block ends.
    """
    build = functools.partial(_start_build, fn, with_jacobian, directory, what, jacobian)
    if _DEFERRED is None:
        return build()
    entry = _wanted(fn, with_jacobian, directory, jacobian)
    if entry is None:
        return None
    _DEFERRED.append(build)
    return entry.log


def _wanted(fn: ca.Function, with_jacobian: bool, directory: Path | None, jacobian: ca.Function | None) -> Entry | None:
    """The cache entry of ``fn`` if its build is to start (a compiler, no library, no build under way), else None."""
    if find_compiler() is None:
        return None
    _, entry = prepare(fn, with_jacobian, directory, jacobian)
    if entry.verified():
        return None
    with locked(entry, wait=False) as free:
        return entry if free else None  # not free: being built


def _start_build(
    fn: ca.Function, with_jacobian: bool, directory: Path | None, what: str | None, jacobian: ca.Function | None
) -> Path | None:
    """:func:`build_in_background` now."""
    entry = _wanted(fn, with_jacobian, directory, jacobian)
    if entry is None:
        return None
    job = entry.library.parent / f".job-{entry.stem}-{os.getpid()}.job"
    try:
        fn.save(str(job.with_suffix(".casadi")))
        if jacobian is not None:  # a Jacobian of our own (compile_function's ``jacobian``)
            jacobian.save(str(job.with_suffix(".jac.casadi")))
        held = {"with_jacobian": with_jacobian, "what": what or fn.name(), "library": str(entry.library)}
        held["jacobian"] = jacobian is not None
        job.write_text(json.dumps(held))
        log = open(entry.log, "w")  # noqa: SIM115 (handed to the detached process)
    except OSError as err:
        raise cache_error(entry.library.parent, "cannot be used", err) from err
    with log:
        subprocess.Popen(
            [sys.executable, "-m", "octo_casadi.codegen", str(job)],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # not killed with this process or by its Ctrl-C
            close_fds=True,
            preexec_fn=_lower_priority if hasattr(os, "nice") else None,
        )
    return entry.log


AUTOGROUP = Path("/proc/self/autogroup")
"""Where Linux's autogroup scheduler keeps the niceness of this process's session."""


_DEFERRED: list[Callable[[], Path | None]] | None = None
"""The builds asked for in a :func:`deferred_builds` block, started as it ends (None: outside, at once)."""


@contextlib.contextmanager
def deferred_builds() -> Iterator[None]:
    """Background builds asked for in the block start as the block ends (however it ends), not at once.

    Around the run the user waits for (``octo-arm simulate``): the build then never shares the
    cores, the memory bandwidth or the caches with it, and is still detached (the command returns
    at once). Each build is checked again when it starts, so a library built meanwhile by another
    process is not built twice. Blocks nest: the outermost one starts them.
    """
    global _DEFERRED
    outer = _DEFERRED
    if outer is None:
        _DEFERRED = []
    try:
        yield
    finally:
        if outer is None:
            pending, _DEFERRED = _DEFERRED, None
            for build in pending:
                try:
                    build()
                except CompilerError as err:  # the cache became unusable meanwhile: the next run says so again
                    print(f"octo_casadi: no background build: {err}", file=sys.stderr, flush=True)


def builds_deferred() -> bool:
    """True inside a :func:`deferred_builds` block."""
    return _DEFERRED is not None


def _lower_priority() -> None:
    """In the background build's process before it starts Python: its imports and compilers yield
    the cores to the user's run from the first instruction (os.nice in the build itself came after
    a second of imports at full priority, competing with the run it was started beside).

    Its own session (``start_new_session``) is, where Linux groups the scheduling by session
    (``kernel.sched_autogroup_enabled``, the default of desktop distributions), a group of its own
    that the scheduler weighs as much as the whole session of the user's run, whatever the niceness
    of its processes (beside two CPU-bound processes, a cold 20-segment run took a median 2.9 s
    longer than the same run on the virtual machine without a build, 0.8 s once the group was
    lowered). So the group is lowered too: only in the new session's leader (raising a niceness
    back needs privileges; the caller's session is never touched).
    """
    with contextlib.suppress(OSError):
        os.nice(BACKGROUND_NICENESS)
    if os.getsid(0) == os.getpid():
        with contextlib.suppress(OSError), open(AUTOGROUP, "w") as group:
            group.write(str(BACKGROUND_NICENESS))


def main(job_path: str) -> int:
    """The detached background build (``python -m octo_casadi.codegen JOB``)."""
    job = Path(job_path)
    held = json.loads(job.read_text())
    fn = ca.Function.load(str(job.with_suffix(".casadi")))
    jac = ca.Function.load(str(job.with_suffix(".jac.casadi"))) if held.get("jacobian") else None
    directory = Path(held["library"]).parent
    try:
        compiled = compile_function(
            fn, with_jacobian=held["with_jacobian"], directory=directory, what=held["what"], jacobian=jac
        )
    finally:
        for path in (job, job.with_suffix(".casadi"), job.with_suffix(".jac.casadi")):
            with contextlib.suppress(OSError):
                path.unlink()
    if str(compiled.library) != held["library"]:
        print(f"octo_casadi: built {compiled.library}, but {held['library']} was asked for", flush=True)
        return 1
    print(f"octo_casadi: {compiled.library} ready ({compiled.compile_time:.1f} s)", flush=True)
    return 0
