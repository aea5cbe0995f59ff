"""Ctrl-C through CasADi: make an interrupt stop the work instead of looking like a solver failure.

CasADi checks for Ctrl-C while it evaluates the model. When it finds one, it aborts the
evaluation and the integrator or IPOPT reports a failure (IDAS: ``IDA_RES_FAIL``), so the
``KeyboardInterrupt`` itself never reaches Python. Code that recovers from solver failures
(the simulator integrates interval by interval, IPOPT shortens its step) would then carry
on as if nothing had been asked.

:func:`watch_interrupts` records every SIGINT that arrives inside its block (and still
passes it to the previous handler, so CasADi aborts as before); :func:`check_interrupt`
raises ``KeyboardInterrupt`` if one was recorded, and leaving the block does the same.
Watches nest: an interrupt seen by an inner one is seen by every enclosing one. Outside
the main thread, or where SIGINT is ignored (sweep workers), they do nothing.

:func:`terminate_as_interrupt` makes SIGTERM (what ``kill``, a batch scheduler or a container
stop sends) act as Ctrl-C inside its block: finished results are kept and no temporary file
is left; :func:`terminated` then says the stop was a SIGTERM (exit status 143, not 130).
"""

from __future__ import annotations

import datetime
import functools
import json
import os
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

from ..files import atomic_write, json_clean

__all__ = [
    "check_interrupt",
    "interrupt_requested",
    "interruptible",
    "kept_on_interrupt",
    "partial_path",
    "terminate_as_interrupt",
    "terminated",
    "watch_interrupts",
]

F = TypeVar("F", bound=Callable[..., Any])

_state = {"depth": 0, "hit": False, "terminated": False}


def interrupt_requested() -> bool:
    """True if Ctrl-C arrived inside the current (outermost) watch."""
    return _state["depth"] > 0 and _state["hit"]


def check_interrupt() -> None:
    """Raise ``KeyboardInterrupt`` if Ctrl-C arrived inside the current watch."""
    if interrupt_requested():
        raise KeyboardInterrupt


@contextmanager
def watch_interrupts() -> Iterator[None]:
    """Record Ctrl-C inside this block and raise ``KeyboardInterrupt`` when leaving it."""
    previous = signal.getsignal(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread() or not callable(previous):
        yield
        return

    def handler(signum, frame):
        _state["hit"] = True
        previous(signum, frame)

    if _state["depth"] == 0:
        _state["hit"] = False
    signal.signal(signal.SIGINT, handler)
    _state["depth"] += 1
    try:
        yield
    except KeyboardInterrupt:
        raise
    except BaseException as exc:
        if _state["hit"]:
            raise KeyboardInterrupt from exc
        raise
    else:
        check_interrupt()
    finally:
        _state["depth"] -= 1
        signal.signal(signal.SIGINT, previous)


def terminated() -> bool:
    """True if a SIGTERM arrived inside the current :func:`terminate_as_interrupt` block."""
    return _state["terminated"]


@contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Inside this block SIGTERM does what Ctrl-C does: it calls the SIGINT handler of the moment
    (``KeyboardInterrupt``, recorded by any :func:`watch_interrupts`), so the code that keeps
    finished work on Ctrl-C keeps it on SIGTERM too. Outside the main thread it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        _state["terminated"] = True
        on_interrupt = signal.getsignal(signal.SIGINT)
        if callable(on_interrupt):
            on_interrupt(signal.SIGINT, frame)
        else:  # Ctrl-C ignored here (a moment while sweep workers start): stop all the same
            raise KeyboardInterrupt

    _state["terminated"] = False
    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def interruptible(fn: F) -> F:
    """Decorator: run ``fn`` inside :func:`watch_interrupts`."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with watch_interrupts():
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def _holds_something(value: Any) -> bool:
    """True unless ``value`` is an empty container or made only of empty containers."""
    if isinstance(value, dict):
        return any(_holds_something(v) for v in value.values())
    if isinstance(value, list | tuple):
        return len(value) > 0
    return value is not None


def partial_path(path: Any, suffix: str) -> Path:
    """Where the finished part of an interrupted result meant for ``path`` goes:
    ``<stem>.partial-<UTC time>-<process id><suffix>`` beside it, so that each interruption keeps
    its own, also two runs interrupted in the same second (two live processes never share an id).
    Its length does not depend on the time, so an output pre-check can test the name in advance."""
    path = Path(path)
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%dT%H%M%SZ")
    return path.with_name(f"{path.stem}.partial-{stamp}-{os.getpid()}{suffix}")


@contextmanager
def kept_on_interrupt(path: Any, finished: Any, what: str) -> Iterator[None]:
    """On Ctrl-C inside the block, write ``finished`` (the results so far, JSON-able: a list or a
    dict of lists, filled as the work goes) to ``<stem>.partial-<UTC time>.json`` beside ``path``
    and stop with a message naming it; nothing is written if nothing had finished.

    ``path`` itself is only ever written complete, so an interrupted rerun of a committed result
    never replaces it with part of one, and each interruption keeps its own partial file.
    """
    try:
        yield
    except KeyboardInterrupt:
        if not _holds_something(finished):
            raise
        path = Path(path)
        partial = partial_path(path, ".json")
        text = json.dumps(json_clean(finished), indent=2)
        atomic_write(partial, lambda tmp: Path(tmp).write_text(text))
        raise KeyboardInterrupt(f"the finished {what} are in {partial}; {path} is unchanged") from None
