"""The symbolic arm: forces, constraints and energies as CasADi SX expressions (Y05 Eq. 1).

``build_arm_model(params)`` is the one place where the physics is written. It returns an
:class:`ArmModel` holding the symbols (free positions q, velocities v, segment
activations a) and expressions of them: the applied force f = f_m + f_g + f_w (+ f_s, the optional shear
viscosity, + f_a, the velocity terms of the optional lateral added mass) on every free coordinate,
the compartment areas s(q), their Jacobian G, gamma = -(dG/dt) v, the
muscle lengths and tensions, the energies, and an external perturbation f_ext(t, q, v) (a time
symbol t; zero unless ``params.perturbation`` sets one). Formulations (DAE, ODE), the optimal
control module and the export reuse these expressions; none writes physics again.

The force laws live in their own modules (muscles, drag, constraints, perturbation); this module
is longer than the others (about 440 lines) because it is where they are assembled: the
:class:`ArmModel` container and :func:`build_arm_model`, which fills it, are read together, and
splitting the builder would scatter the one place where every term of f is added.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..geometry import ArmGeometry, build_geometry, initial_points
from ..parameters import ArmParameters
from .constraints import compartment_areas
from .drag import compartment_drag
from .layout import ArmLayout
from .muscles import (
    linear_passive_energy,
    linear_tension,
    nonlinear_tension,
    passive_energy,
)
from .perturbation import external_point_force, perturbation_window, perturbed_pairs, smoothstep

__all__ = [
    "ArmModel",
    "build_arm_model",
    "perturbation_window",
    "perturbed_pairs",
    "relaxed_muscle_lengths",
    "smoothstep",
]


@dataclass(frozen=True)
class ArmModel:
    """Symbolic arm model. Units: m, s, kg, N, Pa, J.

    Attributes are CasADi SX expressions in (q, v, a) unless noted.
    """

    params: ArmParameters
    geometry: ArmGeometry
    layout: ArmLayout
    q: ca.SX
    """Free positions (4n,) [m], ordered as :meth:`ArmLayout.q_names`."""
    v: ca.SX
    """Free velocities (4n,) [m/s]."""
    a: ca.SX
    """Segment activations (n,) [-]."""
    t: ca.SX
    """Time [s] (scalar symbol): :attr:`external_force` depends on it; the formulations use it as theirs."""
    mass: np.ndarray
    """Diagonal of the arm's own mass matrix M for the free coordinates (4n,) [kg] (numeric)."""
    added_mass: np.ndarray
    """Lateral added mass of each free point (2n,) [kg] (numeric; zero unless ``drag.added_mass = 'lateral'``):
    the mass matrix is then M + m_a n n^T per point, n the unit vector along its pair's transverse muscle."""
    added_mass_normal: ca.SX
    """Unit vector (x, y) across the arm at each free point (2n x 2), along its pair's transverse muscle."""
    base_points: np.ndarray
    """Clamped base pair positions (2, 2) [m] (numeric): ventral, dorsal."""
    muscle_relaxed_length: np.ndarray
    """Relaxed length of each muscle (3n+1,) [m] (numeric), in the layout's muscle order."""
    q0: np.ndarray
    """Initial free positions of the pre-reach posture (4n,) [m] (numeric)."""
    target_area: np.ndarray
    """Constant compartment areas s_c = s(q0) (n,) [m^2] (numeric)."""
    force: ca.SX
    """Applied force f_m + f_g + f_w + f_s + f_a on the free coordinates (4n,) [N] (f_a: dT_a/dq - (dM_a/dt) v of
    the lateral added mass, zero without it; its inertia is in :meth:`inverse_mass`)."""
    muscle_force: ca.SX
    gravity_force: ca.SX
    drag_force: ca.SX
    shear_force: ca.SX
    """Force of the shear viscosity f_s (4n,) [N]; zero unless ``params.muscle.shear_viscosity`` > 0."""
    drag_per: ca.SX
    """Perpendicular part of the drag on the free coordinates (4n,) [N]."""
    drag_tan: ca.SX
    """Tangential part of the drag (4n,) [N]."""
    external_force: ca.SX
    """External perturbation f_ext(t, q, v) on the free coordinates (4n,) [N] (``params.perturbation``);
    structurally zero (no nonzeros) for kind 'none'. Not part of :attr:`force`: the formulations add it."""
    areas: ca.SX
    """Compartment areas s(q) (n,) [m^2]."""
    jacobian: ca.SX
    """G = ds/dq (n x 4n) [m]; the pressure forces are f_c = G^T p (Y05 Eq. 3, App. B)."""
    gamma: ca.SX
    """gamma = -(dG/dt) v (n,) [m^2/s^2], so that s'' = G q'' - gamma (App. B)."""
    muscle_length: ca.SX
    muscle_velocity: ca.SX
    muscle_tension: ca.SX
    """Tension of each muscle (3n+1,) [N], positive when pulling."""
    muscle_activation: ca.SX
    """Activation of each muscle (3n+1,) [-]."""
    kinetic_energy: ca.SX
    gravity_energy: ca.SX
    """Potential of weight minus buoyancy, sum of w_k y_k [J]."""
    elastic_energy: ca.SX
    """Energy stored in the passive elastic elements of the muscles [J]."""

    @property
    def n_segments(self) -> int:
        return self.layout.n_segments

    @property
    def n_q(self) -> int:
        return self.layout.n_q

    @property
    def has_added_mass(self) -> bool:
        return bool(np.any(self.added_mass > 0.0))

    def inverse_mass(self, rhs):
        """(M + M_a(q))^-1 rhs [1/kg x rhs] for a column or the columns of a matrix (4n rows), SX.

        Without added mass, rhs / m (the expressions the model had before the option). With it, per free
        point (a 2 x 2 block m I + m_a n n^T): rhs / m - m_a / (m (m + m_a)) n (n . rhs).
        """
        inv_m = ca.DM(1.0 / self.mass)
        if not self.has_added_mass:
            return inv_m * rhs if rhs.size2() == 1 else ca.mtimes(ca.diag(inv_m), rhs)
        cols = rhs.size2()
        npts = self.added_mass.size
        px = ca.DM(ca.Sparsity.triplet(2 * npts, npts, list(range(0, 2 * npts, 2)), list(range(npts))), 1.0)
        py = ca.DM(ca.Sparsity.triplet(2 * npts, npts, list(range(1, 2 * npts, 2)), list(range(npts))), 1.0)
        m = self.mass[0::2]
        c = ca.repmat(ca.DM(self.added_mass / (m * (m + self.added_mass))), 1, cols)
        nx = ca.repmat(self.added_mass_normal[:, 0], 1, cols)
        ny = ca.repmat(self.added_mass_normal[:, 1], 1, cols)
        along = c * (nx * ca.mtimes(px.T, rhs) + ny * ca.mtimes(py.T, rhs))
        plain = inv_m * rhs if cols == 1 else ca.mtimes(ca.diag(inv_m), rhs)
        return plain - ca.mtimes(px, along * nx) - ca.mtimes(py, along * ny)

    def points(self, q) -> tuple:
        """x and y of all points, base included, from free positions q.

        q may be a CasADi column (returns SX columns) or a NumPy array of shape (..., 4n)
        (returns arrays of shape (..., 2n+2)).
        """
        if isinstance(q, np.ndarray):
            lead = q.shape[:-1]
            bx = np.broadcast_to(self.base_points[:, 0], lead + (2,))
            by = np.broadcast_to(self.base_points[:, 1], lead + (2,))
            return np.concatenate([bx, q[..., 0::2]], axis=-1), np.concatenate([by, q[..., 1::2]], axis=-1)
        return (
            ca.vertcat(ca.DM(self.base_points[:, 0]), q[0::2]),
            ca.vertcat(ca.DM(self.base_points[:, 1]), q[1::2]),
        )

    def function(self, name: str) -> ca.Function:
        """A named CasADi Function of the model: forces, drag, shear, areas, constraint_jacobian, gamma,
        muscles, energy or external (inputs and outputs below)."""
        spec = {
            "forces": (["q", "v", "a"], ["f", "f_muscle", "f_gravity", "f_drag", "f_shear"]),
            "drag": (["q", "v"], ["f_drag_per", "f_drag_tan"]),
            "shear": (["q", "v"], ["f_shear"]),
            "areas": (["q"], ["s"]),
            "constraint_jacobian": (["q"], ["G"]),
            "gamma": (["q", "v"], ["gamma"]),
            "muscles": (["q", "v", "a"], ["length", "velocity", "tension", "activation"]),
            "energy": (["q", "v"], ["kinetic", "gravity", "elastic"]),
            "external": (["t", "q", "v"], ["f_ext"]),
        }
        if name not in spec:
            raise ValueError(f"model function {name!r} is unknown: use one of {', '.join(spec)}")
        inputs, outputs = spec[name]
        sym = {"t": self.t, "q": self.q, "v": self.v, "a": self.a}
        expr = {
            "f": self.force,
            "f_muscle": self.muscle_force,
            "f_gravity": self.gravity_force,
            "f_drag": self.drag_force,
            "f_shear": self.shear_force,
            "f_drag_per": self.drag_per,
            "f_drag_tan": self.drag_tan,
            "s": self.areas,
            "G": self.jacobian,
            "gamma": self.gamma,
            "length": self.muscle_length,
            "velocity": self.muscle_velocity,
            "tension": self.muscle_tension,
            "activation": self.muscle_activation,
            "kinetic": self.kinetic_energy,
            "gravity": self.gravity_energy,
            "elastic": self.elastic_energy,
            "f_ext": self.external_force,
        }
        return ca.Function(name, [sym[i] for i in inputs], [expr[o] for o in outputs], inputs, outputs)


