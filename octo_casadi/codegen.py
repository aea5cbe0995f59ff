"""C code generation and a disk cache of compiled model functions.

A formulation's right-hand side (in CasADi's integrator signature t, x, z, p, u -> ode, alg,
quad, zero) and its Jacobian are generated as C by ``casadi.CodeGenerator``, compiled into a
shared library by the system C compiler, and loaded back with ``casadi.external``; the
integrator then evaluates compiled code instead of CasADi's SX virtual machine (about three
times faster on the standard reach, see docs/performance.md).

Compiling takes seconds to minutes (the Jacobian is nine tenths of the C), so libraries are
cached. The cache directory is ``$OCTO_CASADI_CACHE``, else ``~/.cache/octo_casadi``. In it:

* ``<name>_<digest>.so``: the library; the digest hashes the function, the compiler, its flags
  and CasADi's version, so a changed model never loads a stale library;
* ``<name>_<digest>.json``: its record (size and sha256 of the library, compile time). A library
  is loaded only if it matches its record: a truncated, garbage or empty file (a full disk, a
  crash, a hand edit) is rebuilt, never loaded (a truncated library would crash the process);
* ``<name>_<digest>.lock``: held (``flock``) while the library is built, so that concurrent
  processes build it once; the others wait for it, or, with the 'auto' backend, do not wait;
* ``.build-<name>_<digest>-<pid>/``: where a build happens before the library is renamed into
  place. A process killed mid-build leaves one behind; the next build of that library, holding
  the lock, removes it.

Backends (``SolverOptions.backend``, resolved by :func:`resolve_backend`):

* 'vm': CasADi's virtual machine, no compiler;
* 'compiled': build the library now if it is not cached (saying what, and about how long), then use it;
* 'auto': the library if it is cached; otherwise run on the virtual machine and build the library
  for later runs in a detached background process (lock-protected and atomic, as above; its output
  goes to ``<name>_<digest>.log``). Without a C compiler 'auto' is the virtual machine.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from .progress import ticking

__all__ = [
    "BACKENDS",
    "CompiledFunction",
    "CompilerError",
    "build_in_background",
    "cache_dir",
    "compile_function",
    "dynamics_function",
    "find_cached",
    "find_compiler",
    "resolve_backend",
]

BACKENDS = ("vm", "compiled", "auto")

BACKGROUND_NICENESS = 10
"""How much lower the background build's priority is than its parent's (our choice: the run it was
started beside comes first, about ten to one for a core, yet on a busy machine the build still
advances; 19 would leave it about 1 part in 70)."""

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

STALE_AFTER = 3600.0
"""Seconds after which a leftover ``tmp*`` build folder of an older octo_casadi is removed."""

_DEFAULT_RATE = 3.0e-4
"""Seconds of compiling per generated instruction before the cache has recorded a build (measured: 20 s
for the 64k instructions of 20 segments, 73 s for 129k at 40, 263 s for 260k at 80, on a busy 2-core machine;
docs/performance.md); later estimates follow the recorded build closest in size."""


class CompilerError(RuntimeError):
    """No C compiler, the compiler failed on the generated code, or the cache is unusable."""


@dataclass(frozen=True)
class CompiledFunction:
    """A compiled CasADi function and where it came from."""

    function: ca.Function
    library: Path
    compile_time: float
    """Seconds spent generating and compiling (0 if the library was found in the cache)."""
    cached: bool


def cache_dir() -> Path:
    """Where compiled libraries are kept: ``$OCTO_CASADI_CACHE``, else ``~/.cache/octo_casadi``."""
    root = os.environ.get("OCTO_CASADI_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "octo_casadi"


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


# ---------------------------------------------------------------------------- the cache
def _cache_error(directory: Path, what: str, err: OSError) -> CompilerError:
    return CompilerError(
        f"the compiled-model cache {directory} {what} ({err.strerror or err}): set OCTO_CASADI_CACHE to a "
        "writable directory, or use SolverOptions(backend='vm')"
    )


def _ensure_directory(directory: Path) -> None:
    try:
        directory.mkdir(parents=True, exist_ok=True)
        if not os.access(directory, os.W_OK):
            raise PermissionError(13, "not writable")
    except OSError as err:
        raise _cache_error(directory, "cannot be used", err) from err


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@dataclass(frozen=True)
class _Entry:
    """One function's place in the cache (see the module docstring)."""

    library: Path

    @property
    def stem(self) -> str:
        return self.library.stem

    @property
    def record(self) -> Path:
        return self.library.with_suffix(".json")

    @property
    def lock(self) -> Path:
        return self.library.with_suffix(".lock")

    @property
    def log(self) -> Path:
        return self.library.with_suffix(".log")

    def verified(self) -> bool:
        """True if the library is there and matches its recorded size and sha256."""
        try:
            held = json.loads(self.record.read_text())
            size = self.library.stat().st_size
            return isinstance(held, dict) and size == held.get("size") and _sha256(self.library) == held.get("sha256")
        except (OSError, ValueError):
            return False


