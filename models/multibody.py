"""A small constrained-multibody core for the vertical dynamics of road vehicles (paper section 3).

Scope: small motions about static equilibrium, vertical direction only. Every rigid body has up
to three coordinates, measured at its centre of gravity along its principal axes, so the mass
matrix is diagonal:

* ``bounce`` z [m], positive up;
* ``pitch`` theta [rad], positive when the front rises (nose up);
* ``roll`` phi [rad], positive when the left side rises.

A point of a body at ``x`` [m] ahead of the centre of gravity and ``y`` [m] to its left moves
vertically by ``z + x theta + y phi``; this row of coefficients is the point's Jacobian. For small
motions it is constant, so the linearised forms of eqs 24-28 are exact to first order: a vertical
force F at the point does the generalised work ``F (dz + x dtheta + y dphi)``.

Elements
--------
* :class:`SpringDamper` (and :func:`bushing`): point-to-point spring and damper in parallel,
  ``F = k s + c s'`` along the vertical line through both points (eq 20), s the shortening of the
  element measured from static equilibrium; ``-F`` on the upper point, ``+F`` on the lower one
  (eqs 21-22), and generalised forces from the point Jacobians (eqs 27-28).
* :class:`SemiActiveDamper`: a damper whose coefficient a law of :mod:`models.control` sets from
  the element's own sensors: the velocity and acceleration of its upper point (z2', z2'') and of
  its lower point (z1', z1''), sampled and held as in :mod:`models.quarter_car`.
* :class:`Tyre`: a road-following spring ``kt (q - z)`` on a point, q the road elevation under
  it; the total force (static load plus dynamic part) never pulls, so the dynamic part is clamped
  at minus the static load (lift-off).
* :class:`Joint`: two points that move together vertically (one constraint row each). A joint at
  the centre line transmits a vertical force and leaves pitch free, like an articulation.
* :class:`Load`: a generalised force on one coordinate proportional to an input signal (e.g. the
  pitching moment of longitudinal acceleration).
* :class:`Sensor`: a point whose vertical acceleration is recorded.

Constraints: index-1 form with Baumgarte stabilisation
------------------------------------------------------
The joints make the equations of motion an index-3 DAE (eq 9): ``M q'' + Phi_q^T lambda = F``,
``Phi(q) = G q = 0``. Differentiating the constraint twice (eq 11; Phi_q = G is constant, so the
quadratic velocity term and the time derivatives vanish) gives the index-1 system of eq 12,
with Baumgarte's stabilisation on the constraint row:

    [ M  G^T ] [ q''    ]   [ F                              ]
    [ G  0   ] [ lambda ] = [ -2 w_b G q' - w_b^2 G q        ]

For small motions the matrix is constant: it is LU-factorised once (:meth:`MultibodySystem.compile`)
and the solution operators (the projected inverse mass matrix P, the stabilisation operator R and
the multiplier operators) are formed from that one factorisation; each right-hand-side evaluation
then costs one small matrix-vector product on the coordinates that appear in constraint rows.

Why this and not an elimination of dependent coordinates: (1) the multipliers lambda are the
joint forces, an engineering output we want at every sample, and the index-1 form delivers them
with no extra work; (2) it is the paper's formulation (eqs 11-12); (3) drift is not an issue
here: the constraints are linear and any Runge-Kutta method preserves linear invariants exactly,
so with the index-1 right-hand side (which satisfies G q'' = 0 on the constraint manifold) RK4
keeps ``G q`` and ``G q'`` at round-off level; Baumgarte's term (w_b = 20 rad/s, critically
damped) only keeps that round-off from accumulating. Drift is measured and reported.

Integration: classical RK4 at a fixed step with the conventions of :mod:`models.quarter_car`
(controller sampled and held, accelerations measured at the previous sample, optional first-order
damper lag, road first-order hold inside a step, lift-off clamp, switch counting).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numba
import numpy as np
import scipy.linalg

from models.control import PASSIVE_CODE, damping_law, reads_acceleration

DOFS = ("bounce", "pitch", "roll")
"""Coordinate names of a rigid body, in their fixed order."""

BAUMGARTE_RATE = 20.0
"""Baumgarte stabilisation rate w_b [rad/s] (critically damped constraint error)."""

class ModelError(ValueError):
    """A multibody model that is not well defined (unknown body, duplicate name, ...)."""


def _positive(owner: str, name: str, value, allow_zero: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"{owner}.{name} must be a number, got {value!r}") from None
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ModelError(f"{owner}.{name} must be finite and {bound}, got {value!r}")
    return x


@dataclass(frozen=True)
class RigidBody:
    """A rigid body with bounce and optionally pitch and roll.

    Parameters
    ----------
    name : str
    mass : float
        [kg].
    i_pitch, i_roll : float
        Moments of inertia about the lateral and longitudinal axes through the centre of gravity
        [kg m^2]; needed (> 0) when the coordinate is in ``dofs``.
    dofs : tuple of str
        Subset of :data:`DOFS` in that order, always with ``"bounce"``; a wheel is
        ``("bounce",)``.
    """

    name: str
    mass: float
    i_pitch: float = 0.0
    i_roll: float = 0.0
    dofs: tuple[str, ...] = DOFS

    def __post_init__(self) -> None:
        _positive(f"RigidBody {self.name!r}", "mass", self.mass)
        dofs = tuple(self.dofs)
        if "bounce" not in dofs or any(d not in DOFS for d in dofs) or list(dofs) != [
                d for d in DOFS if d in dofs]:
            raise ModelError(f"RigidBody {self.name!r}: dofs must be a subset of {DOFS} in that "
                             f"order and include 'bounce'; got {self.dofs!r}")
        if "pitch" in dofs:
            _positive(f"RigidBody {self.name!r}", "i_pitch", self.i_pitch)
        if "roll" in dofs:
            _positive(f"RigidBody {self.name!r}", "i_roll", self.i_roll)

    def inertia(self, dof: str) -> float:
        """Mass [kg] or moment of inertia [kg m^2] of coordinate ``dof``."""
        return {"bounce": self.mass, "pitch": self.i_pitch, "roll": self.i_roll}[dof]


@dataclass(frozen=True)
class Point:
    """A point of body ``body``: ``x`` [m] ahead of its centre of gravity, ``y`` [m] to its left."""

    body: str
    x: float = 0.0
    y: float = 0.0


@dataclass(frozen=True)
class SpringDamper:
    """Spring and damper in parallel between two points, eq 20: F = k s + c s'.

    s [m] is the shortening of the element from static equilibrium, ``z_upper - z_lower`` taken
    as the compression sign convention of a suspension (the upper point moving down compresses
    it); the element pushes the points apart by F: ``-F`` on ``upper``, ``+F`` on ``lower``
    (eqs 21-22). ``kind`` is a label ("spring", "damper", "bushing").
    """

    name: str
    upper: Point
    lower: Point
    k: float = 0.0
    c: float = 0.0
    kind: str = "spring"

    def __post_init__(self) -> None:
        _positive(f"SpringDamper {self.name!r}", "k", self.k, allow_zero=True)
        _positive(f"SpringDamper {self.name!r}", "c", self.c, allow_zero=True)


def bushing(name: str, upper: Point, lower: Point, k: float, c: float = 0.0) -> SpringDamper:
    """A rubber bushing: a stiff spring k [N/m] with some damping c [N s/m] (eq 20)."""
    return SpringDamper(name, upper, lower, k, c, kind="bushing")


@dataclass(frozen=True)
class SemiActiveDamper:
    """A damper whose coefficient [N s/m] a control law sets from its own sensors.

    The law (chosen at simulation time, :data:`models.control.STRATEGIES`) reads z2', z2'' of the
    ``upper`` point and z1', z1'' of the ``lower`` point; ``b1``, ``b2`` [rad/s] are the
    crossover frequencies of GH-ADD and SH-ADD (eqs 40, 36). ``c_passive`` is used by the
    passive strategy and by the passive linear analyses (modes, frequency response).
    """

    name: str
    upper: Point
    lower: Point
    c_passive: float
    c_min: float
    c_max: float
    b1: float
    b2: float

    def __post_init__(self) -> None:
        for f in ("c_passive", "c_min", "c_max", "b1", "b2"):
            _positive(f"SemiActiveDamper {self.name!r}", f, getattr(self, f), allow_zero=True)
        if self.c_min > self.c_max:
            raise ModelError(f"SemiActiveDamper {self.name!r}: c_min ({self.c_min!r}) exceeds "
                             f"c_max ({self.c_max!r})")


@dataclass(frozen=True)
class Tyre:
    """A road-following spring ``k (q - z)`` [N] on ``point``.

    ``track`` is the index of the road track under it (0 left, 1 right); ``offset_m`` [m] is
    its distance behind the reference chainage (the vehicle's front), so it sees the road at
    ``chainage - offset_m``.
    """

    name: str
    point: Point
    k: float
    track: int = 0
    offset_m: float = 0.0

    def __post_init__(self) -> None:
        _positive(f"Tyre {self.name!r}", "k", self.k)
        if int(self.track) != self.track or self.track < 0:
            raise ModelError(f"Tyre {self.name!r}: track must be an index >= 0, got {self.track!r}")
        if not math.isfinite(self.offset_m):
            raise ModelError(f"Tyre {self.name!r}: offset_m must be finite, got {self.offset_m!r}")


@dataclass(frozen=True)
class Joint:
    """Points ``a`` and ``b`` (of different bodies) move together vertically: z_a - z_b = 0.

    The multiplier lambda of the row gives the joint force: ``-lambda`` [N] acts upwards on the
    body of ``a`` and ``+lambda`` on the body of ``b``.
    """

    name: str
    a: Point
    b: Point


@dataclass(frozen=True)
class Sensor:
    """A point whose vertical acceleration [m/s^2] is recorded (e.g. a floor accelerometer)."""

    name: str
    point: Point


@dataclass(frozen=True)
class Load:
    """Generalised force ``gain * s(t)`` on coordinate ``dof`` of ``body``, s an input signal.

    ``gain`` is in N (bounce) or N m (pitch, roll) per unit of the signal.
    """

    name: str
    body: str
    dof: str
    gain: float


@dataclass(frozen=True)
class Statics:
    """Static equilibrium of a :class:`MultibodySystem` on a flat road at elevation 0.

    Attributes
    ----------
    q : ndarray
        Coordinates at equilibrium, from the unloaded configuration [m, rad].
    tyre_load : ndarray
        Tyre force per tyre, compression positive [N].
    joint_force : ndarray
        Force on the body of each joint's point ``a`` from the body of ``b``, up positive [N].
    spring_force : ndarray
        Force in each :class:`SpringDamper`, compression positive [N].
    """

    q: np.ndarray
    tyre_load: np.ndarray
    joint_force: np.ndarray
    spring_force: np.ndarray


@dataclass(frozen=True)
class Modal:
    """Complex modes of the linear system (reduced to independent coordinates).

    Attributes
    ----------
    frequency_hz : ndarray
        Undamped natural frequency |lambda| / 2 pi of each mode [Hz], ascending.
    damping_ratio : ndarray
        -Re(lambda) / |lambda| [-].
    damped_frequency_hz : ndarray
        Im(lambda) / 2 pi [Hz].
    shapes : ndarray
        Complex mode shapes in the full coordinates (coordinates x modes), each normalised to
        unit largest component.
    energy : ndarray
        Share of each coordinate in each mode's kinetic energy, m_i |phi_i|^2 normalised to sum 1
        (coordinates x modes).
    """

    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    damped_frequency_hz: np.ndarray
    shapes: np.ndarray
    energy: np.ndarray


@dataclass(frozen=True)
class Compiled:
    """Flat arrays of a system for the compiled integrator (:meth:`MultibodySystem.compile`)."""

    mass: np.ndarray
    n_multi: int
    n_multi_force: int
    n_single_force: int
    pt_idx: np.ndarray
    pt_coef: np.ndarray
    sp_up: np.ndarray
    sp_lo: np.ndarray
    sp_k: np.ndarray
    sp_c: np.ndarray
    dm_up: np.ndarray
    dm_lo: np.ndarray
    dm_k: np.ndarray
    dm_c0: np.ndarray
    dm_cp: np.ndarray
    dm_cmin: np.ndarray
    dm_cmax: np.ndarray
    dm_b1: np.ndarray
    dm_b2: np.ndarray
    ty_pt: np.ndarray
    ty_k: np.ndarray
    ty_w: np.ndarray
    ty_track: np.ndarray
    ty_off: np.ndarray
    g_ptr: np.ndarray
    g_idx: np.ndarray
    g_coef: np.ndarray
    coupled: np.ndarray
    p_c: np.ndarray
    r_c: np.ndarray
    l_c: np.ndarray
    s_inv: np.ndarray
    ld_idx: np.ndarray
    ld_gain: np.ndarray
    sens_pt: np.ndarray
    statics: Statics = field(repr=False)


@dataclass(frozen=True)
class MultibodySystem:
    """Bodies, force elements, tyres, joints, loads and sensors of a vertical-dynamics model.

    Coordinates are the bodies' ``dofs`` in the order of ``bodies``; their names are
    ``"<body>.<dof>"`` (:attr:`coordinate_names`).

    Raises
    ------
    ModelError
        Naming the element, when a name is duplicated, a point refers to an unknown body, a
        joint joins a body to itself, or a load names an unknown coordinate.
    """

    bodies: tuple[RigidBody, ...]
    springs: tuple[SpringDamper, ...] = ()
    dampers: tuple[SemiActiveDamper, ...] = ()
    tyres: tuple[Tyre, ...] = ()
    joints: tuple[Joint, ...] = ()
    sensors: tuple[Sensor, ...] = ()
    loads: tuple[Load, ...] = ()

    def __post_init__(self) -> None:
        names = [b.name for b in self.bodies]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ModelError(f"duplicate body name(s): {', '.join(dup)}")
        for group in ("springs", "dampers", "tyres", "joints", "sensors", "loads"):
            el = [e.name for e in getattr(self, group)]
            if len(set(el)) != len(el):
                dup = sorted({n for n in el if el.count(n) > 1})
                raise ModelError(f"duplicate {group[:-1]} name(s): {', '.join(dup)}")
        bodies = {b.name: b for b in self.bodies}

        def check(owner, p):
            if not isinstance(p, Point):
                raise ModelError(f"{owner}: expected a Point, got {p!r}")
            if p.body not in bodies:
                raise ModelError(f"{owner}: unknown body {p.body!r}; bodies are "
                                 f"{', '.join(bodies)}")
            if not (math.isfinite(p.x) and math.isfinite(p.y)):
                raise ModelError(f"{owner}: point coordinates must be finite, got {p!r}")

        for e in self.springs + self.dampers:
            check(f"{type(e).__name__} {e.name!r} upper", e.upper)
            check(f"{type(e).__name__} {e.name!r} lower", e.lower)
        for t in self.tyres:
            check(f"Tyre {t.name!r}", t.point)
        for s in self.sensors:
            check(f"Sensor {s.name!r}", s.point)
        for j in self.joints:
            check(f"Joint {j.name!r} a", j.a)
            check(f"Joint {j.name!r} b", j.b)
            if j.a.body == j.b.body:
                raise ModelError(f"Joint {j.name!r} joins body {j.a.body!r} to itself")
        for ld in self.loads:
            if ld.body not in bodies or ld.dof not in bodies[ld.body].dofs:
                raise ModelError(f"Load {ld.name!r}: no coordinate {ld.body}.{ld.dof}; "
                                 f"coordinates are {', '.join(self.coordinate_names)}")

    # --- coordinates and Jacobians ---------------------------------------------------------

    @cached_property
    def coordinate_names(self) -> tuple[str, ...]:
        """Names ``"<body>.<dof>"`` of the coordinates, in order."""
        return tuple(f"{b.name}.{d}" for b in self.bodies for d in b.dofs)

    @cached_property
    def _index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.coordinate_names)}

    @property
    def n_coordinates(self) -> int:
        return len(self.coordinate_names)

    @cached_property
    def mass_vector(self) -> np.ndarray:
        """Diagonal of the mass matrix [kg, kg m^2]."""
        return np.array([b.inertia(d) for b in self.bodies for d in b.dofs])

    def coordinate(self, body: str, dof: str) -> int:
        """Index of coordinate ``body.dof``."""
        return self._index[f"{body}.{dof}"]

    def point_row(self, p: Point) -> np.ndarray:
        """Jacobian row of a point's vertical displacement [m per coordinate unit]."""
        row = np.zeros(self.n_coordinates)
        body = next(b for b in self.bodies if b.name == p.body)
        for d, c in (("bounce", 1.0), ("pitch", p.x), ("roll", p.y)):
            if d in body.dofs:
                row[self._index[f"{p.body}.{d}"]] = c
        return row

    def constraint_jacobian(self) -> np.ndarray:
        """Phi_q = G (joints x coordinates), constant for small motions."""
        g = np.zeros((len(self.joints), self.n_coordinates))
        for r, j in enumerate(self.joints):
            g[r] = self.point_row(j.a) - self.point_row(j.b)
        return g

    # --- linear matrices -------------------------------------------------------------------

    def stiffness_matrix(self) -> np.ndarray:
        """K [N/m, N, N m] of springs and tyres (road at rest)."""
        n = self.n_coordinates
        k = np.zeros((n, n))
        for e in self.springs:
            d = self.point_row(e.upper) - self.point_row(e.lower)
            k += e.k * np.outer(d, d)
        for t in self.tyres:
            r = self.point_row(t.point)
            k += t.k * np.outer(r, r)
        return k

    def damping_matrix(self, damper_c=None) -> np.ndarray:
        """C [N s/m, ...]: springs' c plus each semi-active damper at ``damper_c`` (default: passive)."""
        n = self.n_coordinates
        c = np.zeros((n, n))
        cs = ([d.c_passive for d in self.dampers] if damper_c is None
              else np.broadcast_to(np.asarray(damper_c, dtype=float), (len(self.dampers),)))
        for e in self.springs:
            d = self.point_row(e.upper) - self.point_row(e.lower)
            c += e.c * np.outer(d, d)
        for e, ce in zip(self.dampers, cs):
            d = self.point_row(e.upper) - self.point_row(e.lower)
            c += ce * np.outer(d, d)
        return c

    def road_input_matrix(self) -> np.ndarray:
        """B (coordinates x tyres): generalised force per metre of road under each tyre [N/m]."""
        b = np.zeros((self.n_coordinates, len(self.tyres)))
        for i, t in enumerate(self.tyres):
            b[:, i] = t.k * self.point_row(t.point)
        return b

    def null_space(self) -> np.ndarray:
        """T with q = T r for independent r and G T = 0 (orthonormal columns)."""
        g = self.constraint_jacobian()
        if g.shape[0] == 0:
            return np.eye(self.n_coordinates)
        return scipy.linalg.null_space(g)

    def reduced_matrices(self, damper_c=None):
        """(T, T^T M T, T^T K T, T^T C T): the linear system in independent coordinates r."""
        t = self.null_space()
        mats = (np.diag(self.mass_vector), self.stiffness_matrix(), self.damping_matrix(damper_c))
        return (t,) + tuple(t.T @ x @ t for x in mats)

    # --- analyses --------------------------------------------------------------------------

    def statics(self, gravity: float = 9.81, load_signal: float = 0.0) -> Statics:
        """Static equilibrium under gravity [m/s^2] and a constant load signal, on a flat road.

        Solves ``[K G^T; G 0] [q; lambda] = [F; 0]`` with F = -m g on every bounce coordinate plus
        the loads times ``load_signal``.
        """
        n, m = self.n_coordinates, len(self.joints)
        f = np.zeros(n)
        for b in self.bodies:
            f[self._index[f"{b.name}.bounce"]] -= b.mass * gravity
        for ld in self.loads:
            f[self._index[f"{ld.body}.{ld.dof}"]] += ld.gain * load_signal
        a = np.zeros((n + m, n + m))
        a[:n, :n] = self.stiffness_matrix()
        g = self.constraint_jacobian()
        a[:n, n:] = g.T
        a[n:, :n] = g
        sol = np.linalg.solve(a, np.concatenate([f, np.zeros(m)]))
        q, lam = sol[:n], sol[n:]
        tyre = np.array([-t.k * self.point_row(t.point) @ q for t in self.tyres])
        spring = np.array([e.k * (self.point_row(e.lower) - self.point_row(e.upper)) @ q
                           for e in self.springs])
        return Statics(q=q, tyre_load=tyre, joint_force=-lam, spring_force=spring)

    def modal(self, damper_c=None) -> Modal:
        """Complex modes of the passive linear system (dampers at ``damper_c``, default passive).

        The joints are eliminated exactly (q = T r, :meth:`null_space`); the first-order system
        of the reduced coordinates is solved as an ordinary eigenvalue problem. Modes are the
        eigenvalues with positive imaginary part; a real (overdamped) eigenvalue is listed as its
        own mode with damping ratio 1.
        """
        t, mr, kr, cr = self.reduced_matrices(damper_c)
        nr = t.shape[1]
        minv = np.linalg.inv(mr)
        a = np.zeros((2 * nr, 2 * nr))
        a[:nr, nr:] = np.eye(nr)
        a[nr:, :nr] = -minv @ kr
        a[nr:, nr:] = -minv @ cr
        lam, vec = np.linalg.eig(a)
        keep = (lam.imag > 1e-9 * np.abs(lam)) | (np.abs(lam.imag) <= 1e-9 * np.abs(lam))
        lam, vec = lam[keep], vec[:nr, keep]
        wn = np.abs(lam)
        order = np.argsort(wn)
        lam, vec, wn = lam[order], vec[:, order], wn[order]
        shapes = t @ vec
        shapes = shapes / shapes[np.argmax(np.abs(shapes), axis=0), np.arange(shapes.shape[1])]
        energy = self.mass_vector[:, None] * np.abs(shapes) ** 2
        energy = energy / energy.sum(axis=0)
        zeta = np.where(np.abs(lam.imag) > 1e-9 * wn, -lam.real / wn, 1.0)
        return Modal(frequency_hz=wn / (2 * np.pi), damping_ratio=zeta,
                     damped_frequency_hz=np.abs(lam.imag) / (2 * np.pi), shapes=shapes,
                     energy=energy)

    def frequency_response(self, frequency_hz, damper_c=None) -> np.ndarray:
        """Steady-state coordinate response to unit harmonic road input under each tyre.

        Returns H (frequencies x coordinates x tyres), complex: the coordinate amplitude [m or
        rad per m of road] for ``q_road = exp(j w t)`` under one tyre, from the exact reduced
        linear system ``(-w^2 M_r + j w C_r + K_r) r = T^T B u`` (no lift-off, passive dampers).
        """
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        t, mr, kr, cr = self.reduced_matrices(damper_c)
        br = t.T @ self.road_input_matrix()
        out = np.empty((f.size, self.n_coordinates, len(self.tyres)), dtype=complex)
        for i, fi in enumerate(f):
            w = 2 * np.pi * fi
            out[i] = t @ np.linalg.solve(-w * w * mr + 1j * w * cr + kr, br)
        return out

    # --- compiled form ---------------------------------------------------------------------

    def compile(self, gravity: float = 9.81) -> Compiled:
        """Flat arrays for :func:`integrate`; factorises the index-1 matrix of eq 12 once.

        ``gravity`` [m/s^2] sets the static tyre loads (the lift-off clamp).
        """
        n = self.n_coordinates
        pts: list[Point] = []
        where: dict[Point, int] = {}

        def pid(p: Point) -> int:
            key = Point(p.body, float(p.x), float(p.y))
            if key not in where:
                where[key] = len(pts)
                pts.append(key)
            return where[key]

        sp_pts = [(pid(e.upper), pid(e.lower)) for e in self.springs]
        dm_up = np.array([pid(e.upper) for e in self.dampers], dtype=np.int64)
        dm_lo = np.array([pid(e.lower) for e in self.dampers], dtype=np.int64)
        ty_pt = np.array([pid(t.point) for t in self.tyres], dtype=np.int64)
        n_force = len(pts)  # points of force elements; those after are sensors' only
        sens_pt = np.array([pid(s.point) for s in self.sensors], dtype=np.int64)
        # points of bodies with pitch or roll first, then points of bounce-only bodies (whose
        # displacement is their body's bounce: the kernel copies it instead of a dot product);
        # in each, the points of force elements first (the right-hand side needs no others)
        dofs = {b.name: len(b.dofs) for b in self.bodies}
        order = sorted(range(len(pts)), key=lambda i: (dofs[pts[i].body] == 1, i >= n_force))
        n_multi = sum(dofs[p.body] > 1 for p in pts)
        n_multi_force = sum(dofs[pts[i].body] > 1 for i in range(n_force))
        n_single_force = n_force - n_multi_force
        newpos = np.empty(len(pts), dtype=np.int64)
        newpos[order] = np.arange(len(pts))
        pts = [pts[i] for i in order]
        sp_pts = [(newpos[a], newpos[b]) for a, b in sp_pts]
        dm_up, dm_lo, ty_pt, sens_pt = (newpos[x] if x.size else x
                                        for x in (dm_up, dm_lo, ty_pt, sens_pt))
        # point Jacobian rows, fixed width 3 (bounce, pitch, roll); unused slots have
        # coefficient 0 on coordinate 0 (adding 0 * q[0] leaves the sum exact)
        pt_idx = np.zeros((len(pts), 3), dtype=np.int64)
        pt_coef = np.zeros((len(pts), 3))
        for ip, p in enumerate(pts):
            row = self.point_row(p)
            nz = np.flatnonzero(row)
            pt_idx[ip, :nz.size] = nz
            pt_coef[ip, :nz.size] = row[nz]
        assert np.all(pt_coef[n_multi:, 0] == 1.0) and not pt_coef[n_multi:, 1:].any()
        # a spring between the same two points as a damper is evaluated with it (one element,
        # as a suspension corner: F = k s + c s'); the others stay springs
        dm_k = np.zeros(len(self.dampers))
        dm_c0 = np.zeros(len(self.dampers))
        merged = set()
        for d in range(len(self.dampers)):
            for e, pe in enumerate(sp_pts):
                if e not in merged and pe == (dm_up[d], dm_lo[d]):
                    merged.add(e)
                    dm_k[d] = self.springs[e].k
                    dm_c0[d] = self.springs[e].c
                    break
        rest = [e for e in range(len(self.springs)) if e not in merged]
        sp_up = np.array([sp_pts[e][0] for e in rest], dtype=np.int64)
        sp_lo = np.array([sp_pts[e][1] for e in rest], dtype=np.int64)
        g = self.constraint_jacobian()
        m = g.shape[0]
        g_ptr, g_idx, g_coef = [0], [], []
        for r in range(m):
            nz = np.flatnonzero(g[r])
            g_idx.extend(nz.tolist())
            g_coef.extend(g[r, nz].tolist())
            g_ptr.append(len(g_idx))
        mass = self.mass_vector.copy()
        coupled = np.flatnonzero(np.any(g != 0.0, axis=0)) if m else np.zeros(0, dtype=np.int64)
        if m:
            # eq 12: one LU factorisation of the constant augmented matrix, then its solution
            # operators by solving for unit right-hand sides
            a = np.zeros((n + m, n + m))
            a[:n, :n] = np.diag(mass)
            a[:n, n:] = g.T
            a[n:, :n] = g
            lu = scipy.linalg.lu_factor(a)
            sol = scipy.linalg.lu_solve(lu, np.eye(n + m))
            p_full, r_full = sol[:n, :n], sol[:n, n:]
            l_full, s_inv = sol[n:, :n], -sol[n:, n:]
            p_c = np.ascontiguousarray(p_full[np.ix_(coupled, coupled)])
            r_c = np.ascontiguousarray(r_full[coupled])
            l_c = np.ascontiguousarray(l_full[:, coupled])
            s_inv = np.ascontiguousarray(s_inv)
        else:
            p_c = np.zeros((0, 0))
            r_c = np.zeros((0, 0))
            l_c = np.zeros((0, 0))
            s_inv = np.zeros((0, 0))
        st = self.statics(gravity)
        ld_idx = np.array([self._index[f"{ld.body}.{ld.dof}"] for ld in self.loads], dtype=np.int64)
        return Compiled(
            mass=mass, n_multi=int(n_multi), n_multi_force=int(n_multi_force),
            n_single_force=int(n_single_force), pt_idx=pt_idx, pt_coef=pt_coef,
            sp_up=sp_up, sp_lo=sp_lo,
            sp_k=np.array([self.springs[e].k for e in rest], dtype=float),
            sp_c=np.array([self.springs[e].c for e in rest], dtype=float),
            dm_up=dm_up, dm_lo=dm_lo, dm_k=dm_k, dm_c0=dm_c0,
            dm_cp=np.array([d.c_passive for d in self.dampers], dtype=float),
            dm_cmin=np.array([d.c_min for d in self.dampers], dtype=float),
            dm_cmax=np.array([d.c_max for d in self.dampers], dtype=float),
            dm_b1=np.array([d.b1 for d in self.dampers], dtype=float),
            dm_b2=np.array([d.b2 for d in self.dampers], dtype=float),
            ty_pt=ty_pt, ty_k=np.array([t.k for t in self.tyres], dtype=float),
            ty_w=st.tyre_load.astype(float),
            ty_track=np.array([t.track for t in self.tyres], dtype=np.int64),
            ty_off=np.array([t.offset_m for t in self.tyres], dtype=float),
            g_ptr=np.array(g_ptr, dtype=np.int64), g_idx=np.array(g_idx, dtype=np.int64),
            g_coef=np.array(g_coef, dtype=float), coupled=coupled.astype(np.int64),
            p_c=p_c, r_c=r_c, l_c=l_c, s_inv=s_inv, ld_idx=ld_idx,
            ld_gain=np.array([ld.gain for ld in self.loads], dtype=float), sens_pt=sens_pt,
            statics=st)


# --- the compiled integrator ----------------------------------------------------------------

@numba.njit(cache=True, inline="always")
def _road_at(tracks, tr_x0, tr_inv_dx, tr_last, tr, x):
    """Elevation of track ``tr`` at chainage x [m], linear between samples; end value outside.

    Returns (elevation, outside) with outside True when x is off the profile.
    """
    r = (x - tr_x0[tr]) * tr_inv_dx[tr]
    last = tr_last[tr]
    if r <= 0.0:
        return tracks[tr, 0], r < 0.0
    if r >= last:
        return tracks[tr, last], r > last
    j = int(r)
    z0 = tracks[tr, j]
    return z0 + (r - j) * (tracks[tr, j + 1] - z0), False


@numba.njit(cache=True)
def _refill_steps(i, base, filled, blen, n_steps, knots, chainage, signal, speed, dt, kn_t0,
                  kn_x, kn_c, kn_v, kn_a, kn_sv, kn_sa, kn_state, kn_run, bx, ba, bv):
    """Move the step buffer on to step ``i``: steps ``i`` .. the buffer's end (it holds steps
    ``base`` .. ``base + filled - 1``) to its start, the next ones up to ``i + blen`` evaluated
    after them (:func:`_fill_steps`). Returns the new ``(base, filled)``. Both kernels call it
    when fewer steps than they need ahead of ``i`` are in the buffer."""
    keep = base + filled - i
    for k in range(keep):
        bx[k] = bx[i - base + k]
        ba[k] = ba[i - base + k]
        bv[k] = bv[i - base + k]
    j1 = min(i + blen, n_steps)
    _fill_steps(base + filled, j1, keep, knots, chainage, signal, speed, dt, kn_t0, kn_x,
                kn_c, kn_v, kn_a, kn_sv, kn_sa, kn_state, kn_run, bx, ba, bv)
    return i, j1 - i


@numba.njit(cache=True)
def _fill_steps(j0, j1, k0, knots, chainage, signal, speed, dt, kn_t0, kn_x, kn_c, kn_v, kn_a,
                kn_sv, kn_sa, kn_state, kn_run, bx, ba, bv):
    """Steps ``j0`` to ``j1 - 1``: chainage, load signal and speed into ``bx``, ``ba``, ``bv``
    from index ``k0`` on.

    Given per step (``knots`` False): copied from the arrays. Given by knots (True): evaluated
    as :func:`models.train._resample` does, to the bit: chainage by the monotone cubic's
    piecewise polynomial (scipy's ``PPoly`` evaluation: the sum of ``c[3 - k] s^k``, ``s``
    from the interval's start) with a running maximum, speed and signal linearly (numpy's
    ``interp``, with its slopes ``kn_sv``, ``kn_sa``); the time of step j is
    ``kn_t0 + dt j``. Steps must come in order, each once (``kn_state[0]`` is the interval,
    ``kn_run[0]`` the running maximum).
    """
    if not knots:
        for j in range(j0, j1):
            k = k0 + j - j0
            bx[k] = chainage[j]
            ba[k] = signal[j]
            bv[k] = speed[j]
        return
    m = kn_x.shape[0]
    ip = kn_state[0]
    run = kn_run[0]
    for j in range(j0, j1):
        k = k0 + j - j0
        tj = kn_t0 + dt * j
        while ip < m - 1 and tj >= kn_x[ip + 1]:
            ip += 1
        ic = ip if ip < m - 1 else m - 2   # the polynomial's interval: the last one beyond
        s = tj - kn_x[ic]
        res = 0.0
        z = 1.0
        for kp in range(4):
            res = res + kn_c[3 - kp, ic] * z * 1.0
            if kp < 3:
                z *= s
        if j == 0 or res > run:
            run = res
        bx[k] = run
        if ip == m - 1:
            bv[k] = kn_v[m - 1]
            ba[k] = kn_a[m - 1]
        elif tj == kn_x[ip]:
            bv[k] = kn_v[ip]
            ba[k] = kn_a[ip]
        else:
            x0 = kn_x[ip]
            x1 = kn_x[ip + 1]
            bv[k] = _linear(tj, x0, x1, kn_v[ip], kn_v[ip + 1], kn_sv[ip])
            ba[k] = _linear(tj, x0, x1, kn_a[ip], kn_a[ip + 1], kn_sa[ip])
    kn_state[0] = ip
    kn_run[0] = run


STEP_BLOCK = 4096
"""Steps whose chainage, signal and speed :func:`integrate` evaluates at a time (its buffer)."""


@numba.njit(cache=True, inline="always")
def _linear(x, x0, x1, f0, f1, slope):
    """numpy's ``interp`` inside an interval ``x0 < x < x1``, to the bit (its fallbacks for
    a non-finite product included)."""
    val = slope * (x - x0) + f0
    if np.isnan(val):
        val = slope * (x - x1) + f1
        if np.isnan(val) and f0 == f1:
            val = f0
    return val



@numba.njit(cache=True)
def damper_responses(pt_idx, pt_coef, dm_up, dm_lo, inv_mass, p_c, coupled):
    """Each damper's response (dampers x coordinates): the accelerations of all coordinates
    from a unit force pair of the damper (+1 N on its upper point, -1 N on its lower one), the
    constraint forces included (the constraints' right-hand side depends on the state only,
    not on forces). A change ``dc`` of a damper's damping at point velocities ``v`` changes
    the accelerations by ``-dc (v_up - v_lo)`` times its row."""
    nd = dm_up.shape[0]
    n = inv_mass.shape[0]
    nc = coupled.shape[0]
    dm_resp = np.zeros((nd, n))
    unit = np.zeros(n)
    for d in range(nd):
        for j in range(n):
            unit[j] = 0.0
        for k in range(3):
            unit[pt_idx[dm_up[d], k]] += pt_coef[dm_up[d], k]
            unit[pt_idx[dm_lo[d], k]] -= pt_coef[dm_lo[d], k]
        for j in range(n):
            dm_resp[d, j] = unit[j] * inv_mass[j]
        for a_ in range(nc):
            sa = 0.0
            for b_ in range(nc):
                sa += p_c[a_, b_] * unit[coupled[b_]]
            dm_resp[d, coupled[a_]] = sa
    return dm_resp


@numba.njit(cache=True, inline="always")  # once a step: no call with eight arrays
def signal_accelerations(d2s, ld_idx, ld_gain, inv_mass, p_c, coupled, du, du_c):
    """The accelerations of all coordinates from a load signal ``d2s`` (its second difference
    in Adams-Bashforth 2's trapezoid term) into ``du`` (``du_c``: work array of the coupled
    coordinates); all 0 when ``d2s`` is 0."""
    n = du.shape[0]
    nc = coupled.shape[0]
    for j in range(n):
        du[j] = 0.0
    if d2s != 0.0:
        for j in range(ld_idx.shape[0]):
            du[ld_idx[j]] += ld_gain[j] * d2s
        for a_ in range(nc):
            sa = 0.0
            for b_ in range(nc):
                sa += p_c[a_, b_] * du[coupled[b_]]
            du_c[a_] = sa
        for j in range(n):
            du[j] *= inv_mass[j]
        for a_ in range(nc):
            du[coupled[a_]] = du_c[a_]

@numba.njit(cache=True)
def integrate(codes, reads_acc, mass, n_multi, n_multi_force, n_single_force, pt_idx, pt_coef,
              sp_up, sp_lo, sp_k, sp_c, dm_up, dm_lo, dm_k, dm_c0, dm_cp, dm_cmin, dm_cmax, dm_b1, dm_b2, ty_pt, ty_k, ty_w, ty_track,
              ty_off, g_ptr, g_idx, g_coef, coupled, p_c, r_c, l_c, s_inv, ld_idx, ld_gain, sens_pt,
              tracks, tr_x0, tr_dx, tr_n, chainage, signal, dt, hold, tau, u, gain, every, wb,
              rec, switches, lift_offs, off_road, dwell, full, srec, ty_static, speed,
              cell_dx, cell_d, cell_f, cell_s, seg_start, seg_end, seg_d, seg_f2,
              seg_max, scheme, rest_v, rest_a, n_steps, knots, kn_t0, kn_x, kn_c, kn_v, kn_a,
              kn_sv, kn_sa, trec):
    """RK4 with sample-and-hold damper control over all samples of ``chainage``.

    Parameters (arrays as built by :meth:`MultibodySystem.compile`, plus):
    codes : int64 array, one strategy code per damper (row of models.control.LAWS);
    reads_acc : bool array, per damper whether its law reads accelerations
    (:func:`models.control.reads_acceleration` of ``codes``); tracks : (n_tracks x samples) road
    elevations [m] on uniform grids (x0, dx, n per track); chainage : reference chainage at each
    step [m]; signal : load signal at each step; dt [s]; hold : steps per controller sample;
    tau : damper lag [s]; u : eq 35 weight; gain : eq 35 gain per damper [N s/m]; every : store
    every ``every``-th step; wb : Baumgarte rate [rad/s]. Stored samples are written into the
    rows of ``rec`` (time-major, one contiguous row per stored step: coordinates, their
    accelerations, tyre forces, damping, joint forces, sensors); the counters into
    ``switches`` (per damper), ``lift_offs`` and ``off_road`` (per tyre). dwell : minimum steps
    between two switches of a damper's command (0: none); a switch asked for sooner is not
    made, the command is held. full : whether ``rec`` is written (False: only the sensors are
    kept, in ``srec``, one column per stored step). Sums over the stored steps, per tyre (chainage
    of tyre t: chainage - ty_off[t]; ds: its advance to the next stored step, 0 at the last;
    F: dynamic tyre force): over cells of cell_dx from chainage 0 (``cell_d`` += ds,
    ``cell_f`` += ds (ty_static + F), ``cell_s`` += ds speed, where ds > 0; no cells if
    cell_d has none) and over segments [seg_start, seg_end) (``seg_d`` += ds, ``seg_f2`` +=
    F^2 ds, ``seg_max`` the largest F where ds > 0).
    scheme : the integrator, an index into :data:`METHODS`: 0 classical RK4 (four right-hand
    sides a step), 1 the explicit midpoint rule (two), 2 the two-step Adams-Bashforth rule
    (one; the first step, without a history, is a midpoint step). See Notes.
    n_steps : the number of steps; knots : whether the steps' chainage, signal and speed
    are evaluated from the samples kn_t (time [s]), kn_c (the chainage's cubic coefficients
    per interval), kn_v, kn_a (speed, signal) with slopes kn_sv, kn_sa, step j at time
    kn_t0 + dt j (:func:`_fill_steps`, :class:`Knots`), instead of read from the arrays
    ``chainage``, ``signal``, ``speed``; then the stored steps' chainage, speed and signal are
    written into the columns of ``trec``.
    rest_v, rest_a : the train at rest (0: never). Once the train stands (chainage and load
    signal the same at the next step) with every coordinate's velocity below ``rest_v`` and
    acceleration below ``rest_a`` (SI, m or rad), the state is held from the next step on
    (the step at which it is found at rest is integrated in full) until the train moves
    again: no right-hand side is evaluated, no controller sample taken, and every stored step
    repeats the last evaluation's outputs (tyre forces, sensors, sums, counts). The held state
    differs from the integrated one by less than the motion it would still have, about
    ``rest_v`` x its decay time.

    Returns (max |G q| [m], max |G q'| [m/s]) over all steps: the constraint drift.

    Notes
    -----
    The right-hand side is written once, inside a loop over the evaluations of a step, on 2-D
    work buffers selected by row: this avoids passing dozens of arrays to a helper at every
    evaluation, which costs more than the arithmetic in numba (reference counting of each array
    argument). Each step evaluates the state with the damping in force so far (what the sensors
    read; it also gives the velocities the law needs), then obtains RK4's first slope by adding
    only the change of the damper forces, so a step costs four evaluations whatever the law.

    Adams-Bashforth 2 (``scheme`` 2): q_{n+1} = q_n + dt (3/2 q'_n - 1/2 q'_{n-1}), the same for
    q' with the accelerations, so a step needs only the evaluation at its start (which the
    sensors need anyway). The damping is sampled and held, so it changes at a step's start;
    the previous step's accelerations are then corrected to the damping now in force (the
    damper forces' change at the previous state, as for the first slope), so that the rule
    extrapolates one smooth right-hand side and keeps its second order across a switch.
    The load signal, known ahead, enters by the trapezoid rule over the step instead (a jump
    at a drive-off is not extrapolated). While the state is held at rest the history is kept:
    the state it describes is the held one. The local error constant is 5/12 against the
    midpoint rule's 1/6 (rms values: within 2e-4 of a 0.5 ms RK4 reference on smooth laws, as
    the midpoint rule; ``bench/train.py``); the train's fastest mode has |lambda dt| < 0.03
    at 1 kHz, well inside the rule's stable region.
    """
    n = mass.shape[0]
    npt = pt_idx.shape[0]
    nd = dm_up.shape[0]
    nt = ty_pt.shape[0]
    m = g_ptr.shape[0] - 1
    nc = coupled.shape[0]
    nld = ld_idx.shape[0]
    nsens = sens_pt.shape[0]
    inv_mass = 1.0 / mass
    c_ty = 2 * n
    c_dm = c_ty + nt
    c_jo = c_dm + nd
    n_cells = cell_d.shape[1]
    n_seg = seg_start.shape[0]
    n_sums = n_cells > 0 or n_seg > 0
    seg_ptr = np.zeros(nt, dtype=np.int64)  # each tyre's current segment (chainage only grows)
    qb = np.zeros((2, n))   # row 0: state q, row 1: stage input
    vb = np.zeros((2, n))
    kq = np.zeros((4, n))   # RK4 slopes of q
    kv = np.zeros((5, n))   # row 0: measurement, rows 1-4: RK4 slopes of v
    rb = np.zeros((3, nt))  # road at the step start, midpoint and end
    cb = np.zeros((2, nd))  # row 1: damping in force (row 0: before this step's update)
    pz = np.zeros(npt)
    pv = np.zeros(npt)
    fp = np.zeros(npt)
    gf = np.zeros(n)
    rhs = np.zeros(max(m, 1))
    in_air = np.zeros(nt, dtype=np.bool_)
    # Adams-Bashforth 2's history: the previous step's velocities, accelerations, point
    # velocities and the damping they were taken with
    hist = False
    vprev = np.zeros(n)
    aprev = np.zeros(n)
    pvprev = np.zeros(npt)
    cprev = np.zeros(nd)
    sprev = 0.0             # the load signal at the previous step
    du = np.zeros(n)        # the accelerations of the load signal's second difference
    du_c = np.zeros(nc)     # (its coupled coordinates' part)
    dm_resp = damper_responses(pt_idx, pt_coef, dm_up, dm_lo, inv_mass, p_c, coupled)
    a_meas_up = np.zeros(nd)
    a_meas_lo = np.zeros(nd)
    c_cmd = np.zeros(nd)
    level = np.zeros(nd)
    last_switch = np.full(nd, -(2 ** 62), dtype=np.int64)
    needs_acc = False
    # with every damper passive the damping never moves: one controller sample (the first
    # step's, which gives the damping set here), none after it (same outputs)
    all_fixed = True
    for d in range(nd):
        c_cmd[d] = damping_law(codes[d], 0.0, 0.0, 0.0, 0.0, dm_cp[d], dm_cmin[d], dm_cmax[d],
                               dm_b1[d], dm_b2[d], u, gain[d])
        if codes[d] != PASSIVE_CODE:
            all_fixed = False
        cb[1, d] = c_cmd[d]
        level[d] = 0.5 * (dm_cmax[d] - dm_cmin[d])
        if reads_acc[d]:
            needs_acc = True
    lag = 1.0 - np.exp(-dt / tau) if tau > 0.0 else 1.0
    drift = 0.0
    drift_v = 0.0
    h2 = 0.5 * dt
    s6 = dt / 6.0
    tr_inv_dx = 1.0 / tr_dx
    tr_last = tr_n - 1
    # the steps' chainage, signal and speed in a buffer of the steps base .. base + blen - 1
    # (given per step or evaluated from knots, a block at a time), refilled when step
    # i + every + 1 would run past it
    blen = STEP_BLOCK + every + 2
    bx = np.zeros(blen)
    ba = np.zeros(blen)
    bv = np.zeros(blen)
    kn_state = np.zeros(1, dtype=np.int64)
    kn_run = np.zeros(1)
    base = 0
    filled = min(blen, n_steps)   # steps base .. base + filled - 1 are in the buffer
    _fill_steps(0, filled, 0, knots, chainage, signal, speed, dt, kn_t0, kn_x, kn_c, kn_v, kn_a,
                kn_sv, kn_sa, kn_state, kn_run, bx, ba, bv)
    for t in range(nt):
        z, out = _road_at(tracks, tr_x0, tr_inv_dx, tr_last, ty_track[t], bx[0] - ty_off[t])
        rb[0, t] = z
        if out:
            off_road[t] += 1
    s1 = 0.0
    sm = 0.0
    held = False  # the state is at rest and held (see rest_v)
    rest_next = False  # it is found at rest during this step: held from the next one
    period = n_steps + 1 if all_fixed else hold  # steps between controller samples
    for i in range(n_steps):
        if i + every + 1 - base >= filled and base + filled < n_steps:
            base, filled = _refill_steps(i, base, filled, blen, n_steps, knots, chainage,
                                         signal, speed, dt, kn_t0, kn_x, kn_c, kn_v, kn_a,
                                         kn_sv, kn_sa, kn_state, kn_run, bx, ba, bv)
        ci = i - base           # buffer indices of steps i and i + 1
        cn = ci + 1
        s0 = ba[ci]
        sample = i % period == 0
        last = i == n_steps - 1
        changed = False
        stage = 0
        if held:
            if not last and bx[cn] == bx[ci] and ba[cn] == s0:
                stage = 1  # bookkeeping only
            else:
                held = False
        while stage <= 4:
            # stage 0: the state now, with the damping in force until now (what the sensors
            # read); stage 1: the same state with the damping from now on (RK4's first slope);
            # stages 2-4: RK4's other slopes
            if stage <= 1:
                src = 0
                rrow = 0
                sg = s0
            elif stage == 4:
                src = 1
                rrow = 2
                sg = s1
            else:
                src = 1
                rrow = 1
                sg = sm
            if held:
                pass  # the last evaluation's outputs stand
            elif stage == 1:
                for j in range(n):
                    kv[1, j] = kv[0, j]
                if changed:
                    # same state as stage 0: only damper forces differ; add the accelerations
                    # of their change (a damper's response to a unit force, dm_resp); for
                    # Adams-Bashforth 2 the history's slope takes the same change here too: it
                    # was taken with the damping before this update (cprev equals cb[0]: only
                    # an evaluated step moves the damping, a held one does not)
                    fuse = scheme == 2 and hist
                    for d in range(nd):
                        if cb[1, d] != cb[0, d]:
                            ia = dm_up[d]
                            ib = dm_lo[d]
                            df = (cb[1, d] - cb[0, d]) * (pv[ia] - pv[ib])
                            for j in range(n):
                                kv[1, j] -= df * dm_resp[d, j]
                            if fuse:
                                dfh = (cb[1, d] - cprev[d]) * (pvprev[ia] - pvprev[ib])
                                for j in range(n):
                                    aprev[j] -= dfh * dm_resp[d, j]
                            if full:
                                # the generalised forces too, for the stored joint forces
                                for k in range(3):
                                    gf[pt_idx[ia, k]] -= pt_coef[ia, k] * df
                                    gf[pt_idx[ib, k]] += pt_coef[ib, k] * df
            else:
                # --- right-hand side: accelerations of all coordinates into kv[stage] ---
                for p in range(n_multi_force):
                    sz = 0.0
                    sv = 0.0
                    for k in range(3):
                        jj = pt_idx[p, k]
                        sz += pt_coef[p, k] * qb[src, jj]
                        sv += pt_coef[p, k] * vb[src, jj]
                    pz[p] = sz
                    pv[p] = sv
                    fp[p] = 0.0
                for p in range(n_multi, n_multi + n_single_force):
                    jj = pt_idx[p, 0]
                    pz[p] = qb[src, jj]
                    pv[p] = vb[src, jj]
                    fp[p] = 0.0
                for e in range(sp_up.shape[0]):
                    ia = sp_up[e]
                    ib = sp_lo[e]
                    f = sp_k[e] * (pz[ia] - pz[ib]) + sp_c[e] * (pv[ia] - pv[ib])
                    fp[ia] -= f
                    fp[ib] += f
                for e in range(nd):
                    ia = dm_up[e]
                    ib = dm_lo[e]
                    f = dm_k[e] * (pz[ia] - pz[ib]) + (cb[1, e] + dm_c0[e]) * (pv[ia] - pv[ib])
                    fp[ia] -= f
                    fp[ib] += f
                for t in range(nt):
                    ip = ty_pt[t]
                    ft = ty_k[t] * (rb[rrow, t] - pz[ip])
                    if ft < -ty_w[t]:
                        ft = -ty_w[t]
                    fp[ip] += ft
                for j in range(n):
                    gf[j] = 0.0
                for p in range(n_multi_force):
                    f = fp[p]
                    for k in range(3):
                        gf[pt_idx[p, k]] += pt_coef[p, k] * f
                for p in range(n_multi, n_multi + n_single_force):
                    gf[pt_idx[p, 0]] += fp[p]
                for j in range(nld):
                    gf[ld_idx[j]] += ld_gain[j] * sg
                for j in range(n):
                    kv[stage, j] = gf[j] * inv_mass[j]
                if nc > 0:
                    for r in range(m):
                        ph = 0.0
                        phd = 0.0
                        for k in range(g_ptr[r], g_ptr[r + 1]):
                            ph += g_coef[k] * qb[src, g_idx[k]]
                            phd += g_coef[k] * vb[src, g_idx[k]]
                        rhs[r] = -2.0 * wb * phd - wb * wb * ph
                    for a_ in range(nc):
                        sa = 0.0
                        for b_ in range(nc):
                            sa += p_c[a_, b_] * gf[coupled[b_]]
                        for r in range(m):
                            sa += r_c[a_, r] * rhs[r]
                        kv[stage, coupled[a_]] = sa
            # --- what follows each evaluation ---
            if stage == 0:
                if sample:
                    # controller sample: velocities now (pv), accelerations measured at the
                    # previous sample
                    for d in range(nd):
                        c_new = damping_law(codes[d], pv[dm_up[d]], pv[dm_lo[d]], a_meas_up[d],
                                            a_meas_lo[d], dm_cp[d], dm_cmin[d], dm_cmax[d],
                                            dm_b1[d], dm_b2[d], u, gain[d])
                        # a switch, counted without a branch (whether a damper switches is
                        # as unpredictable as the sensors' signs); only a dwell tests it
                        sw = (level[d] > 0.0) & (abs(c_new - c_cmd[d]) > level[d])
                        if dwell > 0 and sw:
                            if i - last_switch[d] < dwell:
                                continue  # the valve has not dwelt long enough: hold
                            last_switch[d] = i
                        switches[d] += sw
                        c_cmd[d] = c_new
                    if needs_acc:
                        # what the accelerometers read now (with the damping in force until now)
                        for d in range(nd):
                            up = dm_up[d]
                            lo = dm_lo[d]
                            a2 = 0.0
                            a1 = 0.0
                            for k in range(3):
                                a2 += pt_coef[up, k] * kv[0, pt_idx[up, k]]
                                a1 += pt_coef[lo, k] * kv[0, pt_idx[lo, k]]
                            a_meas_up[d] = a2
                            a_meas_lo[d] = a1
                for d in range(nd):
                    cb[0, d] = cb[1, d]
                    if tau > 0.0:
                        cb[1, d] = cb[1, d] + (c_cmd[d] - cb[1, d]) * lag
                    else:
                        cb[1, d] = c_cmd[d]
                    if cb[1, d] != cb[0, d]:
                        changed = True
            elif stage == 1:
                for r in range(m):
                    ph = 0.0
                    phd = 0.0
                    for k in range(g_ptr[r], g_ptr[r + 1]):
                        ph += g_coef[k] * qb[0, g_idx[k]]
                        phd += g_coef[k] * vb[0, g_idx[k]]
                    if abs(ph) > drift:
                        drift = abs(ph)
                    if abs(phd) > drift_v:
                        drift_v = abs(phd)
                store = i % every == 0
                o = i // every
                # tyre forces and lift-off at this step (pz: the state now, from stage 0)
                for t in range(nt):
                    ft = ty_k[t] * (rb[0, t] - pz[ty_pt[t]])
                    if ft <= -ty_w[t]:
                        ft = -ty_w[t]
                        if not in_air[t]:
                            lift_offs[t] += 1
                        in_air[t] = True
                    else:
                        in_air[t] = False
                    if store:
                        if full:
                            rec[o, c_ty + t] = ft
                        if n_sums:
                            # this stored step's share of the per-cell and per-segment sums
                            x_t = bx[ci] - ty_off[t]
                            nxt = i + every
                            ds = 0.0
                            if nxt < n_steps:
                                ds = (bx[nxt - base] - ty_off[t]) - x_t
                                if ds < 0.0:
                                    ds = 0.0
                            if n_cells > 0 and ds > 0.0:
                                cell = int(np.floor(x_t / cell_dx))  # as path_loads
                                if 0 <= cell < n_cells:
                                    cell_d[t, cell] += ds
                                    cell_f[t, cell] += ds * (ty_static[t] + ft)
                                    cell_s[t, cell] += ds * bv[ci]
                            k_ = seg_ptr[t]
                            while k_ < n_seg and x_t >= seg_end[k_]:
                                k_ += 1
                            seg_ptr[t] = k_
                            if k_ < n_seg and x_t >= seg_start[k_]:
                                seg_d[t, k_] += ds
                                seg_f2[t, k_] += ft * ft * ds
                                if ds > 0.0 and ft > seg_max[t, k_]:
                                    seg_max[t, k_] = ft
                if store and knots:
                    trec[0, o] = bx[ci]
                    trec[1, o] = bv[ci]
                    trec[2, o] = s0
                if store:
                    for s_ in range(nsens):
                        ip = sens_pt[s_]
                        a2 = 0.0
                        for k in range(3):
                            a2 += pt_coef[ip, k] * kv[1, pt_idx[ip, k]]
                        srec[s_, o] = a2
                if store and full:
                    for j in range(n):
                        rec[o, j] = qb[0, j]
                        rec[o, n + j] = kv[1, j]
                    for d in range(nd):
                        rec[o, c_dm + d] = cb[1, d]
                    # joint force on the body of point a: -lambda, lambda = S^-1 (G M^-1 F - b)
                    for r in range(m):
                        lam = 0.0
                        for b_ in range(nc):
                            lam += l_c[r, b_] * gf[coupled[b_]]
                        for r2 in range(m):
                            lam -= s_inv[r, r2] * rhs[r2]
                        rec[o, c_jo + r] = -lam
                if last:
                    break
                s1 = ba[cn]
                sm = 0.5 * (s0 + s1)
                for t in range(nt):
                    z, out = _road_at(tracks, tr_x0, tr_inv_dx, tr_last, ty_track[t],
                                      bx[cn] - ty_off[t])
                    rb[2, t] = z
                    if out:
                        off_road[t] += 1
                    rb[1, t] = 0.5 * (rb[0, t] + z)
                if held:
                    for t in range(nt):
                        rb[0, t] = rb[2, t]
                    break
                if rest_v > 0.0 and bx[cn] == bx[ci] and s1 == s0:
                    # standing: hold the state from the next step on once it is at rest
                    # (this step still evaluates all its stages)
                    rest_next = True
                    for j in range(n):
                        if abs(vb[0, j]) >= rest_v or abs(kv[1, j]) >= rest_a:
                            rest_next = False
                            break
                if scheme == 2 and hist:
                    # Adams-Bashforth 2 (the history's slope already has the damping now in
                    # force, with this step's first slope)
                    # the load signal (known ahead) by the trapezoid rule over the step instead
                    # of extrapolated: AB2's velocity step plus dt/2 times the accelerations of
                    # its second difference, so that a jump of the signal at a step's start (a
                    # drive-off) is not carried into the step
                    signal_accelerations(s1 - 2.0 * s0 + sprev, ld_idx, ld_gain, inv_mass,
                                         p_c, coupled, du, du_c)
                    for j in range(n):
                        v0 = vb[0, j]
                        a0 = kv[1, j]
                        qb[0, j] += dt * (1.5 * v0 - 0.5 * vprev[j])
                        vb[0, j] = v0 + dt * (1.5 * a0 - 0.5 * aprev[j] + 0.5 * du[j])
                        vprev[j] = v0
                        aprev[j] = a0
                    for p in range(npt):
                        pvprev[p] = pv[p]
                    for d in range(nd):
                        cprev[d] = cb[1, d]
                    for t in range(nt):
                        rb[0, t] = rb[2, t]
                    sprev = s0
                    stage = 4  # ends this step's loop
                else:
                    if scheme == 2:
                        # no history yet: this step is a midpoint step; it starts the history
                        for j in range(n):
                            vprev[j] = vb[0, j]
                            aprev[j] = kv[1, j]
                        for p in range(npt):
                            pvprev[p] = pv[p]
                        for d in range(nd):
                            cprev[d] = cb[1, d]
                        sprev = s0
                        hist = True
                    for j in range(n):
                        kq[0, j] = vb[0, j]
                        qb[1, j] = qb[0, j] + h2 * kq[0, j]
                        vb[1, j] = vb[0, j] + h2 * kv[1, j]
            elif stage == 2 and scheme != 0:
                # explicit midpoint rule: the slope at the midpoint carries the whole step
                for j in range(n):
                    qb[0, j] += dt * vb[1, j]
                    vb[0, j] += dt * kv[2, j]
                for t in range(nt):
                    rb[0, t] = rb[2, t]
                stage = 4  # ends this step's loop
            elif stage == 2:
                for j in range(n):
                    kq[1, j] = vb[1, j]
                    qb[1, j] = qb[0, j] + h2 * kq[1, j]
                    vb[1, j] = vb[0, j] + h2 * kv[2, j]
            elif stage == 3:
                for j in range(n):
                    kq[2, j] = vb[1, j]
                    qb[1, j] = qb[0, j] + dt * kq[2, j]
                    vb[1, j] = vb[0, j] + dt * kv[3, j]
            else:
                for j in range(n):
                    kq[3, j] = vb[1, j]
                    qb[0, j] += s6 * (kq[0, j] + 2.0 * kq[1, j] + 2.0 * kq[2, j] + kq[3, j])
                    vb[0, j] += s6 * (kv[1, j] + 2.0 * kv[2, j] + 2.0 * kv[3, j] + kv[4, j])
                for t in range(nt):
                    rb[0, t] = rb[2, t]
            stage += 1
        if rest_next:
            held = True
            rest_next = False
    return drift, drift_v


METHODS = ("rk4", "rk2", "ab2")
"""Integrators of :func:`integrate`: classical Runge-Kutta (4 right-hand sides a step), the
explicit midpoint rule (2) or the two-step Adams-Bashforth rule (1)."""


def _unsigned(a) -> np.ndarray:
    """An index array as uint64 (numba skips the negative-index wraparound for unsigned
    indices: about a fifth of the kernel's time with signed ones, issue 15)."""
    a = np.asarray(a)
    if a.size and a.min() < 0:
        raise ValueError("index arrays of the compiled system must be non-negative")
    return np.ascontiguousarray(a, dtype=np.uint64)


@dataclass(frozen=True)
class Knots:
    """The steps' chainage, load signal and speed given by samples (e.g. SUMO's), for
    :func:`run`: the kernel evaluates step ``j`` at time ``t0 + dt j`` as it integrates.

    Chainage is the monotone cubic through the samples (``c``: the coefficients of scipy's
    ``PchipInterpolator``, shape (4, samples - 1), highest power first) with a running maximum;
    speed and signal are linear between samples (slopes per interval). Build it with
    :meth:`models.train.KnotTrajectory.knots`.
    """

    t0: float
    n_steps: int
    t: np.ndarray
    c: np.ndarray
    speed: np.ndarray
    signal: np.ndarray
    speed_slope: np.ndarray
    signal_slope: np.ndarray

    def __post_init__(self) -> None:
        m = np.asarray(self.t).shape[0]
        if m < 2 or int(self.n_steps) < 1:
            raise ValueError(f"knots need at least 2 samples and 1 step, got {m} and {self.n_steps}")
        for name, shape in (("t", (m,)), ("c", (4, m - 1)), ("speed", (m,)), ("signal", (m,)),
                            ("speed_slope", (m - 1,)), ("signal_slope", (m - 1,))):
            a = np.ascontiguousarray(getattr(self, name), dtype=float)
            if a.shape != shape:
                raise ValueError(f"Knots.{name} must have shape {shape}, got {a.shape}")
            object.__setattr__(self, name, a)
        object.__setattr__(self, "t0", float(self.t0))
        object.__setattr__(self, "n_steps", int(self.n_steps))


_NO_KNOTS = Knots(0.0, 1, np.zeros(2), np.zeros((4, 1)), np.zeros(2), np.zeros(2), np.zeros(1),
                  np.zeros(1))


def run(compiled: Compiled, codes, tracks, tr_x0, tr_dx, tr_n, chainage, signal, dt: float,
        hold: int, tau: float, u: float, gain, every: int = 1,
        baumgarte_rate: float = BAUMGARTE_RATE, dwell_steps: int = 0, *, series: bool = True,
        speed=None, cell_dx: float = 0.0, n_cells: int = 0, segments=None,
        method: str = "rk4", rest: tuple[float, float] | None = None,
        knots: Knots | None = None) -> dict:
    """Allocate outputs and call :func:`integrate`; returns a dict of arrays.

    ``codes`` is one strategy code (row of :data:`models.control.LAWS`) per damper, or one for
    all; a code outside the table raises :class:`models.errors.InputError`.
    Keys: ``q``, ``acc`` (coordinates x stored samples), ``tyre`` (dynamic tyre force, tyres x
    samples [N]), ``c`` (damping, dampers x samples [N s/m]), ``joint`` (joint force, joints x
    samples [N]), ``sensor`` (sensors x samples [m/s^2]), ``switches``, ``lift_offs``,
    ``off_road`` (counts), ``drift``, ``drift_velocity``.

    With ``series=False`` only ``sensor`` of the time series is kept (the others have no
    samples), so memory grows with the stored sensor samples only. ``speed`` (per step [m/s]),
    ``cell_dx`` [m] with ``n_cells`` and ``segments`` (rows of [start, end) chainage [m],
    increasing) ask for the in-loop sums of :func:`integrate`, returned as ``cell_d``,
    ``cell_f``, ``cell_s`` (tyres x cells) and ``seg_d``, ``seg_f2``, ``seg_max`` (tyres x
    segments). ``rest`` = (velocity, acceleration) holds the state of a train at rest
    (:func:`integrate`'s ``rest_v``, ``rest_a``); None: every step is integrated.

    ``knots`` (:class:`Knots`) gives the chainage, signal and speed of every step by their
    samples instead: ``chainage``, ``signal`` and ``speed`` are then None, and the kernel
    evaluates each step's values as it comes, so memory grows with the samples, not with the
    steps; the stored steps' values are returned as ``traj`` (chainage, speed, signal x
    stored samples).
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    cp = compiled
    if knots is not None:
        if chainage is not None or signal is not None or speed is not None:
            raise ValueError("give the steps' chainage, signal and speed, or knots, not both")
        if not isinstance(knots, Knots):
            raise ValueError(f"knots must be a models.multibody.Knots, got {type(knots).__name__}")
        n_steps = knots.n_steps
        chainage = signal = np.zeros(0)
    else:
        chainage = np.ascontiguousarray(chainage, dtype=float)
        signal = np.ascontiguousarray(signal, dtype=float)
        n_steps = chainage.shape[0]
        if signal.shape != (n_steps,):
            raise ValueError(f"signal must have one value per step ({n_steps}), got {signal.shape}")
    n_out = (n_steps - 1) // every + 1
    n = cp.mass.shape[0]
    nd, nt, m, ns = cp.dm_up.shape[0], cp.ty_pt.shape[0], cp.g_ptr.shape[0] - 1, cp.sens_pt.shape[0]
    width = 2 * n + nt + nd + m
    # time-major while integrating: contiguous writes
    rec = np.zeros((n_out if series else 0, width))
    # sensor-major: the run's result as it is (a transposed copy would double it for a moment)
    srec = np.zeros((ns, n_out))
    counts = {k: np.zeros(c, dtype=np.int64) for k, c in
              (("switches", nd), ("lift_offs", nt), ("off_road", nt))}
    codes = np.ascontiguousarray(np.broadcast_to(np.asarray(codes, dtype=np.int64), (nd,)))
    reads_acc = np.ascontiguousarray(reads_acceleration(codes))
    gain = np.ascontiguousarray(np.broadcast_to(np.asarray(gain, dtype=float), (nd,)))
    n_cells = int(n_cells) if cell_dx > 0 else 0
    seg = np.zeros((0, 2)) if segments is None else np.asarray(segments, dtype=float).reshape(-1, 2)
    if (n_cells or len(seg)) and speed is None and knots is None:
        raise ValueError("the in-loop sums need the speed at every step")
    if len(seg) and not (np.all(seg[:, 1] > seg[:, 0]) and np.all(seg[1:, 0] >= seg[:-1, 1])):
        raise ValueError("segments must be increasing [start, end) rows")
    if knots is not None:
        speed = np.zeros(0)
    else:
        speed = np.zeros(n_steps) if speed is None else np.ascontiguousarray(speed, dtype=float)
        if speed.shape != (n_steps,):
            raise ValueError(f"speed must have one value per step ({n_steps}), got {speed.shape}")
    kn = knots if knots is not None else _NO_KNOTS
    trec = np.zeros((3, n_out if knots is not None else 0))
    sums = {k: np.zeros((nt, n_cells)) for k in ("cell_d", "cell_f", "cell_s")}
    sums.update({k: np.zeros((nt, len(seg))) for k in ("seg_d", "seg_f2")})
    sums["seg_max"] = np.full((nt, len(seg)), -np.inf)
    ix = _unsigned  # the index arrays: no negative-index wraparound in the kernel
    drift, drift_v = integrate(
        codes, reads_acc, cp.mass, cp.n_multi, cp.n_multi_force, cp.n_single_force,
        ix(cp.pt_idx), cp.pt_coef, ix(cp.sp_up), ix(cp.sp_lo), cp.sp_k, cp.sp_c, ix(cp.dm_up),
        ix(cp.dm_lo), cp.dm_k, cp.dm_c0, cp.dm_cp, cp.dm_cmin, cp.dm_cmax, cp.dm_b1, cp.dm_b2,
        ix(cp.ty_pt), cp.ty_k, cp.ty_w, ix(cp.ty_track), cp.ty_off, cp.g_ptr, ix(cp.g_idx),
        cp.g_coef, ix(cp.coupled), cp.p_c, cp.r_c, cp.l_c, cp.s_inv, ix(cp.ld_idx), cp.ld_gain,
        ix(cp.sens_pt), np.ascontiguousarray(tracks, dtype=float), np.asarray(tr_x0, dtype=float),
        np.asarray(tr_dx, dtype=float), np.asarray(tr_n, dtype=np.int64),
        chainage, signal, float(dt), int(hold), float(tau), float(u), gain, int(every), float(baumgarte_rate),
        rec, counts["switches"], counts["lift_offs"], counts["off_road"], int(dwell_steps),
        bool(series), srec, np.ascontiguousarray(cp.statics.tyre_load, dtype=float), speed,
        float(cell_dx) if n_cells else 1.0, sums["cell_d"], sums["cell_f"], sums["cell_s"],
        np.ascontiguousarray(seg[:, 0]), np.ascontiguousarray(seg[:, 1]),
        sums["seg_d"], sums["seg_f2"], sums["seg_max"],
        METHODS.index(method), float(rest[0]) if rest else 0.0, float(rest[1]) if rest else 0.0,
        int(n_steps), knots is not None, kn.t0, kn.t, kn.c, kn.speed, kn.signal, kn.speed_slope,
        kn.signal_slope, trec)
    out = dict(counts)
    if knots is not None:
        out["traj"] = trec
    out.update(sums)
    start = 0
    for key, size in (("q", n), ("acc", n), ("tyre", nt), ("c", nd), ("joint", m)):
        out[key] = np.ascontiguousarray(rec[:, start:start + size].T)  # rows x samples
        start += size
    del rec
    out["sensor"] = srec
    out["drift"] = float(drift)
    out["drift_velocity"] = float(drift_v)
    return out