def _free(points_x, points_y) -> ca.SX:
    """Interleave per-point x and y components and drop the clamped base pair."""
    return ca.vec(ca.horzcat(points_x, points_y).T)[4:]


def _element_kinematics(ends: np.ndarray, x, y, vx, vy) -> tuple:
    """Vector (dx, dy) from end a to end b of each two-point element, its length [m] and dl/dt [m/s]."""
    ia, ib = ends[:, 0].tolist(), ends[:, 1].tolist()
    dx, dy = x[ib] - x[ia], y[ib] - y[ia]
    length = ca.sqrt(dx * dx + dy * dy)
    velocity = (dx * (vx[ib] - vx[ia]) + dy * (vy[ib] - vy[ia])) / length
    return dx, dy, length, velocity


def _element_forces(ends: np.ndarray, n_points: int, tension, dx, dy, length) -> ca.SX:
    """Forces on the free coordinates of two-point elements pulling their ends together with ``tension`` [N]."""
    incidence = np.zeros((len(ends), n_points))
    incidence[np.arange(len(ends)), ends[:, 0]] = 1.0
    incidence[np.arange(len(ends)), ends[:, 1]] = -1.0
    B = ca.sparsify(ca.DM(incidence))
    return _free(ca.mtimes(B.T, tension * dx / length), ca.mtimes(B.T, tension * dy / length))


