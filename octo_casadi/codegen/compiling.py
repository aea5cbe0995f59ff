"""Compiling a CasADi function into the cache: the C compiler, its flags, the two units (equations
and Jacobian) compiled in parallel, the time estimate, and the library landed atomically."""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca

from ..progress import ticking
from .cache import (
    CompiledFunction,
    CompilerError,
    Entry,
    cache_dir,
    cache_error,
    ensure_directory,
    load,
    locked,
    remove_leftovers,
    sha256,
)

DEFAULT_FLAGS = ("-O1",)
"""Our choice for the equations: -O1 compiles faster and runs about as fast. Measured on the 20-segment
DAE: -O2 and -O3 make one residual call about 6% faster (2.6 against 2.7 us), but residual calls are a fifth
of an IDAS step (linear solves, CasADi's call wrapping and the integrator are the rest), so a run gains
about 1%, below the noise of a 2-core machine."""


JACOBIAN_FLAGS = ("-O0",)
"""Our choice for the Jacobian: -O0. It is nine tenths of the generated C and most of the compile time,
and it is evaluated only when the integrator refreshes its Newton matrix (a few dozen times per run
against thousands of residual calls), so optimising it buys little run time for a much longer compile
(docs/performance.md, "Compile time")."""


_DEFAULT_RATE = 3.0e-4
"""Seconds of compiling per generated instruction before the cache has recorded a build (measured: 20 s
for the 64k instructions of 20 segments, 73 s for 129k at 40, 263 s for 260k at 80, on a busy 2-core machine;
docs/performance.md); later estimates follow the recorded build closest in size."""


