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
"""

from __future__ import annotations

import functools
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

__all__ = ["check_interrupt", "interrupt_requested", "interruptible", "watch_interrupts"]

F = TypeVar("F", bound=Callable[..., Any])

_state = {"depth": 0, "hit": False}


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


def interruptible(fn: F) -> F:
    """Decorator: run ``fn`` inside :func:`watch_interrupts`."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with watch_interrupts():
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