def _muscle_scale(params: ArmParameters, layout: ArmLayout) -> np.ndarray:
    """Strength multiplier of each muscle's cross-section from the group ratios (Y05 Fig. 10)."""
    m = params.muscle
    scale = np.ones(layout.n_muscles)
    scale[layout.longitudinal] *= np.sqrt(m.longitudinal_to_transverse)
    scale[layout.transverse] /= np.sqrt(m.longitudinal_to_transverse)
    scale[layout.dorsal] *= np.sqrt(m.dorsal_to_ventral)
    scale[layout.ventral] /= np.sqrt(m.dorsal_to_ventral)
    return scale


def _check_posture(points: np.ndarray, layout: ArmLayout, params: ArmParameters) -> None:
    """Refuse an initial posture that folds a compartment inside out (bend tighter than the arm is wide)."""
    from ..parameters import ParameterError

    # Inside out (non-positive area) is refused; a self-crossing posture of a coarse arm is
    # reported by the trajectory check instead (diagnostics.first_problem).
    folded = np.flatnonzero(compartment_areas(points[:, 0], points[:, 1], layout.compartment_corners) <= 0)
    if folded.size:
        s = params.initial_shape
        raise ParameterError(
            f"initial_shape: curl_angle = {s.curl_angle:g} rad with bend_width = {s.bend_width:g} and "
            f"bend_position = {s.bend_position:g} bends the arm tighter than it is wide and folds compartment "
            f"{int(folded[0])} inside out: use a smaller curl_angle or a larger bend_width"
        )