def find_compiler() -> str | None:
    """The C compiler to use: $CC, else cc, gcc or clang on the PATH; None if there is none."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def dynamics_function(dae: dict, name: str) -> ca.Function:
    """The formulation's equations as a Function with CasADi's integrator signature."""
    empty = ca.SX(0, 1)
    inputs = [dae["t"], dae["x"], dae.get("z", empty), dae["p"], dae["u"]]
    outputs = [dae["ode"], dae.get("alg", empty), empty, empty]
    return ca.Function(name, inputs, outputs, ca.dyn_in(), ca.dyn_out())


def generate_source(functions: list[ca.Function], name: str) -> str:
    """C source defining the given functions (CasADi's code generator)."""
    gen = ca.CodeGenerator(name + ".c", {"with_header": False})
    for fn in functions:
        gen.add(fn)
    return gen.dump()


def _entry(fn: ca.Function, with_jacobian: bool, compiler: str, directory: Path, jacobian: ca.Function | None) -> Entry:
    key = [fn.serialize(), str(with_jacobian), compiler, *DEFAULT_FLAGS, *JACOBIAN_FLAGS, ca.__version__]
    if jacobian is not None:
        key.append(jacobian.serialize())
    digest = hashlib.sha256("\n".join(key).encode()).hexdigest()[:20]
    return Entry(directory / f"{fn.name()}_{digest}.so")


def _rate(directory: Path, instructions: int) -> float:
    """Seconds per generated instruction, from the cache's record of the build closest in size, or a default."""
    best: tuple[float, float] | None = None
    for record in directory.glob("*.json"):
        with contextlib.suppress(OSError, ValueError, TypeError, AttributeError, KeyError):
            held = json.loads(record.read_text())
            if held["instructions"] > 0 and held["compile_time"] > 0:
                distance = abs(math.log(held["instructions"] / max(instructions, 1)))
                if best is None or distance < best[0]:
                    best = (distance, held["compile_time"] / held["instructions"])
    return best[1] if best is not None else _DEFAULT_RATE


def _compile_units(
    compiler: str, units: list[tuple[Path, tuple[str, ...]]], out: Path, name: str, expected: float, progress: bool
) -> None:
    """Compile the units in parallel (each with its flags) and link them into the shared library ``out``."""
    procs = []
    for src, flags in units:
        cmd = [compiler, "-c", "-fPIC", *flags, str(src), "-o", str(src.with_suffix(".o"))]
        procs.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
    with ticking(f"compiling {name}", expected, disable=None if progress else True):
        errors = [proc.communicate()[1] for proc in procs]
    for proc, err in zip(procs, errors, strict=True):
        if proc.returncode != 0:
            raise CompilerError(f"{compiler} failed on the generated code for {name}: {err[-2000:]}")
    objects = [str(src.with_suffix(".o")) for src, _ in units]
    proc = subprocess.run([compiler, "-shared", *objects, "-o", str(out), "-lm"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise CompilerError(f"{compiler} failed to link the compiled code for {name}: {proc.stderr[-2000:]}")


def _build(fn: ca.Function, jac: ca.Function | None, entry: Entry, compiler: str, what: str, progress: bool) -> float:
    """Generate, compile and install the library with its record (we hold the lock). Returns seconds."""
    start = time.perf_counter()
    directory = entry.library.parent
    instructions = fn.n_instructions() + (jac.n_instructions() if jac is not None else 0)
    estimate = _rate(directory, instructions) * instructions
    if progress:
        print(
            f"octo_casadi: compiling {what} ({fn.name()}: equations{' and Jacobian' if jac is not None else ''}, "
            f"{instructions / 1e3:.0f}k operations) to C, once: about {max(estimate, 1.0):.0f} s; "
            f"cached in {directory}",
            file=sys.stderr,
            flush=True,
        )
    build = directory / f".build-{entry.stem}-{os.getpid()}"
    try:
        shutil.rmtree(build, ignore_errors=True)
        build.mkdir()
        units = [(build / "equations.c", DEFAULT_FLAGS)]
        (build / "equations.c").write_text(generate_source([fn], fn.name()))
        if jac is not None:
            # a unit of its own: compiled in parallel with the equations, with its own (lighter) flags
            (build / "jacobian.c").write_text(generate_source([jac], jac.name()))
            units.append((build / "jacobian.c", JACOBIAN_FLAGS))
        out = build / entry.library.name
        _compile_units(compiler, units, out, fn.name(), estimate, progress)
        seconds = time.perf_counter() - start
        record = {
            "library": entry.library.name,
            "size": out.stat().st_size,
            "sha256": sha256(out),
            "instructions": instructions,
            "compile_time": seconds,
            "compiler": compiler,
            "flags": {"equations": list(DEFAULT_FLAGS), "jacobian": list(JACOBIAN_FLAGS)},
            "casadi": ca.__version__,
        }
        # the record goes first: a library is loaded only once both are in place and agree
        (build / "record.json").write_text(json.dumps(record, indent=1))
        os.replace(build / "record.json", entry.record)
        os.replace(out, entry.library)
    except OSError as err:
        raise cache_error(directory, "could not take the compiled library", err) from err
    finally:
        shutil.rmtree(build, ignore_errors=True)
    return seconds


def prepare(
    fn: ca.Function, with_jacobian: bool, directory: Path | None, jacobian: ca.Function | None
) -> tuple[str, Entry]:
    compiler = find_compiler()
    if compiler is None:
        raise CompilerError(
            "no C compiler found (looked for $CC, cc, gcc, clang): install one, or use SolverOptions(backend='vm')"
        )
    if jacobian is not None and jacobian.name() != f"jac_{fn.name()}":
        raise ValueError(f"jacobian is named {jacobian.name()!r}: CasADi finds it only as 'jac_{fn.name()}'")
    directory = directory or cache_dir()
    ensure_directory(directory)
    return compiler, _entry(fn, with_jacobian, compiler, directory, jacobian)


def compile_function(
    fn: ca.Function,
    *,
    with_jacobian: bool = True,
    directory: Path | None = None,
    jacobian: ca.Function | None = None,
    what: str | None = None,
    progress: bool = True,
) -> CompiledFunction:
    """Compile ``fn`` (and its Jacobian, which CasADi then finds as ``jac_<name>``), cached.

    ``jacobian`` replaces CasADi's exact Jacobian by another function of the same signature
    (e.g. an approximation that an integrator's Newton iteration may use). ``what`` names the
    model in the message printed (to stderr, unless not ``progress``) before a build.

    A cached library is used only if it matches its recorded size and sha256; otherwise it is
    rebuilt. Concurrent processes build a library once (the others wait for it).

    Raises :class:`CompilerError` if there is no C compiler, compilation fails or the cache
    directory cannot be used.
    """
    compiler, entry = prepare(fn, with_jacobian, directory, jacobian)
    if entry.verified():
        return CompiledFunction(load(fn, entry), entry.library, 0.0, True)
    with locked(entry, wait=True):
        if entry.verified():  # another process built it while we waited
            return CompiledFunction(load(fn, entry), entry.library, 0.0, True)
        remove_leftovers(entry)
        jac = (jacobian or fn.jacobian()) if with_jacobian else None
        seconds = _build(fn, jac, entry, compiler, what or fn.name(), progress)
    return CompiledFunction(load(fn, entry), entry.library, seconds, False)


def find_cached(
    fn: ca.Function, *, with_jacobian: bool = True, directory: Path | None = None, jacobian: ca.Function | None = None
) -> CompiledFunction | None:
    """``fn`` compiled, if a verified library is cached (never builds); None otherwise or without a compiler.

    ``jacobian``: as in :func:`compile_function`. Raises :class:`CompilerError` if the cache directory cannot be used.
    """
    if find_compiler() is None:
        return None
    _, entry = prepare(fn, with_jacobian, directory, jacobian)
    return CompiledFunction(load(fn, entry), entry.library, 0.0, True) if entry.verified() else None
