"""The octopus-arm model in plain, vectorized NumPy: an independent oracle for the CasADi model.

Everything here is written from the specification in ``docs/model.md`` (Yekutieli et al.
2005, "Y05"), not from the symbolic model of :mod:`octo_casadi.model`. Only the numeric
inputs are shared: the parameter dataclasses of :mod:`octo_casadi.parameters` and the rest
geometry and initial posture of :mod:`octo_casadi.geometry`.

Units are SI throughout: m, s, kg, N, Pa (N/m^2).

Conventions (``docs/model.md``, "Geometry and state"): mass pair ``i = 0..n`` sits at relaxed
arc length ``i L / n``; compartment ``j = 0..n-1`` lies between pairs ``j`` and ``j + 1``;
the base pair 0 is clamped. The free coordinates ``q`` (4n,) list pairs 1..n, each as
``(x_ventral, y_ventral, x_dorsal, y_dorsal)``. Internally a configuration is held as an
array of pair blocks of shape (n+1, 4) in the same per-pair order, base included, so that
the ventral points are ``P[:, 0:2]`` and the dorsal points ``P[:, 2:4]``.

Muscles are ordered dorsal longitudinal (n), ventral longitudinal (n), transverse (n+1).

Example::

    from scipy.integrate import solve_ivp
    arm = NumpyArm()  # the paper's arm and standard travelling wave
    sol = solve_ivp(arm.rhs, (0.0, 0.2), arm.initial_state(), method="BDF", rtol=1e-8, atol=1e-10)
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solveh_banded

from ..geometry import build_geometry, initial_points
from ..parameters import ArmParameters, WaveParameters

__all__ = ["NumpyArm", "segment_activation", "wave_activation"]

_FV_MIN_VELOCITY = -1.0
"""Normalised velocity v/vmax at and below which F_v = 0 (Y05 Eq. 10, shortening at vmax)."""
_FV_MAX = 1.8
"""Plateau of F_v for lengthening muscle (Y05 Eq. 10), reached at v/vmax = 0.8."""


def segment_activation(
    t,
    n_segments: int,
    ac_a: float = 0.625,
    ac_t: float = 1.0,
    profile: str = "constant",
    beta: float = 1.0,
    i0: float = 1.0,
    termination_position: float | None = None,
    termination_length: float = 0.4,
) -> np.ndarray:
    """Travelling-wave segment activations (Y05 Eqs. 12-13, footnote 7, Fig. 8F) [-].

    ``a_i(t) = ac_a / 2 [1 + tanh(beta (xi(t) - i + i0))] e_i`` for segments i = 1..n
    (1 proximal), with the front position ``xi`` in segments: ``t n / ac_t`` for the
    constant-velocity front, ``n (10 u^3 - 15 u^4 + 6 u^5)``, ``u = min(t / ac_t, 1)``, for
    the bell-shaped one. ``e_i`` falls linearly from 1 to 0 over ``termination_length``
    (fraction of the arm) ending at ``termination_position`` (fraction of the arm),
    evaluated at each segment's centre ``(i - 1/2) / n``; ``e_i = 1`` without termination.

    Parameters
    ----------
    t : time [s], a scalar or an array of any shape.
    n_segments : number of segments n.
    ac_a : amplitude [-]; ac_t : travelling time of the front to the tip [s].
    profile : "constant" or "bell".
    beta : steepness [1/segment]; i0 : offset of the front [segments].

    Returns
    -------
    Activations of shape ``np.shape(t) + (n,)``.
    """
    n = int(n_segments)
    t = np.asarray(t, dtype=float)[..., None]
    i = np.arange(1, n + 1, dtype=float)
    if profile == "constant":
        xi = t * (n / ac_t)
    elif profile == "bell":
        u = np.minimum(t / ac_t, 1.0)
        xi = n * u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
    else:
        raise ValueError(f"profile = {profile!r} is not allowed: use 'constant' or 'bell'")
    a = 0.5 * ac_a * (1.0 + np.tanh(beta * (xi - i + i0)))
    if termination_position is not None:
        centre = (i - 0.5) / n
        a = a * np.clip((termination_position - centre) / termination_length, 0.0, 1.0)
    return a


def wave_activation(t, n_segments: int, wave: WaveParameters | None = None) -> np.ndarray:
    """:func:`segment_activation` with the fields of a :class:`WaveParameters` [-]."""
    w = wave or WaveParameters()
    return segment_activation(
        t,
        n_segments,
        ac_a=w.ac_a,
        ac_t=w.ac_t,
        profile=w.profile,
        beta=w.beta,
        i0=w.i0,
        termination_position=w.termination_position,
        termination_length=w.termination_length,
    )


def _softplus(x: np.ndarray, width: float) -> np.ndarray:
    """width * log(1 + exp(x / width)), overflow-safe."""
    return width * np.logaddexp(0.0, x / width)


class NumpyArm:
    """The arm of ``docs/model.md`` in NumPy: forces, areas, Jacobian, pressures, accelerations.

    Parameters
    ----------
    params : the arm; default the paper's (:class:`ArmParameters`).
    wave : the travelling wave used by :meth:`rhs`; default the standard reach
        (:class:`WaveParameters`: ac_a = 0.625, ac_t = 1 s, constant-velocity front).

    Attributes (all NumPy arrays, read-only by convention)
    ----------
    mass : diagonal of the mass matrix on the free coordinates (4n,) [kg].
    base_points : clamped base pair, rows ventral, dorsal (2, 2) [m].
    q0 : initial free positions of the pre-reach posture (4n,) [m].
    target_area : constant compartment areas s_c = s(q0) (n,) [m^2].
    muscle_area : cross-section of each muscle, strength ratios applied (3n+1,) [m^2].
    relaxed_length : relaxed length l_r of each muscle (3n+1,) [m].
    optimal_length : l0 = l_r / relaxed_length_ratio (3n+1,) [m].
    velocity_gain, position_gain : Baumgarte gains k_v [1/s] and k_p [1/s^2].
    n_rhs : number of :meth:`rhs` evaluations so far.
    """

    def __init__(self, params: ArmParameters | None = None, wave: WaveParameters | None = None) -> None:
        self.params = params = params or ArmParameters()
        self.wave = wave or WaveParameters()
        geo = build_geometry(params)
        self.geometry = geo
        n = self.n_segments = geo.n_segments
        self.n_q = 4 * n

        points = initial_points(geo, params.initial_shape)  # (2n+2, 2), ventral/dorsal interleaved
        self.base_points = points[:2].copy()
        self._base_block = points[:2].ravel()  # (x_v, y_v, x_d, y_d) of pair 0
        self.q0 = points[2:].ravel().copy()

        # Inertia and weight. Pair blocks (n+1, 4); the base entries of the inverse mass are
        # zero so that the clamped pair takes no part in M^-1 products.
        pm = np.asarray(geo.point_mass).reshape(n + 1, 2)
        self.mass = np.repeat(np.asarray(geo.point_mass)[2:], 2)
        inv = np.repeat(1.0 / pm, 2, axis=1)
        inv[0] = 0.0
        self._inv_mass_blocks = inv
        pw = np.asarray(geo.point_weight).reshape(n + 1, 2)
        self._weight_ventral = pw[:, 0].copy()  # [N], along -y
        self._weight_dorsal = pw[:, 1].copy()

        # Muscles: dorsal longitudinal (n), ventral longitudinal (n), transverse (n+1).
        mp = params.muscle
        r_lt = math.sqrt(mp.longitudinal_to_transverse)
        r_dv = math.sqrt(mp.dorsal_to_ventral)
        a_long = np.asarray(geo.longitudinal_area)
        self.muscle_area = np.concatenate(
            [a_long * r_lt * r_dv, a_long * r_lt / r_dv, np.asarray(geo.transverse_area) / r_lt]
        )
        seg = np.asarray(geo.segment_length)
        self.relaxed_length = np.concatenate([seg, seg, np.asarray(geo.width)])
        self.optimal_length = self.relaxed_length / mp.relaxed_length_ratio
        self.n_muscles = 3 * n + 1
        self._setup_muscle_law()

        # Drag and environment.
        env = params.environment
        self._rho_w = env.water_density
        self._nu = env.kinematic_viscosity
        self._drag = params.drag

        # Constraint.
        self.velocity_gain = params.constraint.velocity_gain
        self.position_gain = params.constraint.position_gain
        self.target_area = self.areas(self.q0)
        self.n_rhs = 0

    # ------------------------------------------------------------------ set-up helpers

    def _setup_muscle_law(self) -> None:
        mp = self.params.muscle
        A, lr, l0 = self.muscle_area, self.relaxed_length, self.optimal_length
        self._model = mp.model
        if mp.model == "nonlinear":
            nl = mp.nonlinear
            self._fmax = A * nl.max_stress  # [N]
            self._inv_l0 = 1.0 / l0  # [1/m]
            self._inv_vmax = 1.0 / (nl.max_shortening_velocity * l0)  # [s/m]
            self._fa_halfwidth = 1.0 - nl.active_zero_length  # [l0]
            self._fp_slack = nl.passive_slack_length  # [l0]
            self._fp_scale = nl.passive_unit_length - nl.passive_slack_length  # [l0]
            self._fp_exponent = nl.passive_exponent
            self._fv_smoothing = nl.force_velocity_smoothing  # [vmax]
            self._damping = nl.passive_damping * A / lr  # [N s/m]
        else:
            li = mp.linear
            l_ref = lr if li.stiffness_length == "relaxed" else l0
            self._k0 = li.passive_stiffness * A / l_ref  # [N/m]
            self._kmax = li.active_stiffness * A / l_ref  # [N/m]
            self._l_rest = li.rest_length_ratio * l0  # [m]
            self._damping = li.damping * A / l_ref  # [N s/m]

    # ------------------------------------------------------------------ conversions

    def blocks(self, q: np.ndarray) -> np.ndarray:
        """Pair blocks (n+1, 4) [m] of free positions q (4n,), the clamped base prepended."""
        P = np.empty((self.n_segments + 1, 4))
        P[0] = self._base_block
        P[1:] = np.reshape(q, (self.n_segments, 4))
        return P

    def _velocity_blocks(self, v: np.ndarray) -> np.ndarray:
        V = np.empty((self.n_segments + 1, 4))
        V[0] = 0.0
        V[1:] = np.reshape(v, (self.n_segments, 4))
        return V

    def points(self, q: np.ndarray) -> np.ndarray:
        """All point positions (2n+2, 2) [m], base included, point 2i ventral, 2i+1 dorsal."""
        return self.blocks(q).reshape(-1, 2)

    def initial_state(self) -> np.ndarray:
        """The pre-reach posture at rest, x = (q0, 0) (8n,) [m, m/s]."""
        return np.concatenate([self.q0, np.zeros(self.n_q)])

    def muscle_activation(self, a: np.ndarray) -> np.ndarray:
        """Activation of each muscle (3n+1,) [-] from the segment activations a (n,).

        Longitudinal muscles take their segment's; a transverse muscle between two segments
        the mean of theirs, the first and last their only segment's.
        """
        a = np.asarray(a, dtype=float)
        trans = np.empty(self.n_segments + 1)
        trans[0] = a[0]
        trans[-1] = a[-1]
        trans[1:-1] = 0.5 * (a[:-1] + a[1:])
        return np.concatenate([a, a, trans])

    # ------------------------------------------------------------------ muscles

    def _muscle_geometry(self, P: np.ndarray, V: np.ndarray):
        """Vector along each muscle (3n+1, 2) [m], its length [m], unit vector, dl/dt [m/s]."""
        d = np.concatenate([P[1:, 2:4] - P[:-1, 2:4], P[1:, 0:2] - P[:-1, 0:2], P[:, 2:4] - P[:, 0:2]])
        dv = np.concatenate([V[1:, 2:4] - V[:-1, 2:4], V[1:, 0:2] - V[:-1, 0:2], V[:, 2:4] - V[:, 0:2]])
        length = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
        e = d / length[:, None]
        rate = e[:, 0] * dv[:, 0] + e[:, 1] * dv[:, 1]
        return length, e, rate

    def tension(self, length: np.ndarray, rate: np.ndarray, act: np.ndarray) -> np.ndarray:
        """Muscle tensions (3n+1,) [N], positive when pulling.

        length [m], rate = dl/dt [m/s] and act [-] per muscle. Nonlinear (Y05 Eq. 10 with the
        closed forms of docs/model.md): ``A sigma_max [a F_a(l/l0) F_v(v/vmax) + F_p(l/l0)]
        + alpha0 A / l_r dl/dt``. Linear (Y05 Eq. 11): ``(k0 + kmax a)(l - l_rest) + alpha dl/dt``.
        """
        if self._model == "nonlinear":
            x = length * self._inv_l0
            z = (x - 1.0) / self._fa_halfwidth
            fa = np.maximum(0.0, 1.0 - z * z) ** 2
            fp = (np.maximum(0.0, x - self._fp_slack) / self._fp_scale) ** self._fp_exponent
            vs = rate * self._inv_vmax
            eps = self._fv_smoothing
            if eps > 0.0:
                fv = _softplus(vs - _FV_MIN_VELOCITY, eps) - _softplus(vs - _FV_MIN_VELOCITY - _FV_MAX, eps)
            else:
                fv = np.clip(vs - _FV_MIN_VELOCITY, 0.0, _FV_MAX)
            return self._fmax * (act * fa * fv + fp) + self._damping * rate
        return (self._k0 + self._kmax * act) * (length - self._l_rest) + self._damping * rate

    def muscles(self, q: np.ndarray, v: np.ndarray, a: np.ndarray):
        """Length [m], dl/dt [m/s], tension [N] and activation [-] of each muscle (3n+1,)."""
        length, _, rate = self._muscle_geometry(self.blocks(q), self._velocity_blocks(v))
        act = self.muscle_activation(a)
        return length, rate, self.tension(length, rate, act), act

    def _muscle_force(self, P: np.ndarray, V: np.ndarray, a: np.ndarray, F: np.ndarray) -> np.ndarray:
        """Add the muscle forces to the pair blocks F (n+1, 4) [N]; returns the lengths."""
        n = self.n_segments
        length, e, rate = self._muscle_geometry(P, V)
        T = self.tension(length, rate, self.muscle_activation(a))
        te = T[:, None] * e  # force on the start point of each muscle, towards its end
        dors, vent, trans = te[:n], te[n : 2 * n], te[2 * n :]
        F[:-1, 2:4] += dors
        F[1:, 2:4] -= dors
        F[:-1, 0:2] += vent
        F[1:, 0:2] -= vent
        F[:, 0:2] += trans
        F[:, 2:4] -= trans
        return length

    # ------------------------------------------------------------------ gravity and drag

    def _gravity_force(self, F: np.ndarray) -> None:
        """Add the weights in water, (rho_arm - rho_water) V g shared like the mass, along -y [N]."""
        F[:, 1] -= self._weight_ventral
        F[:, 3] -= self._weight_dorsal

    def _drag_on(self, u: np.ndarray, t: np.ndarray, nrm: np.ndarray, r: np.ndarray, length: np.ndarray, share: float):
        """Drag (n, 2) [N] on a body moving at u (n, 2) [m/s] (Y05 Eqs. 6-7).

        t, nrm: unit axis and normal (n, 2); r: radius [m]; length: compartment length [m];
        share: the fraction of the compartment's areas the body represents.
        """
        dp = self._drag
        un = u[:, 0] * nrm[:, 0] + u[:, 1] * nrm[:, 1]
        ut = u[:, 0] * t[:, 0] + u[:, 1] * t[:, 1]
        if dp.model == "reynolds":
            floor2 = dp.reynolds_velocity_floor**2
            re_n = 2.0 * r * np.sqrt(un * un + floor2) / self._nu
            re_t = length * np.sqrt(ut * ut + floor2) / self._nu
            c_per = 1.0 + 10.0 * re_n ** (-2.0 / 3.0)
            c_tan = 0.64 / np.sqrt(re_t)
        else:
            c_per, c_tan = dp.c_per, dp.c_tan
        half_rho = 0.5 * self._rho_w * share
        mag_n = -half_rho * c_per * (2.0 * r * length) * np.abs(un) * un
        mag_t = -half_rho * c_tan * (2.0 * math.pi * r * length) * np.abs(ut) * ut
        return mag_n[:, None] * nrm + mag_t[:, None] * t

    def _drag_force(self, P: np.ndarray, V: np.ndarray, trans_length: np.ndarray, F: np.ndarray) -> None:
        """Add the water drag to the pair blocks F (n+1, 4) [N]."""
        dp = self._drag
        if dp.model == "off":
            return
        mid = 0.5 * (P[:, 0:2] + P[:, 2:4])
        axis = mid[1:] - mid[:-1]
        length = np.sqrt(axis[:, 0] ** 2 + axis[:, 1] ** 2)
        t = axis / length[:, None]
        nrm = np.stack([-t[:, 1], t[:, 0]], axis=1)
        r = 0.25 * (trans_length[:-1] + trans_length[1:])  # half the mean current width
        # corners (pair block rows, column slice): ventral j, ventral j+1, dorsal j, dorsal j+1
        corners = ((slice(None, -1), slice(0, 2)), (slice(1, None), slice(0, 2)))
        corners += ((slice(None, -1), slice(2, 4)), (slice(1, None), slice(2, 4)))
        if dp.sharing == "compartment":
            u = 0.25 * sum(V[rows, cols] for rows, cols in corners)
            quarter = 0.25 * self._drag_on(u, t, nrm, r, length, 1.0)
            for rows, cols in corners:
                F[rows, cols] += quarter
        else:
            for rows, cols in corners:
                F[rows, cols] += self._drag_on(V[rows, cols], t, nrm, r, length, 0.25)

    def force_components(self, q: np.ndarray, v: np.ndarray, a: np.ndarray):
        """Muscle, gravity and drag forces on the free coordinates, each (4n,) [N].

        q [m], v [m/s] (4n,), a (n,) segment activations [-].
        """
        P, V = self.blocks(q), self._velocity_blocks(v)
        n1 = self.n_segments + 1
        fm, fg, fd = np.zeros((n1, 4)), np.zeros((n1, 4)), np.zeros((n1, 4))
        length = self._muscle_force(P, V, np.asarray(a, dtype=float), fm)
        self._gravity_force(fg)
        self._drag_force(P, V, length[2 * self.n_segments :], fd)
        return fm[1:].ravel(), fg[1:].ravel(), fd[1:].ravel()

    def _force_blocks(self, P: np.ndarray, V: np.ndarray, a: np.ndarray) -> np.ndarray:
        F = np.zeros((self.n_segments + 1, 4))
        length = self._muscle_force(P, V, a, F)
        self._gravity_force(F)
        self._drag_force(P, V, length[2 * self.n_segments :], F)
        return F

    def forces(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Applied force f = f_muscle + f_gravity + f_drag on the free coordinates (4n,) [N].

        q [m], v [m/s] (4n,); a (n,) segment activations [-].
        """
        F = self._force_blocks(self.blocks(q), self._velocity_blocks(v), np.asarray(a, dtype=float))
        return F[1:].ravel()

    # ------------------------------------------------------------------ constraints

    @staticmethod
    def _corners(P: np.ndarray):
        """Shoelace corners of each compartment, order ventral j, ventral j+1, dorsal j+1, dorsal j."""
        return P[:-1, 0:2], P[1:, 0:2], P[1:, 2:4], P[:-1, 2:4]

    def _areas_blocks(self, P: np.ndarray) -> np.ndarray:
        c = self._corners(P)
        s = np.zeros(self.n_segments)
        for k in range(4):
            a, b = c[k], c[(k + 1) % 4]
            s += a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
        return 0.5 * s

    def areas(self, q: np.ndarray) -> np.ndarray:
        """Compartment areas s(q) (n,) [m^2] (shoelace, positive for the reference arm)."""
        return self._areas_blocks(self.blocks(q))

    def _jacobian_blocks(self, P: np.ndarray):
        """Nonzero blocks of G = ds/dq [m]: row j's derivatives by pair j and by pair j+1, (n, 4) each."""
        c0, c1, c2, c3 = self._corners(P)

        def grad(prev, nxt):  # d/d(x_k, y_k) of the shoelace sum, from the neighbours k-1, k+1
            return 0.5 * (nxt[:, 1] - prev[:, 1]), 0.5 * (prev[:, 0] - nxt[:, 0])

        g0, g1, g2, g3 = grad(c3, c1), grad(c0, c2), grad(c1, c3), grad(c2, c0)
        lo = np.stack([g0[0], g0[1], g3[0], g3[1]], axis=1)  # pair j: ventral j (c0), dorsal j (c3)
        hi = np.stack([g1[0], g1[1], g2[0], g2[1]], axis=1)  # pair j+1: ventral (c1), dorsal (c2)
        return lo, hi

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Dense constraint Jacobian G = ds/dq (n, 4n) [m]."""
        n = self.n_segments
        lo, hi = self._jacobian_blocks(self.blocks(q))
        G = np.zeros((n, 4 * n + 4))
        rows = np.arange(n)
        cols = 4 * rows[:, None] + np.arange(4)[None, :]
        G[rows[:, None], cols] = lo
        G[rows[:, None], cols + 4] = hi
        return G[:, 4:]

    def _gamma_blocks(self, V: np.ndarray) -> np.ndarray:
        c = self._corners(V)
        g = np.zeros(self.n_segments)
        for k in range(4):
            a, b = c[k], c[(k + 1) % 4]
            g -= a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
        return g

    def gamma(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """gamma = -(dG/dt) v (n,) [m^2/s^2], so that s'' = G q'' - gamma.

        The areas are quadratic in the positions, so gamma does not depend on q; q is taken
        for the interface's sake.
        """
        return self._gamma_blocks(self._velocity_blocks(v))

    # ------------------------------------------------------------------ dynamics

    def _solve(self, P: np.ndarray, V: np.ndarray, F: np.ndarray):
        """Pressures p (n,) [Pa] and accelerations (4n,) [m/s^2] for pair-block state and forces."""
        lo, hi = self._jacobian_blocks(P)
        minv = self._inv_mass_blocks
        # G M^-1 G^T: tridiagonal, symmetric positive definite.
        ab = np.empty((2, self.n_segments))
        ab[0] = np.sum(lo * lo * minv[:-1], axis=1) + np.sum(hi * hi * minv[1:], axis=1)
        ab[1, :-1] = np.sum(hi[:-1] * lo[1:] * minv[1:-1], axis=1)
        ab[1, -1] = 0.0
        acc_f = F * minv  # M^-1 f (base rows zero)
        g_minv_f = np.sum(lo * acc_f[:-1], axis=1) + np.sum(hi * acc_f[1:], axis=1)
        g_v = np.sum(lo * V[:-1], axis=1) + np.sum(hi * V[1:], axis=1)
        rhs = (
            self._gamma_blocks(V)
            - self.velocity_gain * g_v
            - self.position_gain * (self._areas_blocks(P) - self.target_area)
            - g_minv_f
        )
        p = solveh_banded(ab, rhs, lower=True, check_finite=False)
        gtp = np.zeros_like(F)
        gtp[:-1] += lo * p[:, None]
        gtp[1:] += hi * p[:, None]
        acc = (acc_f + gtp * minv)[1:].ravel()
        return p, acc

    def pressure(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Consistent pressures p (n,) [Pa] (Lagrange multipliers of the area constraints, Y05 Eq. 4).

        Solves ``(G M^-1 G^T) p = gamma - k_v G v - k_p (s - s_c) - G M^-1 f``.
        """
        P, V = self.blocks(q), self._velocity_blocks(v)
        return self._solve(P, V, self._force_blocks(P, V, np.asarray(a, dtype=float)))[0]

    def acceleration(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Accelerations q'' = M^-1 (f + G^T p) (4n,) [m/s^2] with the consistent pressures."""
        P, V = self.blocks(q), self._velocity_blocks(v)
        return self._solve(P, V, self._force_blocks(P, V, np.asarray(a, dtype=float)))[1]

    def activation(self, t: float) -> np.ndarray:
        """Segment activations (n,) [-] of the arm's travelling wave at time t [s]."""
        return wave_activation(t, self.n_segments, self.wave)

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        """Right-hand side x' = (v, q'') (8n,) of the eliminated ODE for ``scipy.integrate.solve_ivp``.

        t [s]; x = (q [m], v [m/s]). The activation is the arm's travelling wave. Each call
        increments :attr:`n_rhs`.
        """
        self.n_rhs += 1
        nq = self.n_q
        q, v = x[:nq], x[nq:]
        P, V = self.blocks(q), self._velocity_blocks(v)
        F = self._force_blocks(P, V, self.activation(t))
        out = np.empty(2 * nq)
        out[:nq] = v
        out[nq:] = self._solve(P, V, F)[1]
        return out