def relaxed_muscle_lengths(params: ArmParameters, geometry: ArmGeometry, layout: ArmLayout, points0: np.ndarray):
    """Relaxed length l_r of each muscle (3n+1,) [m], in the layout's muscle order (``geometry.rest_shape``).

    'straight' (Y05): the longitudinal muscles' slanted edges and the transverse muscles' widths of
    the straight relaxed arm; 'initial': each muscle's length in the initial posture ``points0``.
    """
    if params.geometry.rest_shape == "initial":
        ends = layout.muscle_endpoints
        return np.linalg.norm(points0[ends[:, 1]] - points0[ends[:, 0]], axis=1)
    return np.concatenate([geometry.longitudinal_length, geometry.longitudinal_length, geometry.width])


def _external_force(params: ArmParameters, layout: ArmLayout, t, drag_on_points, vx, vy, drag_now) -> ca.SX:
    """f_ext(t, q, v) on the free coordinates (4n,) [N] of ``params.perturbation`` (model/perturbation.py)."""
    force = external_point_force(params, layout.n_points, t, drag_on_points, vx, vy, drag_now)
    if force is None:
        return ca.SX(layout.n_q, 1)  # structurally zero: the unperturbed model's expressions stay as they were
    return _free(*force)


def build_arm_model(params: ArmParameters | None = None) -> ArmModel:
    """Build the symbolic arm model for a parameter set (Y05 'The model in detail')."""
    params = params or ArmParameters()
    geometry = build_geometry(params)
    layout = ArmLayout(geometry.n_segments)
    n, nq = layout.n_segments, layout.n_q

    points0 = initial_points(geometry, params.initial_shape)
    _check_posture(points0, layout, params)
    base_points = points0[:2].copy()
    q0 = points0[2:].reshape(-1)

    q = ca.SX.sym("q", nq)
    v = ca.SX.sym("v", nq)
    a = ca.SX.sym("a", n)

    x = ca.vertcat(ca.DM(base_points[:, 0]), q[0::2])  # all points, base pair first
    y = ca.vertcat(ca.DM(base_points[:, 1]), q[1::2])
    vx = ca.vertcat(ca.DM.zeros(2), v[0::2])
    vy = ca.vertcat(ca.DM.zeros(2), v[1::2])

    # --- muscles (Y05 Eqs. 10-11) ---
    ends = layout.muscle_endpoints
    dx, dy, length, velocity = _element_kinematics(ends, x, y, vx, vy)
    relaxed = relaxed_muscle_lengths(params, geometry, layout, points0)
    optimal = relaxed / params.muscle.relaxed_length_ratio
    area = _muscle_scale(params, layout) * np.concatenate(
        [geometry.longitudinal_area, geometry.longitudinal_area, geometry.transverse_area]
    )
    muscle_a = ca.mtimes(ca.DM(layout.activation_map), a)
    if params.muscle.model == "nonlinear":
        p_nl = params.muscle.nonlinear
        tension = nonlinear_tension(length, velocity, muscle_a, ca.DM(area), ca.DM(relaxed), ca.DM(optimal), p_nl)
        elastic = ca.sum1(ca.DM(area * p_nl.max_stress * optimal) * passive_energy(length / ca.DM(optimal), p_nl))
    else:
        p_l = params.muscle.linear
        tension = linear_tension(length, velocity, muscle_a, ca.DM(area), ca.DM(relaxed), ca.DM(optimal), p_l)
        elastic = ca.sum1(linear_passive_energy(length, ca.DM(area), ca.DM(relaxed), ca.DM(optimal), p_l))
    f_muscle = _element_forces(ends, layout.n_points, tension, dx, dy, length)

    # --- shear viscosity (our choice, off by default: MuscleParameters.shear_viscosity) ---
    f_shear = ca.SX(nq, 1)  # structurally zero when off: the paper's model's expressions stay as they were
    alpha_s = params.muscle.shear_viscosity
    if alpha_s > 0.0:
        diag = layout.diagonal_endpoints
        ddx, ddy, d_length, d_velocity = _element_kinematics(diag, x, y, vx, vy)
        coefficient = np.tile(alpha_s * geometry.longitudinal_area / geometry.diagonal_length, 2)
        f_shear = _element_forces(diag, layout.n_points, ca.DM(coefficient) * d_velocity, ddx, ddy, d_length)

    # --- lateral added mass (our choice, off by default: DragParameters.added_mass) ---
    trans = layout.transverse
    normal_pair = ca.horzcat(dx[trans] / length[trans], dy[trans] / length[trans])  # (n+1) x 2, ventral -> dorsal
    normal = ca.vertcat(*[normal_pair[i // 2 + 1, :] for i in range(2 * n)])  # free points: pairs 1..n, 2 each
    m_added = np.zeros(2 * n)
    f_added = ca.SX(nq, 1)
    kinetic_added = ca.SX(0)
    if params.drag.added_mass == "lateral":
        r = 0.25 * (geometry.width[:-1] + geometry.width[1:])  # relaxed radius, as for the drag's 'relaxed'
        comp = params.environment.water_density * np.pi * r**2 * geometry.segment_length
        pair = np.zeros(n + 1)
        pair[:-1] += 0.25 * comp
        pair[1:] += 0.25 * comp
        m_added = np.repeat(pair[1:], 2)
        w = normal[:, 0] * v[0::2] + normal[:, 1] * v[1::2]  # velocity across the arm at each free point
        kinetic_added = 0.5 * ca.sum1(ca.DM(m_added) * w * w)
        momentum = ca.gradient(kinetic_added, v)  # M_a(q) v
        # Lagrange: d/dt(M_a v) - dT_a/dq on the left, so the force gains dT_a/dq - (dM_a/dt) v
        f_added = ca.gradient(kinetic_added, q) - ca.jtimes(momentum, q, v)

    # --- gravity and buoyancy (Y05 Eq. 2), along -y ---
    fx_g = ca.DM.zeros(layout.n_points)
    fy_g = ca.DM(-geometry.point_weight)

    # --- drag (Y05 Eqs. 6-7) ---
    corners = layout.compartment_corners
    cx = 0.5 * (x[0::2] + x[1::2])  # centre-line nodes (midpoints of the mass pairs)
    cy = 0.5 * (y[0::2] + y[1::2])
    ax, ay = cx[1:] - cx[:-1], cy[1:] - cy[:-1]
    axis_len = ca.sqrt(ax * ax + ay * ay)
    tx, ty = ax / axis_len, ay / axis_len
    drag = params.drag
    width = length[layout.transverse] if drag.radius == "current" else ca.DM(geometry.width)
    radius = 0.25 * (width[:-1] + width[1:])  # half the mean width of the compartment's two pairs
    share = np.zeros((layout.n_points, n))
    for k in range(4):
        share[corners[:, k], np.arange(n)] = 0.25
    S = ca.sparsify(ca.DM(share))

    def drag_on_points(ux, uy) -> tuple:
        """Perpendicular and tangential drag (x, y on every point) [N] for point velocities (ux, uy)
        [m/s] relative to the water (the base pair included)."""
        if drag.model == "off":
            zero = ca.SX.zeros(layout.n_points)
            return zero, zero, zero, zero
        if drag.sharing == "compartment":
            mvx = ca.mtimes(S.T, ux)  # mean velocity of the four corners
            mvy = ca.mtimes(S.T, uy)
            d = compartment_drag(mvx, mvy, tx, ty, radius, axis_len, drag, params.environment)
            return ca.mtimes(S, d.per_x), ca.mtimes(S, d.per_y), ca.mtimes(S, d.tan_x), ca.mtimes(S, d.tan_y)
        # each corner: a quarter compartment moving at its own velocity
        px = py = qx = qy = ca.SX.zeros(layout.n_points)
        for k in range(4):
            idx = corners[:, k].tolist()
            d = compartment_drag(ux[idx], uy[idx], tx, ty, radius, axis_len, drag, params.environment)
            pick = np.zeros((layout.n_points, n))
            pick[corners[:, k], np.arange(n)] = 0.25
            P = ca.sparsify(ca.DM(pick))
            px += ca.mtimes(P, d.per_x)
            py += ca.mtimes(P, d.per_y)
            qx += ca.mtimes(P, d.tan_x)
            qy += ca.mtimes(P, d.tan_y)
        return px, py, qx, qy

    per_x, per_y, tan_x, tan_y = drag_on_points(vx, vy)

    f_gravity = _free(ca.SX(fx_g), ca.SX(fy_g))
    f_per = _free(per_x, per_y)
    f_tan = _free(tan_x, tan_y)
    f_drag = f_per + f_tan
    force = f_muscle + f_gravity + f_drag + f_shear + f_added

    # --- external perturbation (our choice, docs/model.md "External perturbation") ---
    t = ca.SX.sym("t")
    f_external = _external_force(params, layout, t, drag_on_points, vx, vy, (per_x, per_y, tan_x, tan_y))

    # --- constant-area constraints (Y05 App. A-B) ---
    areas = compartment_areas(x, y, corners)
    G = ca.jacobian(areas, q)
    # s is a homogeneous quadratic in the coordinates (shoelace), so along q(t) with q'' = 0,
    # s'' = 2 s(v): gamma = -(dG/dt) v = -2 s(v), with the clamped base's velocity zero.
    gamma = -2.0 * compartment_areas(vx, vy, corners)
    area_fn = ca.Function("areas", [q], [areas])
    target = np.asarray(area_fn(q0)).ravel()

    mass = np.asarray(geometry.point_mass[2:]).repeat(2)
    kinetic = 0.5 * ca.sum1(ca.DM(mass) * v * v) + kinetic_added
    gravity_energy = ca.dot(ca.DM(geometry.point_weight), y)

    return ArmModel(
        params=params,
        geometry=geometry,
        layout=layout,
        q=q,
        v=v,
        a=a,
        t=t,
        mass=mass,
        added_mass=m_added,
        added_mass_normal=normal,
        base_points=base_points,
        muscle_relaxed_length=relaxed,
        q0=q0,
        target_area=target,
        force=force,
        muscle_force=f_muscle,
        gravity_force=f_gravity,
        drag_force=f_drag,
        shear_force=f_shear,
        drag_per=f_per,
        drag_tan=f_tan,
        external_force=f_external,
        areas=areas,
        jacobian=G,
        gamma=gamma,
        muscle_length=length,
        muscle_velocity=velocity,
        muscle_tension=tension,
        muscle_activation=muscle_a,
        kinetic_energy=kinetic,
        gravity_energy=gravity_energy,
        elastic_energy=elastic,
    )
