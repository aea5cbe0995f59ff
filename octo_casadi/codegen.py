"""C code generation and a disk cache of compiled model functions.

A formulation's right-hand side (in CasADi's integrator signature t, x, z, p, u -> ode, alg,
quad, zero) and its Jacobian are generated as C by ``casadi.CodeGenerator``, compiled into a
shared library by the system C compiler, and loaded back with ``casadi.external``; the
integrator then evaluates compiled code instead of CasADi's SX virtual machine (about three
times faster on the standard reach, see docs/performance.md).

Compiling the 20-segment model takes several seconds, so libraries are cached: the file name
carries a hash of the generated source, the compiler and its flags, and a library is built
once (atomically: compiled to a temporary name, then renamed) and reused by every later run
and process. The cache directory is ``$OCTO_CASADI_CACHE``, else ``~/.cache/octo_casadi``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

__all__ = ["CompiledFunction", "CompilerError", "cache_dir", "compile_function", "dynamics_function", "find_compiler"]

DEFAULT_FLAGS = ("-O1",)
"""Our choice: -O1 compiles faster and runs about as fast. Measured on the 20-segment DAE: -O2 and -O3
make one residual call about 6% faster (2.6 against 2.7 us), but residual calls are a fifth of an IDAS
step (linear solves, CasADi's call wrapping and the integrator are the rest), so a run gains about 1%,
below the noise of a 2-core machine."""


class CompilerError(RuntimeError):
    """No C compiler, or the compiler failed on the generated code."""


@dataclass(frozen=True)
class CompiledFunction:
    """A compiled CasADi function and where it came from."""

    function: ca.Function
    library: Path
    compile_time: float
    """Seconds spent generating and compiling (0 if the library was found in the cache)."""
    cached: bool


def cache_dir() -> Path:
    """Where compiled libraries are kept."""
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


def compile_function(
    fn: ca.Function,
    *,
    with_jacobian: bool = True,
    flags: tuple[str, ...] = DEFAULT_FLAGS,
    directory: Path | None = None,
    jacobian: ca.Function | None = None,
) -> CompiledFunction:
    """Compile ``fn`` (and its Jacobian, which CasADi then finds as ``jac_<name>``), cached.

    ``jacobian`` replaces CasADi's exact Jacobian by another function of the same signature
    (e.g. an approximation that an integrator's Newton iteration may use).

    Raises :class:`CompilerError` if there is no C compiler or compilation fails.
    """
    compiler = find_compiler()
    if compiler is None:
        raise CompilerError(
            "no C compiler found (looked for $CC, cc, gcc, clang): install one, or use SolverOptions(backend='vm')"
        )
    start = time.perf_counter()
    if jacobian is not None and jacobian.name() != f"jac_{fn.name()}":
        raise ValueError(f"jacobian is named {jacobian.name()!r}: CasADi finds it only as 'jac_{fn.name()}'")
    key = [fn.serialize(), str(with_jacobian), compiler, *flags, ca.__version__]
    if jacobian is not None:
        key.append(jacobian.serialize())
    digest = hashlib.sha256("\n".join(key).encode()).hexdigest()[:20]
    directory = directory or cache_dir()
    directory.mkdir(parents=True, exist_ok=True)
    library = directory / f"{fn.name()}_{digest}.so"
    cached = library.is_file()
    if not cached:
        functions = [fn, jacobian or fn.jacobian()] if with_jacobian else [fn]
        source = generate_source(functions, fn.name())
        with tempfile.TemporaryDirectory(dir=directory) as tmp:
            src = Path(tmp) / f"{fn.name()}.c"
            src.write_text(source)
            out = Path(tmp) / library.name
            proc = subprocess.run(
                [compiler, "-shared", "-fPIC", *flags, str(src), "-o", str(out), "-lm"],
                capture_output=True,
                text=True,
            )
            if proc.returncode != 0:
                raise CompilerError(f"{compiler} failed on the generated code for {fn.name()}: {proc.stderr[-2000:]}")
            os.replace(out, library)
    loaded = ca.external(fn.name(), str(library))
    return CompiledFunction(loaded, library, 0.0 if cached else time.perf_counter() - start, cached)
