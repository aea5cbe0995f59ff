"""IPOPT's iteration callback: keep every iterate, and stop IPOPT when Ctrl-C arrives.

CasADi turns a Ctrl-C inside a model evaluation into an evaluation failure, which IPOPT
answers by shortening its step and going on (see :mod:`octo_casadi.integration.interrupt`). This
callback asks IPOPT to stop (``User_Requested_Stop``) at the next iteration instead; the
caller's interrupt watch then raises ``KeyboardInterrupt``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..integration.interrupt import interrupt_requested

__all__ = ["IterateRecorder"]


class IterateRecorder(ca.Callback):
    """IPOPT iteration callback keeping (f, x, g) of every iterate; stops IPOPT on Ctrl-C."""

    def __init__(self, n_x: int, n_g: int, progress=None, on_iterate=None) -> None:
        ca.Callback.__init__(self)
        self.n_x, self.n_g = n_x, n_g
        self.progress = progress
        """Called as progress(iteration, f) after every iterate (e.g. a tqdm bar's update)."""
        self.on_iterate = on_iterate
        """Called as on_iterate(x, lam_g, lam_x) after every iterate (e.g. a checkpoint's writer)."""
        self.iterates: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.construct("iterate_recorder", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        size = {"f": 1, "x": self.n_x, "lam_x": self.n_x, "g": self.n_g, "lam_g": self.n_g}.get(name, 0)
        return ca.Sparsity.dense(size, 1) if size else ca.Sparsity(0, 0)

    def eval(self, arg):
        names = [ca.nlpsol_out(i) for i in range(ca.nlpsol_n_out())]
        value = dict(zip(names, arg, strict=True))
        self.iterates.append(
            (float(value["f"]), np.asarray(value["x"]).ravel().copy(), np.asarray(value["g"]).ravel().copy())
        )
        if self.on_iterate is not None:
            lam_g, lam_x = (np.asarray(value[k]).ravel().copy() for k in ("lam_g", "lam_x"))
            self.on_iterate(self.iterates[-1][1], lam_g, lam_x)
        if self.progress is not None:
            self.progress(len(self.iterates), float(value["f"]))
        return [1 if interrupt_requested() else 0]  # non-zero: IPOPT stops (User_Requested_Stop)
