"""The order in which the integrator sees the state: a permutation of x = (q, v).

CasADi's sparse LU (``csparse``, the default linear solver) factors the
Newton matrix of IDAS in the order of the unknowns it is given, the states first and the
pressures last. The equations couple each mass pair only with its neighbours along the arm,
so that matrix is a chain plus a border (the pressures). In the model's own order, base to
tip, eliminating the chain from the base fills every pressure's row and column from its
compartment to the tip. Nested dissection (:func:`nested_dissection`: each half of the arm
first, the pair between them last, recursively) confines that fill to a few separators.
On the standard reach's Newton matrix (:func:`factor_fill`) the factors hold 15 % fewer
nonzeros at 20 segments, 30 % at 40, 47 % at 80, and an IDAS step executes 10 %, 23 % and 40 %
fewer instructions (counted with valgrind, docs/performance.md). The permutation changes only
the roundoff, and with it the step sequence, so a trajectory moves by no more than the
integration error.

Only the integrator and the equations handed to it (``Simulator.dynamics``,
``ForwardReach.integrator``) see the permuted state: :func:`ordered_integrator` wraps the
integrator in an :class:`OrderedIntegrator` called in the model's order, so simulations,
trajectories, sensitivities and exports keep x = (q, v) as :mod:`octo_casadi.model.layout`
defines it.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..model.layout import COORDINATES_PER_PAIR

__all__ = [
    "OrderedIntegrator",
    "factor_fill",
    "nested_dissection",
    "ordered_integrator",
    "reorder",
    "reorder_function",
    "state_order",
]


def nested_dissection(n: int) -> list[int]:
    """An elimination order of the nodes 0..n-1 of a chain: both halves (recursively), then their separator."""
    if n < 0:
        raise ValueError(f"n = {n} is out of range: use n >= 0")

    def order(nodes: list[int]) -> list[int]:
        if len(nodes) <= 1:
            return nodes
        mid = len(nodes) // 2
        return order(nodes[:mid]) + order(nodes[mid + 1 :]) + [nodes[mid]]

    return order(list(range(n)))


def state_order(kind: str, n_segments: int) -> np.ndarray:
    """The permutation P with x_solver = x[P] (length 8 n) for SolverOptions.state_order ``kind``.

    'model' is the identity; 'nested_dissection' orders the free mass pairs 1..n by
    :func:`nested_dissection`, positions before velocities, each pair's four coordinates in
    the model's order.
    """
    n_q = COORDINATES_PER_PAIR * n_segments
    if kind == "model":
        return np.arange(2 * n_q)
    if kind != "nested_dissection":
        raise ValueError(f"state_order = {kind!r} is not allowed: use 'nested_dissection' or 'model'")
    pairs = nested_dissection(n_segments)
    q = np.concatenate([COORDINATES_PER_PAIR * j + np.arange(COORDINATES_PER_PAIR) for j in pairs])
    return np.concatenate([q, n_q + q]) if n_q else np.arange(0)


def is_identity(order: np.ndarray) -> bool:
    return bool(np.array_equal(order, np.arange(order.size)))


def check_order(order: Any, n_x: int) -> np.ndarray:
    """``order`` as an integer array, checked to be a permutation of 0..n_x-1 (ValueError otherwise)."""
    arr = np.asarray(order)
    if arr.shape != (n_x,) or not np.array_equal(np.sort(arr), np.arange(n_x)):
        raise ValueError(f"state order {arr.tolist()[:8]}... is not a permutation of the {n_x} differential states")
    return arr.astype(int)


def reorder(dae: dict, order: np.ndarray) -> dict:
    """The same equations (CasADi integrator dict form) with the differential state x permuted: x[order], ode[order]."""
    order = check_order(order, dae["x"].numel())
    if is_identity(order):
        return dae
    idx = order.tolist()
    return {**dae, "x": dae["x"][idx], "ode": dae["ode"][idx]}


def reorder_function(fn: ca.Function, order: np.ndarray) -> ca.Function:
    """A function of CasADi's integrator signature (t, x, z, p, u) -> (ode, alg, ...) with x and ode
    permuted like :func:`reorder`: rebuilt as SX if ``fn`` is SX (no extra cost per call), else
    wrapped in MX (e.g. around compiled C)."""
    order = check_order(order, fn.numel_in("x"))
    if is_identity(order):
        return fn
    sym = ca.SX.sym if fn.is_a("SXFunction") else ca.MX.sym
    args = [sym(name, fn.sparsity_in(i)) for i, name in enumerate(fn.name_in())]
    i_x, i_ode = fn.index_in("x"), fn.index_out("ode")
    call = list(args)
    call[i_x] = args[i_x][np.argsort(order).tolist()]
    out = fn(*call)
    out = list(out) if isinstance(out, (list, tuple)) else [out]
    out[i_ode] = out[i_ode][order.tolist()]
    return ca.Function(fn.name() + "_ordered", args, out, fn.name_in(), fn.name_out())


def factor_fill(dae: dict, order: np.ndarray) -> int:
    """Nonzeros of the sparse LU factors (L + U, the diagonal once) of the Newton matrix of ``dae``
    (a DAE with x and z, CasADi's integrator dict form, in the model's order) when its states are
    eliminated in ``order`` and the algebraic states last, as CasADi hands them to IDAS.

    The pattern is the structural one of J = d(ode, alg)/d(x, z) plus the diagonal c_j I of the
    states; it is factored by SciPy's SuperLU without column reordering and with diagonal pivots,
    which gives the same factors' pattern as CSparse's LU in CasADi (natural order, diagonal pivot
    when it is large enough), whatever the values.
    """
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    x, z = dae["x"], dae["z"]
    n_x, n_z = x.numel(), z.numel()
    pattern = ca.jacobian(ca.vertcat(dae["ode"], dae["alg"]), ca.vertcat(x, z)).sparsity()
    pattern = pattern + ca.Sparsity.diag(n_x + n_z)
    rows, cols = pattern.get_triplet()
    values = np.random.default_rng(0).uniform(-1.0, 1.0, len(rows))
    values[np.asarray(rows) == np.asarray(cols)] = 1.0e3  # diagonally dominant: every pivot is diagonal
    matrix = sp.csc_matrix((values, (rows, cols)), shape=(n_x + n_z, n_x + n_z))
    perm = np.concatenate([check_order(order, n_x), n_x + np.arange(n_z)])
    lu = splu(sp.csc_matrix(matrix[perm][:, perm]), permc_spec="NATURAL", diag_pivot_thresh=0.0)
    return int(lu.L.nnz + lu.U.nnz - (n_x + n_z))


class OrderedIntegrator:
    """A CasADi integrator that solves in the solver's state order, called in the model's.

    ``integrator(x0=..., z0=..., p=..., u=...)`` returns CasADi's result dict with ``xf`` in
    the model's order (a NumPy array); :meth:`stats` are the last run's; :meth:`function`
    is the same integrator as a CasADi function of the model's order, for symbolic use
    (differentiable like the integrator itself) and for saving.
    """

    def __init__(self, core: ca.Function, order: np.ndarray) -> None:
        self.core = core
        """The CasADi integrator itself, in the solver's order."""
        self.order = order
        self.inverse = np.argsort(order)
        self._function: ca.Function | None = None

    def __call__(self, **args: Any) -> dict[str, Any]:
        if "x0" in args:
            args["x0"] = np.asarray(args["x0"], dtype=float).reshape(-1)[self.order]
        out = self.core(**args)
        return {**out, "xf": np.asarray(out["xf"])[self.inverse]}

    def stats(self) -> dict[str, Any]:
        return self.core.stats()

    def function(self) -> ca.Function:
        """``(x0, z0, p, u) -> (xf, zf)`` with the states in the model's order, whatever the order."""
        if self._function is None:
            core = self.core
            x0 = ca.MX.sym("x0", self.order.size)
            z0 = ca.MX.sym("z0", core.sparsity_in("z0"))
            p = ca.MX.sym("p", core.sparsity_in("p"))
            u = ca.MX.sym("u", core.sparsity_in("u"))
            out = core(x0=x0[self.order.tolist()], z0=z0, p=p, u=u)
            xf = out["xf"][self.inverse.tolist(), :]
            names = ["x0", "z0", "p", "u"], ["xf", "zf"]
            self._function = ca.Function(core.name(), [x0, z0, p, u], [xf, out["zf"]], *names)
        return self._function


def ordered_integrator(
    name: str,
    solver: str,
    dynamics: dict | ca.Function,
    t0: float,
    grid: Any,
    options: dict[str, Any],
    order: np.ndarray,
) -> OrderedIntegrator:
    """A CasADi integrator of ``dynamics`` (already in the solver's order, e.g. by :func:`reorder`),
    called in the model's order. Per-state tolerances (``abstolv``) are given in the model's
    order and permuted here.
    """
    order = check_order(order, dynamics["x"].numel() if isinstance(dynamics, dict) else dynamics.numel_in("x"))
    opts = dict(options)
    n_x = order.size
    if "abstolv" in opts:
        tol = np.asarray(opts["abstolv"], dtype=float)
        opts["abstolv"] = np.concatenate([tol[:n_x][order], tol[n_x:]]).tolist()
    return OrderedIntegrator(ca.integrator(name, solver, dynamics, t0, grid, opts), order)
