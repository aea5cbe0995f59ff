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

Why one module of about 680 lines (the package keeps modules under about 400): the oracle is one
class, :class:`NumpyArm`, whose methods share the constants it precomputes (geometry, muscle law,
drag, added mass, perturbation). It is kept whole so that it reads top to bottom as one
self-contained implementation of ``docs/model.md``, checked against the specification without
following imports into the model it checks; split by force law, it would need mixins or functions
that pass that state around.

Example::

    from scipy.integrate import solve_ivp
    arm = NumpyArm()  # the paper's arm and standard travelling wave
    sol = solve_ivp(arm.rhs, (0.0, 0.2), arm.initial_state(), method="BDF", rtol=1e-8, atol=1e-10)
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import LinAlgError
from scipy.linalg.lapack import dptsv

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
    the bell-shaped one (u is clamped to [0, 1]: the front rests at the base before t = 0
    and at the tip after ac_t). ``e_i`` falls linearly from 1 to 0 over ``termination_length``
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
        u = np.clip(t / ac_t, 0.0, 1.0)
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


# Constraint Jacobian from the diagonals of a compartment. With D = (d1, d2), d1 = ventral
# j+1 - dorsal j and d2 = dorsal j+1 - ventral j, the shoelace area is s = (d1 x d2) / 2 and
# its gradient by the 8 coordinates of pairs j and j+1 (each (x_v, y_v, x_d, y_d)) is D @ _K.
_K = np.zeros((4, 8))
_K[1, 0], _K[0, 1], _K[3, 2], _K[2, 3] = 0.5, -0.5, -0.5, 0.5  # pair j: ventral j, dorsal j
_K[3, 4], _K[2, 5], _K[1, 6], _K[0, 7] = 0.5, -0.5, -0.5, 0.5  # pair j+1: ventral j+1, dorsal j+1
_SWAP = np.array([2, 3, 0, 1])  # (x_v, y_v, x_d, y_d) -> (x_d, y_d, x_v, y_v)