def _entry(
    fn: ca.Function, with_jacobian: bool, compiler: str, directory: Path, jacobian: ca.Function | None
) -> _Entry:
    key = [fn.serialize(), str(with_jacobian), compiler, *DEFAULT_FLAGS, *JACOBIAN_FLAGS, ca.__version__]
    if jacobian is not None:
        key.append(jacobian.serialize())
    digest = hashlib.sha256("\n".join(key).encode()).hexdigest()[:20]
    return _Entry(directory / f"{fn.name()}_{digest}.so")


@contextlib.contextmanager
def _locked(entry: _Entry, *, wait: bool) -> Iterator[bool]:
    """Hold the entry's lock; yields False (without waiting) if another process holds it and not ``wait``."""
    try:
        fd = os.open(entry.lock, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as err:
        raise _cache_error(entry.library.parent, "cannot be used", err) from err
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if not wait:
                yield False
                return
            print(
                f"octo_casadi: waiting for another process compiling {entry.stem} (lock {entry.lock})",
                file=sys.stderr,
                flush=True,
            )
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield True
    finally:
        os.close(fd)  # releases the lock


def _remove_leftovers(entry: _Entry) -> None:
    """Build folders of killed builds: this library's (we hold its lock), any other library's whose
    lock is free (nobody is building it), and an older octo_casadi's ``tmp*`` ones after an hour."""
    directory = entry.library.parent
    for path in directory.glob(".build-*"):
        stem = path.name[len(".build-") :].rsplit("-", 1)[0]
        if stem == entry.stem:
            shutil.rmtree(path, ignore_errors=True)
            continue
        with contextlib.suppress(CompilerError), _locked(_Entry(directory / f"{stem}.so"), wait=False) as free:
            if free:
                shutil.rmtree(path, ignore_errors=True)
    now = time.time()
    for path in directory.glob(".job-*"):  # a background build's order, left by a killed builder
        with contextlib.suppress(OSError):
            if now - path.stat().st_mtime > STALE_AFTER:
                path.unlink()
    for path in directory.glob("tmp*"):
        with contextlib.suppress(OSError):
            if path.is_dir() and now - path.stat().st_mtime > STALE_AFTER:
                shutil.rmtree(path, ignore_errors=True)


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


def _build(fn: ca.Function, jac: ca.Function | None, entry: _Entry, compiler: str, what: str, progress: bool) -> float:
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
            "sha256": _sha256(out),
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
        raise _cache_error(directory, "could not take the compiled library", err) from err
    finally:
        shutil.rmtree(build, ignore_errors=True)
    return seconds


def _load(fn: ca.Function, entry: _Entry) -> ca.Function:
    try:
        return ca.external(fn.name(), str(entry.library))
    except RuntimeError as err:
        raise CompilerError(
            f"the compiled library {entry.library} matches its record but does not load ({err}); delete it, "
            "or set OCTO_CASADI_CACHE to another directory"
        ) from err


def _prepare(
    fn: ca.Function, with_jacobian: bool, directory: Path | None, jacobian: ca.Function | None
) -> tuple[str, _Entry]:
    compiler = find_compiler()
    if compiler is None:
        raise CompilerError(
            "no C compiler found (looked for $CC, cc, gcc, clang): install one, or use SolverOptions(backend='vm')"
        )
    if jacobian is not None and jacobian.name() != f"jac_{fn.name()}":
        raise ValueError(f"jacobian is named {jacobian.name()!r}: CasADi finds it only as 'jac_{fn.name()}'")
    directory = directory or cache_dir()
    _ensure_directory(directory)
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
    compiler, entry = _prepare(fn, with_jacobian, directory, jacobian)
    if entry.verified():
        return CompiledFunction(_load(fn, entry), entry.library, 0.0, True)
    with _locked(entry, wait=True):
        if entry.verified():  # another process built it while we waited
            return CompiledFunction(_load(fn, entry), entry.library, 0.0, True)
        _remove_leftovers(entry)
        jac = (jacobian or fn.jacobian()) if with_jacobian else None
        seconds = _build(fn, jac, entry, compiler, what or fn.name(), progress)
    return CompiledFunction(_load(fn, entry), entry.library, seconds, False)


def find_cached(
    fn: ca.Function, *, with_jacobian: bool = True, directory: Path | None = None, jacobian: ca.Function | None = None
) -> CompiledFunction | None:
    """``fn`` compiled, if a verified library is cached (never builds); None otherwise or without a compiler.

    ``jacobian``: as in :func:`compile_function`. Raises :class:`CompilerError` if the cache directory cannot be used.
    """
    if find_compiler() is None:
        return None
    _, entry = _prepare(fn, with_jacobian, directory, jacobian)
    return CompiledFunction(_load(fn, entry), entry.library, 0.0, True) if entry.verified() else None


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
    run finds the library.
    """
    if find_compiler() is None:
        return None
    _, entry = _prepare(fn, with_jacobian, directory, jacobian)
    if entry.verified():
        return None
    with _locked(entry, wait=False) as free:
        if not free:
            return None  # being built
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
        raise _cache_error(entry.library.parent, "cannot be used", err) from err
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


def _lower_priority() -> None:
    """In the background build's process before it starts Python: its imports and compilers yield
    the cores to the user's run from the first instruction (os.nice in the build itself came after
    a second of imports at full priority, competing with the run it was started beside)."""
    with contextlib.suppress(OSError):
        os.nice(BACKGROUND_NICENESS)


def resolve_backend(
    fn: ca.Function, backend: str, *, what: str | None = None, progress: bool = True
) -> CompiledFunction | None:
    """The compiled function the backend asks for, or None for CasADi's virtual machine.

    'vm': None. 'compiled': :func:`compile_function` (builds now if need be). 'auto': the cached
    library if there is one, else None, having started a background build for later runs
    (:func:`build_in_background`; a line on stderr says so unless not ``progress``).
    """
    if backend == "vm":
        return None
    if backend == "compiled":
        return compile_function(fn, what=what, progress=progress)
    if backend != "auto":
        raise ValueError(f"backend = {backend!r} is not allowed: use one of {', '.join(BACKENDS)}")
    try:
        found = find_cached(fn)
        log = build_in_background(fn, what=what) if found is None else None
    except CompilerError as err:  # an unusable cache: 'auto' still runs, and says why it cannot compile
        print(f"octo_casadi: {err}; this run uses CasADi's virtual machine", file=sys.stderr, flush=True)
        return None
    if found is None:
        if log is not None and progress:
            print(
                f"octo_casadi: this run uses CasADi's virtual machine; {what or fn.name()} is being compiled in the "
                f"background for later runs (log {log})",
                file=sys.stderr,
                flush=True,
            )
    return found


def _main(job_path: str) -> int:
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


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1]))
