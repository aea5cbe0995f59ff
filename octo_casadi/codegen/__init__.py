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
  goes to ``<name>_<digest>.log``). Without a C compiler 'auto' is the virtual machine. In a
  :func:`deferred_builds` block (``octo-arm simulate``'s run) the build starts as the block ends,
  so that it never competes with the run the user waits for.

The package: :mod:`~octo_casadi.codegen.cache` (the cache and its records),
:mod:`~octo_casadi.codegen.compiling` (the compiler, its flags, building a library),
:mod:`~octo_casadi.codegen.background` (the detached build of 'auto') and
:mod:`~octo_casadi.codegen.backend` (:func:`resolve_backend`).
"""

from __future__ import annotations

from .backend import BACKENDS, resolve_backend
from .background import BACKGROUND_NICENESS, build_in_background, deferred_builds
from .cache import STALE_AFTER, CompiledFunction, CompilerError, cache_dir
from .compiling import (
    DEFAULT_FLAGS,
    JACOBIAN_FLAGS,
    compile_function,
    dynamics_function,
    find_cached,
    find_compiler,
    generate_source,
)

__all__ = [
    "BACKENDS",
    "CompiledFunction",
    "CompilerError",
    "build_in_background",
    "deferred_builds",
    "cache_dir",
    "compile_function",
    "dynamics_function",
    "find_cached",
    "find_compiler",
    "resolve_backend",
    "BACKGROUND_NICENESS",
    "DEFAULT_FLAGS",
    "JACOBIAN_FLAGS",
    "STALE_AFTER",
    "generate_source",
]