class NumpyArm:
    """The arm of ``docs/model.md`` in NumPy: forces, areas, Jacobian, pressures, accelerations.

    Parameters
    ----------
    params : the arm; default the paper's (:class:`ArmParameters`).
    wave : the travelling wave used by :meth:`rhs`; default the standard reach
        (:class:`WaveParameters`: ac_a = 0.625, ac_t = 1 s, constant-velocity front).

    Attributes (NumPy arrays, read-only by convention)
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
        self.n_muscles = 3 * n + 1

        points = initial_points(geo, params.initial_shape)  # (2n+2, 2), ventral/dorsal interleaved
        self.base_points = points[:2].copy()
        self._base_block = points[:2].ravel()  # (x_v, y_v, x_d, y_d) of pair 0
        self.q0 = points[2:].ravel().copy()

        # Inertia and weight in pair blocks (n+1, 4). The base rows of the inverse mass are zero,
        # so the clamped pair takes no part in M^-1 products.
        point_mass = np.asarray(geo.point_mass)
        self.mass = np.repeat(point_mass[2:], 2)
        minv = np.repeat(1.0 / point_mass, 2).reshape(n + 1, 4)
        minv[0] = 0.0
        self._minv = minv
        self._minv8 = np.concatenate([minv[:-1], minv[1:]], axis=1)  # (n, 8): pairs j, j+1
        self._weight = np.asarray(geo.point_weight).reshape(n + 1, 2)  # [N] along -y: ventral, dorsal

        # Muscles: dorsal longitudinal (n), ventral longitudinal (n), transverse (n+1), as
        # (start point, end point) in the point numbering (2i ventral, 2i+1 dorsal).
        j = np.arange(n)
        i = np.arange(n + 1)
        self._m_start = np.concatenate([2 * j + 1, 2 * j, 2 * i])
        self._m_end = np.concatenate([2 * j + 3, 2 * j + 2, 2 * i + 1])
        mp = params.muscle
        r_lt = math.sqrt(mp.longitudinal_to_transverse)
        r_dv = math.sqrt(mp.dorsal_to_ventral)
        a_long = np.asarray(geo.longitudinal_area)
        self.muscle_area = np.concatenate(
            [a_long * r_lt * r_dv, a_long * r_lt / r_dv, np.asarray(geo.transverse_area) / r_lt]
        )
        if params.geometry.rest_shape == "initial":  # relaxed where the posture puts them
            self.relaxed_length = np.hypot(*(points[self._m_end] - points[self._m_start]).T)
        else:  # the straight arm's slanted longitudinal edges and relaxed widths
            edge = np.asarray(geo.longitudinal_length)
            self.relaxed_length = np.concatenate([edge, edge, np.asarray(geo.width)])
        self.optimal_length = self.relaxed_length / mp.relaxed_length_ratio
        self._setup_muscle_law()
        # Shear viscosity: alpha_s A_long / l_diagonal per diagonal (both diagonals of a compartment alike).
        self._shear = mp.shear_viscosity * a_long / np.asarray(geo.diagonal_length)

        # Drag: d_per = k_per r l |u_n| u_n n, d_tan = k_tan r l |u_t| u_t t per compartment.
        dp = params.drag
        env = params.environment
        self._drag_model = dp.model
        self._drag_sharing = dp.sharing
        self._drag_radius = dp.radius
        self._nu = env.kinematic_viscosity
        self._floor2 = dp.reynolds_velocity_floor**2
        share = 1.0 if dp.sharing == "compartment" else 0.25
        self._k_per = -0.5 * env.water_density * 2.0 * share  # times c_per [kg/m^3]
        self._k_tan = -0.5 * env.water_density * 2.0 * math.pi * share  # times c_tan [kg/m^3]
        self._c_per, self._c_tan = dp.c_per, dp.c_tan

        # Constraint.
        self.velocity_gain = params.constraint.velocity_gain
        self.position_gain = params.constraint.position_gain
        self.target_area = self.areas(self.q0)
        self._setup_perturbation()
        self._setup_added_mass()
        self.n_rhs = 0

    def _setup_perturbation(self) -> None:
        """Which pairs the external perturbation acts on (docs/model.md, 'External perturbation').

        Pair i (0 = the clamped base) sits at the fraction i/n of the arm. A pulse acts on the free
        pairs with i/n in the region, a current on all pairs in it (the base included).
        """
        pert = self.params.perturbation
        self._pert = pert
        n = self.n_segments
        if pert.kind == "none":
            self._pert_pairs = np.zeros(0, dtype=int)
            return
        hi = pert.region_end
        lo = pert.region_start if pert.region_start is not None else (0.0 if pert.kind == "current" else 0.5)
        i = np.arange(n + 1)
        inside = (i >= lo * n - 1e-9) & (i <= hi * n + 1e-9)
        if pert.kind == "pulse":
            inside[0] = False
        if not inside[1:].any():
            raise ValueError(f"perturbation region ({lo}, {hi}) holds no free mass pair of a {n}-segment arm")
        self._pert_pairs = np.flatnonzero(inside)

    def _setup_muscle_law(self) -> None:
        """Per-muscle coefficients of the tension law (docs/model.md, 'Muscles')."""
        mp = self.params.muscle
        A, lr, l0 = self.muscle_area, self.relaxed_length, self.optimal_length
        self._muscle_model = mp.model
        if mp.model == "nonlinear":
            nl = mp.nonlinear
            half_width = 1.0 - nl.active_zero_length  # F_a is zero at 1 -/+ half_width [l0]
            scale = nl.passive_unit_length - nl.passive_slack_length  # [l0]
            self._fmax = A * nl.max_stress  # A sigma_max [N]
            self._za, self._zb = 1.0 / (l0 * half_width), 1.0 / half_width  # z = (l/l0 - 1)/half_width
            self._pa, self._pb = 1.0 / (l0 * scale), nl.passive_slack_length / scale  # (l/l0 - slack)/scale
            self._fp_exponent = nl.passive_exponent
            self._nl = nl  # the curve choices and their shape constants
            self._inv_vmax = 1.0 / (nl.max_shortening_velocity * l0)  # [s/m]
            self._fv_smoothing = nl.force_velocity_smoothing  # [vmax]
            self._damping = nl.passive_damping * A / lr  # alpha0 A / l_r [N s/m]
        else:
            li = mp.linear
            l_ref = lr if li.stiffness_length == "relaxed" else l0
            self._k0 = li.passive_stiffness * A / l_ref  # [N/m]
            self._kmax = li.active_stiffness * A / l_ref  # [N/m]
            self._l_rest = li.rest_length_ratio * l0  # [m]
            self._damping = li.damping * A / l_ref  # [N s/m]

    # ------------------------------------------------------------------ conversions

    def blocks(self, q: np.ndarray) -> np.ndarray:
        """Pair blocks (n+1, 4) [m] of the free positions q (4n,), the clamped base prepended."""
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
        """All point positions (2n+2, 2) [m], base included; point 2i ventral, 2i+1 dorsal."""
        return self.blocks(q).reshape(-1, 2)

    def initial_state(self) -> np.ndarray:
        """The pre-reach posture at rest, x = (q0, 0) (8n,) [m, m/s]."""
        return np.concatenate([self.q0, np.zeros(self.n_q)])

    def activation(self, t: float) -> np.ndarray:
        """Segment activations (n,) [-] of the arm's travelling wave at time t [s]."""
        return wave_activation(t, self.n_segments, self.wave)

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

    def _muscle_kinematics(self, P: np.ndarray, V: np.ndarray):
        """Vector from start to end of each muscle (3n+1, 2) [m], its length [m] and dl/dt [m/s]."""
        X, W = P.reshape(-1, 2), V.reshape(-1, 2)
        d = X[self._m_end] - X[self._m_start]
        dv = W[self._m_end] - W[self._m_start]
        length = np.hypot(d[:, 0], d[:, 1])
        rate = np.einsum("ij,ij->i", d, dv) / length
        return d, length, rate

    def tension(self, length: np.ndarray, rate: np.ndarray, act: np.ndarray) -> np.ndarray:
        """Muscle tensions (3n+1,) [N], positive when pulling.

        ``length`` [m], ``rate`` = dl/dt [m/s] and ``act`` [-], one per muscle. Nonlinear
        (Y05 Eq. 10 and the closed forms of docs/model.md):
        ``A sigma_max [a F_a(l/l0) F_v(v/vmax) + F_p(l/l0)] + alpha0 A / l_r dl/dt``.
        Linear (Y05 Eq. 11): ``(k0 + kmax a)(l - l_rest) + alpha dl/dt``.
        """
        if self._muscle_model == "linear":
            return (self._k0 + self._kmax * act) * (length - self._l_rest) + self._damping * rate
        z = length * self._za - self._zb
        fa = self._active_curve(z, length)
        fp = self._passive_curve(np.maximum(0.0, length * self._pa - self._pb))
        vs = rate * self._inv_vmax - _FV_MIN_VELOCITY  # v/vmax + 1
        eps = self._fv_smoothing
        if eps > 0.0:
            fv = _softplus(vs, eps) - _softplus(vs - _FV_MAX, eps)
        else:
            fv = np.clip(vs, 0.0, _FV_MAX)
        return self._fmax * (act * fa * fv + fp) + self._damping * rate

    def _active_curve(self, z: np.ndarray, length: np.ndarray) -> np.ndarray:
        """F_a [-] of the chosen shape at z = (l/l0 - 1) / (1 - active_zero_length) (docs/model.md)."""
        nl = self._nl
        inside = np.maximum(0.0, 1.0 - z * z)
        if nl.active_curve == "quartic":
            return inside**2
        if nl.active_curve == "parabola":
            return inside
        # gaussian: exp(-(l/l0 - 1)^2 / b^2), lowered by its value at the ends and rescaled to peak 1
        b = nl.active_gaussian_width
        half = 1.0 - nl.active_zero_length
        strain = z * half  # l/l0 - 1
        end = np.exp(-((half / b) ** 2))
        return np.maximum(0.0, np.exp(-((strain / b) ** 2)) - end) / (1.0 - end)

    def _passive_curve(self, u: np.ndarray) -> np.ndarray:
        """F_p [-] of the chosen shape at u = (l/l0 - slack)_+ / (unit - slack) (docs/model.md)."""
        nl = self._nl
        if nl.passive_curve == "cubic":
            shape = u**self._fp_exponent
        elif nl.passive_curve == "exponential":
            k = nl.passive_exponential_shape
            shape = (np.expm1(k * u) - k * u) / (np.expm1(k) - k)
        else:  # toe_linear: quadratic toe up to u_t, then the tangent line (C1)
            ut = nl.passive_toe_fraction
            line_at_one = 1.0 - 0.5 * ut
            shape = np.where(u < ut, u * u / (2.0 * ut), u - 0.5 * ut) / line_at_one
        return nl.passive_scale * shape

    def muscles(self, q: np.ndarray, v: np.ndarray, a: np.ndarray):
        """Length [m], dl/dt [m/s], tension [N] and activation [-] of each muscle, (3n+1,) each."""
        _, length, rate = self._muscle_kinematics(self.blocks(q), self._velocity_blocks(v))
        act = self.muscle_activation(a)
        return length, rate, self.tension(length, rate, act), act

    def _add_muscle_force(self, d: np.ndarray, length: np.ndarray, rate: np.ndarray, a, F: np.ndarray) -> None:
        """Add the muscle forces to the pair blocks F (n+1, 4) [N]."""
        n = self.n_segments
        te = (self.tension(length, rate, self.muscle_activation(a)) / length)[:, None] * d
        dors, vent, trans = te[:n], te[n : 2 * n], te[2 * n :]  # force on each start point
        F[:-1, 2:4] += dors
        F[1:, 2:4] -= dors
        F[:-1, 0:2] += vent
        F[1:, 0:2] -= vent
        F[:, 0:2] += trans
        F[:, 2:4] -= trans

    def _add_shear_force(self, P: np.ndarray, V: np.ndarray, F: np.ndarray) -> None:
        """Add the shear viscosity's forces to the pair blocks F (n+1, 4) [N].

        Along each diagonal d (d1 = ventral j+1 - dorsal j, d2 = dorsal j+1 - ventral j), a
        dashpot of tension c dl/dt pulls its ends together.
        """
        if not np.any(self._shear):
            return
        D, W = self._diagonals(P), self._diagonals(V)
        for cols in (slice(0, 2), slice(2, 4)):
            d, w = D[:, cols], W[:, cols]
            length = np.hypot(d[:, 0], d[:, 1])
            rate = np.einsum("ij,ij->i", d, w) / length
            pull = (self._shear * rate / length)[:, None] * d  # on the start point, towards the end
            other = slice(2, 4) if cols.start == 0 else slice(0, 2)
            F[:-1, other] += pull  # start: dorsal j for d1, ventral j for d2
            F[1:, cols] -= pull  # end: ventral j+1 for d1, dorsal j+1 for d2

    # ------------------------------------------------------------------ gravity and drag

    def _add_gravity(self, F: np.ndarray) -> None:
        """Add the weights in water, (rho_arm - rho_water) V g shared like the mass, along -y [N]."""
        F[:, 1] -= self._weight[:, 0]
        F[:, 3] -= self._weight[:, 1]

    def _drag(self, u: np.ndarray, t: np.ndarray, r: np.ndarray, length: np.ndarray) -> np.ndarray:
        """Drag (..., n, 2) [N] of a cylinder piece (radius r, length l [m], unit axis t) at velocity u [m/s].

        Y05 Eqs. 6-7: ``-1/2 rho c_per (2 r l) |u_n| u_n n - 1/2 rho c_tan (2 pi r l) |u_t| u_t t``
        (times the share of the compartment), n = t rotated by +90 degrees.
        """
        un = t[:, 0] * u[..., 1] - t[:, 1] * u[..., 0]
        ut = t[:, 0] * u[..., 0] + t[:, 1] * u[..., 1]
        if self._drag_model == "reynolds":
            re_n = (2.0 / self._nu) * r * np.sqrt(un * un + self._floor2)
            re_t = (1.0 / self._nu) * length * np.sqrt(ut * ut + self._floor2)
            c_per = 1.0 + 10.0 * re_n ** (-2.0 / 3.0)
            c_tan = 0.64 / np.sqrt(re_t)
        else:
            c_per, c_tan = self._c_per, self._c_tan
        rl = r * length
        mag_n = (self._k_per * c_per) * rl * np.abs(un) * un
        mag_t = (self._k_tan * c_tan) * rl * np.abs(ut) * ut
        out = np.empty(u.shape)
        out[..., 0] = mag_t * t[:, 0] - mag_n * t[:, 1]
        out[..., 1] = mag_t * t[:, 1] + mag_n * t[:, 0]
        return out

    def _add_drag(self, d: np.ndarray, length: np.ndarray, V: np.ndarray, F: np.ndarray, sign: float = 1.0) -> None:
        """Add ``sign`` times the water drag to the pair blocks F (n+1, 4) [N], from the muscle vectors d
        and lengths and the pair-block velocities V [m/s] (relative to the water)."""
        if self._drag_model == "off":
            return
        n = self.n_segments
        axis = 0.5 * (d[:n] + d[n : 2 * n])  # midpoint of pair j+1 minus midpoint of pair j
        l_axis = np.hypot(axis[:, 0], axis[:, 1])
        t = axis / l_axis[:, None]
        # current widths at the pairs (transverse muscle lengths), or the relaxed ones
        width = length[2 * n :] if self._drag_radius == "current" else np.asarray(self.geometry.width)
        r = 0.25 * (width[:-1] + width[1:])  # half the mean width
        if self._drag_sharing == "compartment":
            vsum = V[:, 0:2] + V[:, 2:4]
            u = 0.25 * (vsum[:-1] + vsum[1:])  # mean velocity of the 4 corners
            quarter = (0.25 * sign) * self._drag(u, t, r, l_axis)
            both = np.concatenate([quarter, quarter], axis=1)
            F[:-1] += both
            F[1:] += both
        else:  # corner: ventral j, dorsal j, ventral j+1, dorsal j+1 at their own velocities
            u = np.stack([V[:-1, 0:2], V[:-1, 2:4], V[1:, 0:2], V[1:, 2:4]])
            D = sign * self._drag(u, t, r, l_axis)
            F[:-1] += np.concatenate([D[0], D[1]], axis=1)
            F[1:] += np.concatenate([D[2], D[3]], axis=1)

    def _force_blocks(self, P: np.ndarray, V: np.ndarray, a) -> np.ndarray:
        F = np.zeros((self.n_segments + 1, 4))
        d, length, rate = self._muscle_kinematics(P, V)
        self._add_muscle_force(d, length, rate, a, F)
        self._add_shear_force(P, V, F)
        self._add_gravity(F)
        self._add_drag(d, length, V, F)
        self._add_added_mass_force(P, V, F)
        return F

    # ------------------------------------------------------------------ added mass

    def _setup_added_mass(self) -> None:
        """Lateral added mass per point of each pair (n+1,) [kg]: a quarter of rho_w pi r^2 l of each
        neighbouring compartment, r half its relaxed mean width (docs/model.md, 'Added mass')."""
        geo, env = self.geometry, self.params.environment
        on = self.params.drag.added_mass == "lateral"
        w = np.asarray(geo.width)
        per_compartment = env.water_density * math.pi * (0.25 * (w[:-1] + w[1:])) ** 2 * np.asarray(geo.segment_length)
        self._ma = np.zeros(self.n_segments + 1)
        if on:
            self._ma[:-1] += 0.25 * per_compartment
            self._ma[1:] += 0.25 * per_compartment
        self._has_added_mass = on

    @staticmethod
    def _across(P: np.ndarray):
        """Unit vector from ventral to dorsal mass of each pair (n+1, 2) and that distance (n+1,) [m]."""
        d = P[:, 2:4] - P[:, 0:2]
        size = np.hypot(d[:, 0], d[:, 1])
        return d / size[:, None], size

    def _inverse_mass(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        """(M + M_a)^-1 X for pair blocks X (n+1, 4); the clamped base row comes out zero."""
        y = X * self._minv
        if not self._has_added_mass:
            return y
        nrm, _ = self._across(P)
        m = 1.0 / self._minv[1:, 0]
        c = np.zeros(self.n_segments + 1)
        c[1:] = self._ma[1:] / (m * (m + self._ma[1:]))  # Sherman-Morrison for m I + m_a n n^T
        for cols in (slice(0, 2), slice(2, 4)):
            along = np.einsum("ij,ij->i", X[:, cols], nrm)
            y[:, cols] -= (c * along)[:, None] * nrm
        return y

    def _add_added_mass_force(self, P: np.ndarray, V: np.ndarray, F: np.ndarray) -> None:
        """dT_a/dq - (dM_a/dt) v on the pair blocks F [N], T_a = 1/2 sum m_a (n . v)^2 (Lagrange's equations)."""
        if not self._has_added_mass:
            return
        nrm, size = self._across(P)
        ma = self._ma[:, None]
        rate = V[:, 2:4] - V[:, 0:2]
        n_dot = (rate - np.einsum("ij,ij->i", rate, nrm)[:, None] * nrm) / size[:, None]
        grad = np.zeros_like(nrm)  # dT_a / d(dorsal - ventral)
        for cols in (slice(0, 2), slice(2, 4)):
            vk = V[:, cols]
            w = np.einsum("ij,ij->i", vk, nrm)[:, None]
            grad += ma * w * (vk - w * nrm) / size[:, None]
            F[:, cols] -= ma * (n_dot * w + nrm * np.einsum("ij,ij->i", n_dot, vk)[:, None])
        F[:, 2:4] += grad
        F[:, 0:2] -= grad

    def forces(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Applied force f = f_muscle + f_gravity + f_drag + f_shear on the free coordinates (4n,) [N].

        q [m] and v [m/s] (4n,); a (n,) segment activations [-].
        """
        return self._force_blocks(self.blocks(q), self._velocity_blocks(v), np.asarray(a, dtype=float))[1:].ravel()

    def force_components(self, q: np.ndarray, v: np.ndarray, a: np.ndarray):
        """Muscle, gravity, drag and shear-viscosity forces on the free coordinates, (4n,) each [N]."""
        P, V = self.blocks(q), self._velocity_blocks(v)
        fm, fg, fd, fs = (np.zeros((self.n_segments + 1, 4)) for _ in range(4))
        d, length, rate = self._muscle_kinematics(P, V)
        self._add_muscle_force(d, length, rate, np.asarray(a, dtype=float), fm)
        self._add_gravity(fg)
        self._add_drag(d, length, V, fd)
        self._add_shear_force(P, V, fs)
        return fm[1:].ravel(), fg[1:].ravel(), fd[1:].ravel(), fs[1:].ravel()

    # ------------------------------------------------------------------ constraints

    @staticmethod
    def _diagonals(P: np.ndarray) -> np.ndarray:
        """(d1, d2) per compartment (n, 4): ventral j+1 - dorsal j, dorsal j+1 - ventral j."""
        return P[1:] - P[:-1, _SWAP]

    @staticmethod
    def _cross(D: np.ndarray) -> np.ndarray:
        return D[:, 0] * D[:, 3] - D[:, 1] * D[:, 2]

    def areas(self, q: np.ndarray) -> np.ndarray:
        """Compartment areas s(q) (n,) [m^2].

        The shoelace sum over (ventral j, ventral j+1, dorsal j+1, dorsal j), computed as half
        the cross product of the diagonals; positive for the reference arm.
        """
        return 0.5 * self._cross(self._diagonals(self.blocks(q)))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Dense constraint Jacobian G = ds/dq (n, 4n) [m]."""
        n = self.n_segments
        G8 = self._diagonals(self.blocks(q)) @ _K
        G = np.zeros((n, 4 * n + 4))
        rows = np.arange(n)[:, None]
        G[rows, 4 * rows + np.arange(8)] = G8
        return G[:, 4:]

    def gamma(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """gamma = -(dG/dt) v (n,) [m^2/s^2], so that s'' = G q'' - gamma.

        The areas are quadratic forms of the positions, so gamma = -2 s(v) does not depend
        on q; q is taken for the interface's sake.
        """
        return -self._cross(self._diagonals(self._velocity_blocks(v)))

    # ------------------------------------------------------------------ dynamics

    def _solve(self, P: np.ndarray, V: np.ndarray, F: np.ndarray):
        """Pressures p (n,) [Pa] and accelerations (4n,) [m/s^2] for pair-block state and forces."""
        D = self._diagonals(P)
        G8 = D @ _K  # row j of G on the coordinates of pairs j and j+1
        y = self._inverse_mass(F, P)  # M^-1 f, base rows zero
        # G M^-1 G^T is tridiagonal, symmetric positive definite (M^-1 acts within each pair).
        if self._has_added_mass:
            left, right = np.zeros_like(F), np.zeros_like(F)
            left[:-1], right[1:] = G8[:, :4], G8[:, 4:]
            left, right = self._inverse_mass(left, P)[:-1], self._inverse_mass(right, P)[1:]
            diag = np.einsum("ij,ij->i", G8[:, :4], left) + np.einsum("ij,ij->i", G8[:, 4:], right)
            off = np.einsum("ij,ij->i", G8[:-1, 4:], left[1:])
        else:
            diag = np.einsum("ij,ij->i", G8 * G8, self._minv8)
            off = np.einsum("ij,ij->i", G8[:-1, 4:] * G8[1:, :4], self._minv[1:-1])
        w = self.velocity_gain * V + y  # k_v G v + G M^-1 f = G (k_v v + M^-1 f)
        gw = np.einsum("ij,ij->i", G8, np.concatenate([w[:-1], w[1:]], axis=1))
        gamma = -self._cross(self._diagonals(V))
        area = 0.5 * self._cross(D)
        b = gamma - self.position_gain * (area - self.target_area) - gw
        _, _, p, info = dptsv(diag, off, b)
        if info != 0:
            raise LinAlgError(f"G M^-1 G^T is not positive definite (LAPACK dptsv info = {info})")
        gp = G8 * p[:, None]
        gtp = np.zeros_like(F)
        gtp[:-1] = gp[:, :4]
        gtp[1:] += gp[:, 4:]
        return p, (y + self._inverse_mass(gtp, P))[1:].ravel()

    def pressure(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Consistent pressures p (n,) [Pa], the Lagrange multipliers of the area constraints.

        Solves ``(G M^-1 G^T) p = gamma - k_v G v - k_p (s - s_c) - G M^-1 f`` (Y05 Eq. 4 with
        Baumgarte stabilisation). q [m], v [m/s] (4n,); a (n,) segment activations [-].
        """
        P, V = self.blocks(q), self._velocity_blocks(v)
        return self._solve(P, V, self._force_blocks(P, V, np.asarray(a, dtype=float)))[0]

    def acceleration(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Accelerations q'' = M^-1 (f + G^T p) (4n,) [m/s^2] with the consistent pressures."""
        P, V = self.blocks(q), self._velocity_blocks(v)
        return self._solve(P, V, self._force_blocks(P, V, np.asarray(a, dtype=float)))[1]

    # ------------------------------------------------------------------ external perturbation

    def perturbation_window(self, t) -> np.ndarray:
        """Window of the perturbation at time(s) t [s] [-]: 0 outside [start, start + duration], 1 in
        its middle, the quintic 10 x^3 - 15 x^4 + 6 x^5 over each ramp of length ``ramp``."""
        pert = self._pert
        t = np.asarray(t, dtype=float)
        end = pert.start + pert.duration
        if pert.ramp == 0.0:
            return np.where((t >= pert.start) & (t < end), 1.0, 0.0)

        def rise(x):
            x = np.clip(x, 0.0, 1.0)
            return ((6.0 * x - 15.0) * x + 10.0) * x**3

        return rise((t - pert.start) / pert.ramp) * rise((end - t) / pert.ramp)

    def _external_blocks(self, t: float, P: np.ndarray, V: np.ndarray) -> np.ndarray:
        """External force in pair blocks (n+1, 4) [N] at time t [s] (base row included)."""
        F = np.zeros((self.n_segments + 1, 4))
        pert = self._pert
        if pert.kind == "none":
            return F
        w = float(self.perturbation_window(t))
        rows = self._pert_pairs
        if pert.kind == "pulse":
            per_mass = w * np.array([pert.force_x, pert.force_y]) / (2 * len(rows))
            F[rows, 0:2] += per_mass
            F[rows, 2:4] += per_mass
            return F
        # current: drag at the velocity relative to the water minus the drag at the own velocity
        d, length, _ = self._muscle_kinematics(P, V)
        Vrel = V.copy()
        current = w * np.array([pert.velocity_x, pert.velocity_y])
        Vrel[rows, 0:2] -= current
        Vrel[rows, 2:4] -= current
        self._add_drag(d, length, Vrel, F)
        self._add_drag(d, length, V, F, sign=-1.0)
        return F

    def external_force(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """External perturbation force on the free coordinates (4n,) [N] at time t [s], q [m], v [m/s]."""
        return self._external_blocks(t, self.blocks(q), self._velocity_blocks(v))[1:].ravel()

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        """Right-hand side x' = (v, q'') (8n,) of the eliminated ODE, for ``scipy.integrate.solve_ivp``.

        t [s]; x = (q [m], v [m/s]). The activation is the arm's travelling wave
        (:attr:`wave`); the force includes the external perturbation (:meth:`external_force`). Each
        call increments :attr:`n_rhs`.
        """
        self.n_rhs += 1
        nq = self.n_q
        P, V = self.blocks(x[:nq]), self._velocity_blocks(x[nq:])
        F = self._force_blocks(P, V, self.activation(t)) + self._external_blocks(t, P, V)
        out = np.empty(2 * nq)
        out[:nq] = x[nq:]
        out[nq:] = self._solve(P, V, F)[1]
        return out
