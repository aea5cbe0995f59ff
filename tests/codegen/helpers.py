"""The arm and the tiny function the tests of octo_casadi.codegen share, and a build of it in another process."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np

import octo_casadi as oc
from octo_casadi import codegen

ROOT = Path(__file__).resolve().parents[2]


ARM = oc.ArmParameters().replace(geometry=oc.GeometryParameters(n_segments=5))


def tiny(name: str = "tiny") -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.sin(x) * ca.sum1(x)])


def evaluates(compiled: codegen.CompiledFunction) -> bool:
    x = np.array([0.1, 0.2, 0.3])
    return bool(np.allclose(np.asarray(compiled.function(x)).ravel(), np.sin(x) * x.sum()))


TINY_BUILD = (
    "from tests.codegen.helpers import tiny\nfrom octo_casadi import codegen\n"
    "c = codegen.compile_function(tiny())\nprint(c.cached, c.library)\n"
)


def build_elsewhere() -> Path:
    """The tiny function's library, built into the cache by a separate process."""
    run = subprocess.run([sys.executable, "-c", TINY_BUILD], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    return Path(run.stdout.split()[-1])
