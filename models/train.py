"""Multibody model of the three-car articulated virtual rail train (paper section 3, Table 2).

Each car body is a rigid body with bounce, pitch and roll; each of its four wheels (hub motor,
upright, tyre) is an unsprung mass with bounce; each corner has a suspension spring and a
semi-active damper between the body and the wheel; each tyre follows its own track of the road
at its own chainage. Articulation joints between consecutive cars (on the centre line, at the car
ends) make the two bodies' end points move together vertically: they transmit vertical force and
leave pitch free. The joints are constraint rows solved in the index-1 form of eq 12 with
Baumgarte stabilisation (:mod:`models.multibody`).

Conventions: x is measured backwards from the train's nose (offsets behind the front, [m]);
y positive to the left; z positive up; pitch positive nose-up; roll positive left side up. All
coordinates are displacements from static equilibrium on a flat road. Longitudinal
acceleration a [m/s^2] (positive forward) gives each car body the pitching moment
``a (m_s h_s + m_u r)`` (nose up when accelerating): the d'Alembert force of the body at its CG
height h_s and of the wheel assemblies at the hub height r (tyre radius), taken through the
springs (no anti-dive link geometry), with each car braked or driven in proportion to its own
mass so the articulations carry no longitudinal force. Geometry, inertias and the derivations are
in ``docs/train_model.md``.

References
----------
.. [1] Seed paper, section 3 (eqs 9-28), Table 2 (parameters), Table 3 (validation), Table 7.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from models import multibody as mb
from models.control import STRATEGIES, LawParams, strategy_code
from models.quarter_car import check_dt, controller_options
from models.vehicle import G, QuarterCar, switching_thresholds

TRAIN_LENGTH_M = 31.64
TRAIN_WIDTH_M = 2.65
TRAIN_HEIGHT_M = 3.4
"""Published outer dimensions of the 3-car CRRC ART [m]."""

SIDES = ("left", "right")
AXLES = ("axle1", "axle2")

REST_VELOCITY = 1e-6
"""A coordinate at rest moves slower than this [m/s or rad/s] (``simulate(hold_at_rest=True)``)."""

REST_ACCELERATION = 1e-5
"""... and accelerates less than this [m/s^2 or rad/s^2]: four orders of magnitude below the
threshold of perception of whole-body vibration (ISO 2631-1 Annex C, about 0.01 m/s^2)."""


def box_inertia(mass: float, length_m: float, width_m: float,
                height_m: float) -> tuple[float, float]:
    """Pitch and roll moments of inertia [kg m^2] of a uniform solid box about its centroid.

    ``I_pitch = m (L^2 + H^2) / 12`` (about the lateral axis), ``I_roll = m (W^2 + H^2) / 12``
    (about the longitudinal axis).
    """
    return (mass * (length_m**2 + height_m**2) / 12.0, mass * (width_m**2 + height_m**2) / 12.0)


@dataclass(frozen=True)
class CarParams:
    """One car body and its two axles.

    Parameters
    ----------
    name : str
        ``"car1"`` (lead), ``"car2"``, ... in running order.
    length_m : float
        Length of the car's share of the train [m] (its articulations at both ends).
    m_sprung : float
        Body (sprung) mass [kg].
    m_unsprung : float
        The four wheel assemblies together [kg] (Table 2's unsprung mass, per car).
    i_pitch, i_roll : float
        Body moments of inertia about its CG [kg m^2].
    cg_from_front_m : float
        Body CG behind the car's front end [m].
    axle_from_front_m : tuple of 2 floats
        Front and rear axle behind the car's front end [m].
    cg_height_m : float
        Body CG above the road [m].
    """

    name: str
    length_m: float
    m_sprung: float
    m_unsprung: float
    i_pitch: float
    i_roll: float
    cg_from_front_m: float
    axle_from_front_m: tuple[float, float]
    cg_height_m: float

    def __post_init__(self) -> None:
        for f in ("length_m", "m_sprung", "m_unsprung", "i_pitch", "i_roll", "cg_height_m"):
            v = getattr(self, f)
            try:
                ok = math.isfinite(float(v)) and float(v) > 0
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError(f"CarParams({self.name!r}).{f} must be a finite number > 0, "
                                 f"got {v!r}")
        if not (0 <= self.cg_from_front_m <= self.length_m):
            raise ValueError(f"CarParams({self.name!r}).cg_from_front_m must be within the car "
                             f"(0 to {self.length_m}), got {self.cg_from_front_m!r}")
        ax = tuple(self.axle_from_front_m)
        if len(ax) != 2 or not ax[0] < ax[1]:
            raise ValueError(f"CarParams({self.name!r}).axle_from_front_m must be (front, rear) "
                             f"with front < rear, got {self.axle_from_front_m!r}")

    @property
    def wheelbase_m(self) -> float:
        return self.axle_from_front_m[1] - self.axle_from_front_m[0]

    @property
    def mass(self) -> float:
        """Sprung plus unsprung mass [kg]."""
        return self.m_sprung + self.m_unsprung

    def x_ahead_of_cg(self, x_from_front: float) -> float:
        """Distance [m] a point at ``x_from_front`` behind the car front lies ahead of the CG."""
        return self.cg_from_front_m - x_from_front


@dataclass(frozen=True)
class TrainParams:
    """Parameters of the articulated train (paper Table 2; split and geometry documented).

    Per-corner values (as :meth:`models.vehicle.QuarterCar.from_paper`): ``k_suspension`` [N/m]
    and the damper ``c_passive``, ``c_min``, ``c_max`` [N s/m] at each of the four corners of a
    car; ``k_tyre`` [N/m] per wheel; each wheel's unsprung mass is the car's ``m_unsprung`` / 4.

    Parameters
    ----------
    cars : tuple of CarParams
        In running order, lead car first.
    track_m : float
        Wheel track (also the lateral spacing of springs and dampers) [m].
    tyre_radius_m : float
        Hub height: height of the wheel assemblies' CG above the road [m].
    joint_height_m : float
        Height of the articulation joints above the road [m]. Recorded for completeness: it enters
        only through a longitudinal joint force, which is zero here because every car is braked
        and driven in proportion to its own mass (hub motors at every wheel).
    articulated : bool
        Joints between consecutive cars (True) or cars running free (False).
    floor_points : tuple of (name, car index, x behind car front [m], y left [m]) or None
        Floor accelerometers; None gives each car's ``front_aisle`` and ``rear_aisle`` on the
        centre line above the front and rear axle.
    """

    cars: tuple[CarParams, ...]
    track_m: float = 2.65
    k_suspension: float = 130_000.0
    k_tyre: float = 1_155_000.0
    c_passive: float = 10_000.0
    c_min: float = 3_330.0
    c_max: float = 30_000.0
    tyre_radius_m: float = 0.534
    joint_height_m: float = 1.0
    articulated: bool = True
    floor_points: tuple | None = None

    def __post_init__(self) -> None:
        if not self.cars or not all(isinstance(c, CarParams) for c in self.cars):
            raise ValueError("TrainParams.cars must be a non-empty tuple of CarParams")
        names = [c.name for c in self.cars]
        if len(set(names)) != len(names):
            raise ValueError(f"TrainParams.cars: duplicate car names {names}")
        for f in ("track_m", "k_suspension", "k_tyre", "tyre_radius_m"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"TrainParams.{f} must be > 0, got {v!r}")
        for f in ("c_passive", "c_min", "c_max", "joint_height_m"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"TrainParams.{f} must be >= 0, got {v!r}")
        if self.c_min > self.c_max:
            raise ValueError(f"TrainParams.c_min ({self.c_min!r}) must not exceed c_max "
                             f"({self.c_max!r})")
        if self.floor_points is not None:
            for fp in self.floor_points:
                if len(fp) != 4 or not (0 <= int(fp[1]) < len(self.cars)):
                    raise ValueError(f"TrainParams.floor_points entries are (name, car index, x, "
                                     f"y) with a car index below {len(self.cars)}; got {fp!r}")

    @classmethod
    def from_paper(cls, n_cars: int = 3) -> TrainParams:
        """The paper's train (Table 2) with the geometry of ``docs/train_model.md``.

        Cars: lead and tail 18245 kg sprung, middle 18000 kg (Table 2; the tail car is taken as
        the lead car), 7044 kg unsprung each (1761 kg per wheel). Car lengths share the 31.64 m
        in proportion to sprung mass (uniform mass per metre): 10.594 / 10.452 / 10.594 m; the
        5.2 m wheelbase is centred under each CG (CG at mid-length); CG 2.31 m above the road.
        Inertias: uniform solid box of the car's length, 2.65 m wide, 3.4 m high
        (:func:`box_inertia`). ``n_cars=1`` gives the lead car alone; 2 gives lead and tail;
        more adds middle cars.
        """
        if int(n_cars) != n_cars or n_cars < 1:
            raise ValueError(f"n_cars must be a whole number >= 1, got {n_cars!r}")
        masses = {"lead": 18245.0, "middle": 18000.0, "tail": 18245.0}
        total_sprung = 2 * masses["lead"] + masses["middle"]
        length = {k: round(TRAIN_LENGTH_M * m / total_sprung, 3) for k, m in masses.items()}
        length["middle"] = round(TRAIN_LENGTH_M - 2 * length["lead"], 3)
        kinds = ["lead"] + ["middle"] * max(0, n_cars - 2) + (["tail"] if n_cars >= 2 else [])
        wheelbase = 5.2
        cars = []
        for i, kind in enumerate(kinds):
            ln = length[kind]
            m = masses[kind]
            ip, ir = box_inertia(m, ln, TRAIN_WIDTH_M, TRAIN_HEIGHT_M)
            cg = ln / 2.0
            cars.append(CarParams(
                name=f"car{i + 1}", length_m=ln, m_sprung=m, m_unsprung=7044.0, i_pitch=ip,
                i_roll=ir, cg_from_front_m=cg,
                axle_from_front_m=(cg - wheelbase / 2.0, cg + wheelbase / 2.0), cg_height_m=2.31))
        return cls(cars=tuple(cars))

    # --- derived quantities ----------------------------------------------------------------

    @property
    def n_cars(self) -> int:
        return len(self.cars)

    @property
    def length_m(self) -> float:
        """Train length [m]."""
        return float(sum(c.length_m for c in self.cars))

    @property
    def total_mass(self) -> float:
        """[kg]."""
        return float(sum(c.mass for c in self.cars))

    @property
    def weight(self) -> float:
        """Train weight [N]."""
        return self.total_mass * G

    def car_front_m(self, i: int) -> float:
        """Front end of car ``i`` behind the nose [m]."""
        return float(sum(c.length_m for c in self.cars[:i]))

    @property
    def wheel_names(self) -> tuple[str, ...]:
        """``car<i>.axle<j>.<left|right>``, lead car's front axle first, left before right."""
        return tuple(f"{c.name}.{a}.{s}" for c in self.cars for a in AXLES for s in SIDES)

    @property
    def wheel_offset_m(self) -> np.ndarray:
        """Distance of each wheel behind the nose [m]."""
        return np.array([self.car_front_m(i) + c.axle_from_front_m[a]
                         for i, c in enumerate(self.cars) for a in range(2) for _ in SIDES])

    @property
    def joint_names(self) -> tuple[str, ...]:
        """``joint<i>`` between car i and car i+1."""
        if not self.articulated:
            return ()
        return tuple(f"joint{i + 1}" for i in range(self.n_cars - 1))

    @property
    def joint_offset_m(self) -> np.ndarray:
        """Articulation positions behind the nose [m]."""
        return np.array([self.car_front_m(i + 1) for i in range(len(self.joint_names))])

    def _floor_points(self):
        if self.floor_points is not None:
            return tuple((str(n), int(c), float(x), float(y)) for n, c, x, y in self.floor_points)
        pts = []
        for i, c in enumerate(self.cars):
            pts.append((f"{c.name}.front_aisle", i, c.axle_from_front_m[0], 0.0))
            pts.append((f"{c.name}.rear_aisle", i, c.axle_from_front_m[1], 0.0))
        return tuple(pts)

    @property
    def floor_point_names(self) -> tuple[str, ...]:
        return tuple(p[0] for p in self._floor_points())

    @property
    def body_motion_names(self) -> tuple[str, ...]:
        """``car<i>.bounce`` [m], ``car<i>.pitch`` [rad], ``car<i>.roll`` [rad]."""
        return tuple(f"{c.name}.{d}" for c in self.cars for d in mb.DOFS)

    def quarter_car(self, i: int) -> QuarterCar:
        """The quarter car of car ``i``: a quarter of its body, one wheel, one corner."""
        c = self.cars[i]
        return QuarterCar(m_sprung=c.m_sprung / 4.0, m_unsprung=c.m_unsprung / 4.0,
                          k_suspension=self.k_suspension, k_tyre=self.k_tyre,
                          c_passive=self.c_passive, c_min=self.c_min, c_max=self.c_max)

    def pitch_moment_per_accel(self, i: int) -> float:
        """Pitching moment on car ``i``'s body per m/s^2 of forward acceleration [N m / (m/s^2)].

        ``m_s h_s + m_u r``: the first moment of the car's mass about the road.
        """
        c = self.cars[i]
        return c.m_sprung * c.cg_height_m + c.m_unsprung * self.tyre_radius_m

    def system(self, wheel_delays: bool = True,
               thresholds: tuple[float | None, float | None] = (None, None)
               ) -> mb.MultibodySystem:
        """The :class:`models.multibody.MultibodySystem` of this train.

        ``wheel_delays=False`` puts every tyre at the nose chainage (no wheelbase filtering).
        ``thresholds`` (b1, b2) [rad/s] replace each car's own crossover frequencies where not
        None (tuned law parameters).
        """
        bodies, springs, dampers, tyres, joints, sensors, loads = [], [], [], [], [], [], []
        offsets = self.wheel_offset_m
        half = self.track_m / 2.0
        w = 0
        for c in self.cars:
            bodies.append(mb.RigidBody(c.name, c.m_sprung, c.i_pitch, c.i_roll))
        for i, c in enumerate(self.cars):
            b1, b2 = switching_thresholds(self.quarter_car(i))
            b1 = b1 if thresholds[0] is None else float(thresholds[0])
            b2 = b2 if thresholds[1] is None else float(thresholds[1])
            for a in range(2):
                x = c.x_ahead_of_cg(c.axle_from_front_m[a])
                for s, side in enumerate(SIDES):
                    name = f"{c.name}.{AXLES[a]}.{side}"
                    y = half if side == "left" else -half
                    bodies.append(mb.RigidBody(name, c.m_unsprung / 4.0, dofs=("bounce",)))
                    corner = mb.Point(c.name, x, y)
                    wheel = mb.Point(name)
                    springs.append(mb.SpringDamper(f"{name}.spring", corner, wheel,
                                                   self.k_suspension, 0.0))
                    dampers.append(mb.SemiActiveDamper(f"{name}.damper", corner, wheel,
                                                       self.c_passive, self.c_min, self.c_max,
                                                       b1, b2))
                    tyres.append(mb.Tyre(name, wheel, self.k_tyre, track=s,
                                         offset_m=float(offsets[w]) if wheel_delays else 0.0))
                    w += 1
            loads.append(mb.Load(f"{c.name}.longitudinal", c.name, "pitch",
                                 self.pitch_moment_per_accel(i)))
        for j, name in enumerate(self.joint_names):
            front, rear = self.cars[j], self.cars[j + 1]
            joints.append(mb.Joint(name, mb.Point(front.name, front.x_ahead_of_cg(front.length_m)),
                                   mb.Point(rear.name, rear.x_ahead_of_cg(0.0))))
        for name, ci, x, y in self._floor_points():
            c = self.cars[ci]
            sensors.append(mb.Sensor(name, mb.Point(c.name, c.x_ahead_of_cg(x), y)))
        return mb.MultibodySystem(tuple(bodies), tuple(springs), tuple(dampers), tuple(tyres),
                                  tuple(joints), tuple(sensors), tuple(loads))


# --- trajectories --------------------------------------------------------------------------

@dataclass(frozen=True)
class Trajectory:
    """The train's motion along the road, sampled uniformly in time.

    Attributes
    ----------
    t : ndarray
        Time [s], uniform step.
    chainage : ndarray
        Chainage of the train's nose [m] (SUMO's vehicle position is its front).
    speed : ndarray
        [m/s].
    accel : ndarray
        Longitudinal acceleration [m/s^2], positive forward (braking negative).
    """

    t: np.ndarray = field(repr=False)
    chainage: np.ndarray = field(repr=False)
    speed: np.ndarray = field(repr=False)
    accel: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        arrs = {}
        for name in ("t", "chainage", "speed", "accel"):
            a = np.ascontiguousarray(np.asarray(getattr(self, name), dtype=float))
            if a.ndim != 1:
                raise ValueError(f"Trajectory.{name} must be one-dimensional, got shape {a.shape}")
            bad = ~np.isfinite(a)
            if bad.any():
                i = int(np.argmax(bad))
                raise ValueError(f"Trajectory.{name} must be finite; sample {i} is {a[i]!r}")
            arrs[name] = a
            object.__setattr__(self, name, a)
        n = arrs["t"].size
        if n < 2:
            raise ValueError(f"Trajectory needs at least 2 samples, got {n}")
        for name in ("chainage", "speed", "accel"):
            if arrs[name].size != n:
                raise ValueError(f"Trajectory.{name} has {arrs[name].size} samples, t has {n}")
        d = np.diff(arrs["t"])
        if not np.all(d > 0):
            i = int(np.argmax(d <= 0)) + 1
            raise ValueError(f"Trajectory.t must increase; sample {i} is {arrs['t'][i]!r}")
        if not np.allclose(d, d[0], rtol=1e-6, atol=1e-12):
            raise ValueError("Trajectory.t must be uniformly spaced; use Trajectory.from_frame "
                             "to resample an irregular trajectory")

    @property
    def dt(self) -> float:
        """Time step [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    def resample(self, dt: float) -> Trajectory:
        """The trajectory at step ``dt`` [s] (chainage monotone cubic, speed and accel linear)."""
        return _resample(self.t, self.chainage, self.speed, self.accel, check_dt(dt))

    @classmethod
    def from_frame(cls, df, dt: float) -> Trajectory:
        """A trajectory from a frame with columns time_s, chainage_m, speed_m_s, accel_m_s2.

        Resampled to step ``dt`` [s]: chainage by a monotone piecewise-cubic (PCHIP)
        interpolant, so it never runs backwards between samples and is smooth at SUMO's 1 s
        steps; speed and acceleration linearly.

        Raises
        ------
        ValueError
            Listing required and present columns when one is missing; naming the row when time
            does not increase or chainage decreases.
        """
        return _resample(*_frame_samples(df), check_dt(dt))

    def to_frame(self):
        import pandas as pd

        return pd.DataFrame({"time_s": self.t, "chainage_m": self.chainage,
                             "speed_m_s": self.speed, "accel_m_s2": self.accel})


def _frame_samples(df):
    """time, chainage, speed, accel of a trajectory frame, checked (see
    :meth:`Trajectory.from_frame`)."""
    required = ("time_s", "chainage_m", "speed_m_s", "accel_m_s2")
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise ValueError(f"trajectory frame lacks column(s) {', '.join(missing)}; required: "
                         f"{', '.join(required)}; present: {', '.join(map(str, df.columns))}")
    return _checked_samples(*(np.asarray(df[c], dtype=float) for c in required))


def _checked_samples(t, x, v, a):
    """The samples (time, chainage, speed, accel) as float arrays, checked; messages name
    the frame's columns and the row."""
    t, x, v, a = (np.ascontiguousarray(np.asarray(c, dtype=float)) for c in (t, x, v, a))
    for name, arr in (("time_s", t), ("chainage_m", x), ("speed_m_s", v), ("accel_m_s2", a)):
        if arr.ndim != 1 or arr.shape != t.shape:
            raise ValueError(f"trajectory column {name} must be one-dimensional with one value "
                             f"per time, got shape {arr.shape}, time_s has {t.shape}")
    for name, arr in (("time_s", t), ("chainage_m", x), ("speed_m_s", v), ("accel_m_s2", a)):
        bad = ~np.isfinite(arr)
        if bad.any():
            raise ValueError(f"trajectory column {name}: row {int(np.argmax(bad))} is not finite")
    if t.size < 2:
        raise ValueError(f"trajectory frame needs at least 2 rows, got {t.size}")
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0)) + 1
        raise ValueError(f"trajectory column time_s must increase; row {i} is {t[i]!r} after "
                         f"{t[i - 1]!r}")
    if np.any(np.diff(x) < 0):
        i = int(np.argmax(np.diff(x) < 0)) + 1
        raise ValueError(f"trajectory column chainage_m must not decrease; row {i} is "
                         f"{x[i]!r} after {x[i - 1]!r}")
    return t, x, v, a


def _n_steps(t, dt) -> int:
    n = int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    if n < 2:
        raise ValueError(f"trajectory lasts {t[-1] - t[0]!r} s, shorter than one step dt={dt!r}")
    return n


def _resample(t, x, v, a, dt) -> Trajectory:
    from scipy.interpolate import PchipInterpolator

    n = _n_steps(t, dt)
    tn = t[0] + dt * np.arange(n)
    xn = PchipInterpolator(t, x)(tn)
    xn = np.maximum.accumulate(xn)  # guard round-off: chainage never decreases
    return Trajectory(t=tn, chainage=xn, speed=np.interp(tn, t, v), accel=np.interp(tn, t, a))


@dataclass(frozen=True)
class KnotTrajectory:
    """The train's motion given by its samples (SUMO's steps), evaluated at every integration
    step inside the kernel instead of resampled beforehand.

    The values at the steps are those of :meth:`Trajectory.from_frame` to the bit (chainage
    by the monotone cubic through the samples with a running maximum, speed and acceleration
    linearly; :func:`models.multibody._fill_steps`), but no array of the steps is ever made:
    a run's memory grows with the samples, not with the steps (at 1 kHz an 18 km trip's
    resampled arrays are 4 x 18 MB, with 50 MB more while they are computed).

    Attributes
    ----------
    t, chainage, speed, accel : ndarray
        The samples: time [s] (increasing, any spacing), nose chainage [m] (not decreasing),
        speed [m/s], longitudinal acceleration [m/s^2].
    dt : float
        The integration step [s]; step j is at ``t[0] + dt j``, up to ``t[-1]``.
    """

    t: np.ndarray = field(repr=False)
    chainage: np.ndarray = field(repr=False)
    speed: np.ndarray = field(repr=False)
    accel: np.ndarray = field(repr=False)
    dt: float = 1e-3

    def __post_init__(self) -> None:
        t, x, v, a = _checked_samples(self.t, self.chainage, self.speed, self.accel)
        for name, arr in (("t", t), ("chainage", x), ("speed", v), ("accel", a)):
            object.__setattr__(self, name, np.ascontiguousarray(arr))
        object.__setattr__(self, "dt", check_dt(self.dt))
        _n_steps(self.t, self.dt)

    @classmethod
    def from_frame(cls, df, dt: float) -> KnotTrajectory:
        """From a frame with columns time_s, chainage_m, speed_m_s, accel_m_s2 (as
        :meth:`Trajectory.from_frame`, whose checks and messages it shares)."""
        t, x, v, a = _frame_samples(df)
        return cls(t, x, v, a, dt)

    @property
    def n_steps(self) -> int:
        """Steps of ``dt`` from the first sample to the last."""
        return _n_steps(self.t, self.dt)

    def with_dt(self, dt: float) -> KnotTrajectory:
        """The same samples at integration step ``dt`` [s]."""
        return dataclasses.replace(self, dt=dt)

    def knots(self):
        """The kernel's :class:`models.multibody.Knots`."""
        from scipy.interpolate import PchipInterpolator

        t = self.t
        return mb.Knots(
            t0=float(t[0]), n_steps=self.n_steps, t=t,
            c=PchipInterpolator(t, self.chainage).c, speed=self.speed, signal=self.accel,
            # numpy's interp computes these slopes (its precomputed ones): same values
            speed_slope=(self.speed[1:] - self.speed[:-1]) / (t[1:] - t[:-1]),
            signal_slope=(self.accel[1:] - self.accel[:-1]) / (t[1:] - t[:-1]))

    def resample(self) -> Trajectory:
        """Every step's values as a :class:`Trajectory` (the values the kernel evaluates)."""
        return _resample(self.t, self.chainage, self.speed, self.accel, self.dt)


def constant_speed(speed_m_s: float, duration_s: float, dt: float,
                   start_chainage_m: float = 0.0) -> Trajectory:
    """A trajectory at constant speed [m/s] for ``duration_s`` [s] at step ``dt`` [s].

    The nose starts at ``start_chainage_m`` [m]; wheels behind the start of a road profile see
    its first elevation (a flat lead-in) and are counted in ``TrainResult.samples_off_road``.
    Use ``start_chainage_m >= params.length_m`` to start with the whole train on the profile.
    """
    dt = check_dt(dt)
    if not (math.isfinite(speed_m_s) and speed_m_s >= 0):
        raise ValueError(f"speed_m_s must be >= 0, got {speed_m_s!r}")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be > 0, got {duration_s!r}")
    n = int(math.floor(duration_s / dt + 1e-9)) + 1
    t = dt * np.arange(n)
    return Trajectory(t=t, chainage=start_chainage_m + speed_m_s * t,
                      speed=np.full(n, float(speed_m_s)), accel=np.zeros(n))


def constant_accel(speed0_m_s: float, accel_m_s2: float, duration_s: float, dt: float,
                   start_chainage_m: float = 0.0) -> Trajectory:
    """Uniform acceleration [m/s^2] from ``speed0_m_s`` [m/s]; when braking (negative) the
    train stops and then stands still (acceleration 0) until ``duration_s`` [s]."""
    dt = check_dt(dt)
    if not (math.isfinite(speed0_m_s) and speed0_m_s >= 0):
        raise ValueError(f"speed0_m_s must be >= 0, got {speed0_m_s!r}")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be > 0, got {duration_s!r}")
    n = int(math.floor(duration_s / dt + 1e-9)) + 1
    t = dt * np.arange(n)
    t_stop = speed0_m_s / -accel_m_s2 if accel_m_s2 < 0 else np.inf
    tt = np.minimum(t, t_stop)
    return Trajectory(t=t, chainage=start_chainage_m + speed0_m_s * tt + 0.5 * accel_m_s2 * tt**2,
                      speed=speed0_m_s + accel_m_s2 * tt,
                      accel=np.where(t < t_stop, float(accel_m_s2), 0.0))


# --- statics --------------------------------------------------------------------------------

@dataclass(frozen=True)
class TrainStatics:
    """Static wheel and joint loads.

    Attributes
    ----------
    wheel_names : tuple of str
    wheel_load : ndarray
        Tyre load per wheel [N].
    joint_names : tuple of str
    joint_force : ndarray
        Vertical force on the front car of each joint from the rear car, up positive [N].
    accel_m_s2 : float
        Longitudinal acceleration the loads are for [m/s^2].
    """

    wheel_names: tuple[str, ...]
    wheel_load: np.ndarray
    joint_names: tuple[str, ...]
    joint_force: np.ndarray
    accel_m_s2: float = 0.0

    def axle_load(self) -> np.ndarray:
        """Load per axle [N], cars x (front, rear)."""
        return self.wheel_load.reshape(-1, 2, 2).sum(axis=2)


def statics(params: TrainParams, accel_m_s2: float = 0.0) -> TrainStatics:
    """Static wheel and joint loads on a flat road, at a constant longitudinal acceleration.

    With ``accel_m_s2 != 0`` these are the quasi-static loads once the pitch transient has died
    out (the body pitching moment of :meth:`TrainParams.pitch_moment_per_accel`).
    """
    st = params.system().statics(G, float(accel_m_s2))
    return TrainStatics(params.wheel_names, st.tyre_load, params.joint_names, st.joint_force,
                        float(accel_m_s2))


# --- simulation -----------------------------------------------------------------------------


@dataclass(frozen=True)
class LoadGrid:
    """Where the train kernel sums the tyre loads in its loop (:func:`simulate`, ``load_grid``).

    Parameters
    ----------
    length_m : float
        Route length [m]; cells of ``cell_m`` cover [0, length_m).
    cell_m : float
        Cell length [m] (0: no cells).
    segments : tuple of (start, end)
        Segment bounds [m], increasing and not overlapping.
    """

    length_m: float
    cell_m: float = 0.0
    segments: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if not (self.length_m > 0 and math.isfinite(self.length_m)):
            raise ValueError(f"length_m must be > 0, got {self.length_m!r}")
        if not (self.cell_m >= 0 and math.isfinite(self.cell_m)):
            raise ValueError(f"cell_m must be >= 0, got {self.cell_m!r}")
        seg = np.asarray(self.segments, dtype=float).reshape(-1, 2)
        if len(seg) and not (np.all(seg[:, 1] > seg[:, 0]) and np.all(seg[1:, 0] >= seg[:-1, 1])):
            raise ValueError(f"segments must be increasing, non-overlapping (start, end) pairs, "
                             f"got {self.segments!r}")

    @property
    def n_cells(self) -> int:
        return int(math.ceil(self.length_m / self.cell_m - 1e-9)) if self.cell_m > 0 else 0


@dataclass(frozen=True)
class LoadSums:
    """Sums over the stored steps of each wheel's travel ds (to its next stored step, 0 at the
    last) and dynamic tyre force F, computed in the kernel's loop (:class:`LoadGrid`).

    Attributes
    ----------
    grid : LoadGrid
    cell_distance_m, cell_force_distance_n_m, cell_speed_distance_m2_s : ndarray, wheels x cells
        Sum of ds [m], of ds (static + F) [N m] and of ds v [m^2/s] over each cell, where ds > 0.
    segment_distance_m, segment_force2_distance_n2_m : ndarray, wheels x segments
        Sum of ds [m] and of F^2 ds [N^2 m] over each segment.
    segment_max_force_n : ndarray, wheels x segments
        Largest F over the segment's samples with ds > 0 [N] (-inf where there is none).

    These are the sums :func:`pipeline.damage.path_loads` and
    :func:`pipeline.assess.segment_wheel_loads` form from the stored series, so a run needs no
    series of its loads.
    """

    grid: LoadGrid
    cell_distance_m: np.ndarray = field(repr=False)
    cell_force_distance_n_m: np.ndarray = field(repr=False)
    cell_speed_distance_m2_s: np.ndarray = field(repr=False)
    segment_distance_m: np.ndarray = field(repr=False)
    segment_force2_distance_n2_m: np.ndarray = field(repr=False)
    segment_max_force_n: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class TrainResult:
    """One simulation of the train.

    Time series are stored every ``output_every``-th integration step; the integration itself
    always runs at ``dt``. Rows of the 2-D arrays follow the matching ``*_names``.

    Attributes
    ----------
    strategy : str
    params : TrainParams
    dt : float
        Integration step [s].
    output_every : int
    t, chainage, speed, accel : ndarray
        Stored time [s], nose chainage [m], speed [m/s], longitudinal acceleration [m/s^2].
    wheel_names : tuple of str
        ``car<i>.axle<j>.<left|right>``; also the names of the corners (spring and damper).
    wheel_offset_m : ndarray
        Each wheel's distance behind the nose [m] (0 for all if run without wheel delays).
    static_wheel_load : ndarray
        Static tyre load per wheel at rest [N].
    tyre_force_dynamic : ndarray
        Tyre force minus static load [N] (wheels x samples); never below -static_wheel_load.
    wheel_displacement, wheel_acceleration : ndarray
        Unsprung mass motion from static equilibrium [m], [m/s^2] (wheels x samples).
    floor_point_names : tuple of str
    floor_acceleration : ndarray
        Vertical acceleration at the floor points [m/s^2] (points x samples).
    body_motion_names : tuple of str
        ``car<i>.bounce|pitch|roll``.
    body_displacement, body_acceleration : ndarray
        [m or rad], [m/s^2 or rad/s^2] (9 x samples for 3 cars).
    damping : ndarray
        Damping coefficient applied at each corner [N s/m] (corners x samples).
    joint_names : tuple of str
    static_joint_force : ndarray
        [N], on the front car from the rear car, up positive.
    joint_force_dynamic : ndarray
        Joint force minus static [N] (joints x samples).
    switches : ndarray
        Controller switches per corner (command moved by more than half of c_max - c_min).
    lift_offs : ndarray
        Lift-off events per wheel.
    samples_off_road : ndarray
        Integration steps per wheel at which the wheel was outside the road profile (it then
        sees the profile's end elevation).
    constraint_drift_m : float
        Largest |Phi| = |G q| over all steps [m].
    constraint_drift_velocity_m_s : float
        Largest |G q'| [m/s].
    load_sums : LoadSums or None
        The in-loop sums of the tyre loads, when the run was given a :class:`LoadGrid`.
    series : bool
        False when the run kept only the floor accelerations (and t, chainage, speed, accel) of
        its time series: the other series then have no samples.
    """

    strategy: str
    params: TrainParams = field(repr=False)
    dt: float
    output_every: int
    t: np.ndarray = field(repr=False)
    chainage: np.ndarray = field(repr=False)
    speed: np.ndarray = field(repr=False)
    accel: np.ndarray = field(repr=False)
    wheel_names: tuple[str, ...] = field(repr=False)
    wheel_offset_m: np.ndarray = field(repr=False)
    static_wheel_load: np.ndarray = field(repr=False)
    tyre_force_dynamic: np.ndarray = field(repr=False)
    wheel_displacement: np.ndarray = field(repr=False)
    wheel_acceleration: np.ndarray = field(repr=False)
    floor_point_names: tuple[str, ...] = field(repr=False)
    floor_acceleration: np.ndarray = field(repr=False)
    body_motion_names: tuple[str, ...] = field(repr=False)
    body_displacement: np.ndarray = field(repr=False)
    body_acceleration: np.ndarray = field(repr=False)
    damping: np.ndarray = field(repr=False)
    joint_names: tuple[str, ...] = field(repr=False)
    static_joint_force: np.ndarray = field(repr=False)
    joint_force_dynamic: np.ndarray = field(repr=False)
    switches: np.ndarray = field(repr=False)
    lift_offs: np.ndarray = field(repr=False)
    samples_off_road: np.ndarray = field(repr=False)
    constraint_drift_m: float = 0.0
    constraint_drift_velocity_m_s: float = 0.0
    load_sums: LoadSums | None = field(default=None, repr=False)
    series: bool = True

    @property
    def corner_names(self) -> tuple[str, ...]:
        return self.wheel_names

    @property
    def switches_total(self) -> int:
        return int(self.switches.sum())

    @property
    def lift_offs_total(self) -> int:
        return int(self.lift_offs.sum())

    @property
    def sample_dt(self) -> float:
        """Step of the stored samples [s]."""
        return self.dt * self.output_every

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    @property
    def switches_per_second(self) -> float:
        """Switches per second summed over corners [1/s]."""
        return self.switches_total / self.duration_s if self.duration_s > 0 else 0.0

    @property
    def wheel_chainage(self) -> np.ndarray:
        """Chainage of each wheel at each stored sample [m] (wheels x samples)."""
        return self.chainage[None, :] - self.wheel_offset_m[:, None]

    def wheel(self, name: str) -> int:
        """Row index of wheel (corner) ``name``."""
        try:
            return self.wheel_names.index(name)
        except ValueError:
            raise ValueError(f"unknown wheel {name!r}; wheels are {', '.join(self.wheel_names)}") from None

    def suspension_travel(self) -> np.ndarray:
        """Body corner minus wheel displacement [m] (corners x samples), compression negative."""
        rows = []
        for i, c in enumerate(self.params.cars):
            z, th, ph = self.body_displacement[3 * i: 3 * i + 3]
            for a in range(2):
                x = c.x_ahead_of_cg(c.axle_from_front_m[a])
                for side in SIDES:
                    y = self.params.track_m / 2 * (1 if side == "left" else -1)
                    rows.append(z + x * th + y * ph)
        return np.array(rows) - self.wheel_displacement

    def summary(self, skip_s: float = 0.0) -> dict[str, float]:
        """Rms values after ``skip_s`` seconds [SI units], per wheel, floor point and in total."""
        sel = self.t >= self.t[0] + skip_s

        def rms(x):
            return float(np.sqrt(np.mean(x[..., sel] ** 2)))

        out = {}
        for i, w in enumerate(self.wheel_names):
            out[f"{w}.rms_tyre_force_dynamic_n"] = rms(self.tyre_force_dynamic[i])
            out[f"{w}.dlc"] = rms(self.tyre_force_dynamic[i]) / self.static_wheel_load[i]
        for i, p in enumerate(self.floor_point_names):
            out[f"{p}.rms_acceleration_m_s2"] = rms(self.floor_acceleration[i])
        out["switches_per_s"] = self.switches_per_second
        out["lift_offs"] = float(self.lift_offs_total)
        out["constraint_drift_m"] = self.constraint_drift_m
        return out

    def to_frame(self):
        """The stored time series as a wide pandas DataFrame, SI units in the column names."""
        import pandas as pd

        cols = {"time_s": self.t, "chainage_m": self.chainage, "speed_m_s": self.speed,
                "accel_m_s2": self.accel}
        for i, w in enumerate(self.wheel_names):
            cols[f"{w}.tyre_force_dynamic_n"] = self.tyre_force_dynamic[i]
        for i, w in enumerate(self.wheel_names):
            cols[f"{w}.damping_n_s_m"] = self.damping[i]
        for i, w in enumerate(self.wheel_names):
            cols[f"{w}.wheel_displacement_m"] = self.wheel_displacement[i]
        for i, p in enumerate(self.floor_point_names):
            cols[f"{p}.acceleration_m_s2"] = self.floor_acceleration[i]
        for i, b in enumerate(self.body_motion_names):
            unit = "m" if b.endswith("bounce") else "rad"
            cols[f"{b}_{unit}"] = self.body_displacement[i]
        for i, j in enumerate(self.joint_names):
            cols[f"{j}.force_dynamic_n"] = self.joint_force_dynamic[i]
        return pd.DataFrame(cols)


def _tracks(road_left, road_right):
    arrs, x0, dx, nn = [], [], [], []
    for name, r in (("road_left", road_left), ("road_right", road_right)):
        try:
            x = np.asarray(r.chainage, dtype=float)
            z = np.asarray(r.elevation, dtype=float)
        except AttributeError:
            raise ValueError(f"{name} must be a road profile with .chainage and .elevation "
                             f"(models.road.profile), got {type(r).__name__}") from None
        if x.ndim != 1 or x.shape != z.shape or x.size < 2:
            raise ValueError(f"{name}: chainage and elevation must be 1-D of equal length >= 2")
        d = np.diff(x)
        if not (np.all(d > 0) and np.allclose(d, d[0], rtol=1e-6, atol=1e-12)):
            raise ValueError(f"{name}: chainage must be uniformly spaced and increasing "
                             "(RoadProfile.from_arrays resamples a measured profile)")
        if not np.all(np.isfinite(z)):
            raise ValueError(f"{name}: elevation sample {int(np.argmax(~np.isfinite(z)))} is not finite")
        arrs.append(z)
        x0.append(x[0])
        dx.append((x[-1] - x[0]) / (x.size - 1))
        nn.append(x.size)
    tracks = np.zeros((2, max(nn)))
    for i, z in enumerate(arrs):
        tracks[i, :z.size] = z
    return tracks, np.array(x0), np.array(dx), np.array(nn, dtype=np.int64)


def simulate(params: TrainParams, strategy: str, road_left, road_right, trajectory: Trajectory,
             dt: float, *, output_every: int = 1, wheel_delays: bool = True,
             law_params: LawParams | None = None, load_grid: LoadGrid | None = None,
             series: bool = True, integrator: str = "rk4", hold_at_rest: bool = False,
             **options) -> TrainResult:
    """Simulate the train with damper strategy ``strategy`` at every corner.

    Parameters
    ----------
    params : TrainParams
    strategy : str
        One of :data:`models.control.STRATEGIES`; every corner runs it on its own sensors
        (body point above the corner and its wheel), with thresholds b1, b2 of its car's quarter
        car (:meth:`TrainParams.quarter_car`).
    road_left, road_right : models.road.RoadProfile
        The two wheel tracks over chainage [m] (e.g. :func:`models.road.two_tracks`).
    trajectory : Trajectory
        Nose chainage, speed and acceleration over time; resampled to ``dt`` if its step differs.
    dt : float
        Integration step [s] (1e-3 s is usual).
    output_every : int
        Store every k-th step (bounds memory on long trips; the integration stays at ``dt``).
    wheel_delays : bool
        True (default): each wheel sees the road at its own chainage (nose chainage minus its
        offset). False: every wheel at the nose chainage (no wheelbase filtering).
    **options
        Controller options as in :func:`models.quarter_car.simulate` (``sample_rate_hz``,
        ``damper_time_constant_s``, ``mixed_weight``, ``mixed_gain``, or ``controller=``).
    law_params : models.control.LawParams, optional
        The law's own parameters (tuned per route), applied at every corner: c_passive, c_min,
        c_max replace the train's, b1 and b2 every car's, u and gain the controller's. The range
        must lie inside the train's physical range (``params.c_min``, ``params.c_max``).
    load_grid : LoadGrid, optional
        Sum each wheel's load over the route's cells and segments in the kernel's loop, at the
        stored steps (``TrainResult.load_sums``, :class:`LoadSums`).
    series : bool
        True (default): keep every time series. False: keep only the floor accelerations (and
        t, chainage, speed, accel); with ``load_grid`` that is all a route assessment needs,
        and a run's memory then grows with its floor samples only.
    integrator : {"rk4", "rk2", "ab2"}
        Classical Runge-Kutta (default; four right-hand sides a step), the explicit midpoint
        rule (two) or the two-step Adams-Bashforth rule (one; :func:`models.multibody.integrate`);
        see ``bench/train.py`` for their accuracy against RK4.
    hold_at_rest : bool
        False (default): integrate every step. True: while the train stands (nose chainage and
        acceleration unchanged) and the state has come to rest (every velocity below
        :data:`REST_VELOCITY`, every acceleration below :data:`REST_ACCELERATION`), hold the
        state instead of integrating it, until the train moves again; the stored steps repeat
        the outputs at rest. A route's trip stands a third of its time; this skips most of it.

    Returns
    -------
    TrainResult

    Notes
    -----
    Starts at rest in static equilibrium on a flat road at elevation 0 (as the quarter car).
    Integration: RK4 (or, with ``integrator="rk2"``, the explicit midpoint rule, with "ab2"
    Adams-Bashforth 2) at ``dt``
    with the controller sampled and held, index-1 joint constraints with Baumgarte
    stabilisation (:func:`models.multibody.integrate`).
    """
    if not isinstance(params, TrainParams):
        raise ValueError(f"params must be a TrainParams, got {type(params).__name__}")
    code = strategy_code(strategy)
    dt, output_every, trajectory, knots = _checked_run(trajectory, dt, output_every, load_grid)
    ctrl = controller_options(options)
    hold = ctrl.hold_steps(dt)
    tracks, x0, dx, nn = _tracks(road_left, road_right)
    params, u, gain, cp = _law_system(params, law_params, ctrl, wheel_delays)
    grid = load_grid
    given = knots is None  # the steps' values given per step (else evaluated from knots)
    out = mb.run(cp, code, tracks, x0, dx, nn, trajectory.chainage if given else None,
                 trajectory.accel if given else None, dt, hold,
                 ctrl.damper_time_constant_s, u, gain, output_every, series=bool(series),
                 method=integrator,
                 **_kernel_options(ctrl, dt, trajectory, knots, grid, hold_at_rest))
    return _result(out, STRATEGIES[code], params, cp, dt, output_every, trajectory, knots,
                   grid, series)


def simulate_lanes(params: TrainParams, strategies, road_left, road_right, trajectory,
                   dt: float, *, output_every: int = 1, wheel_delays: bool = True,
                   law_params=None, load_grid: LoadGrid | None = None,
                   hold_at_rest: bool = False, **options) -> list[TrainResult]:
    """Simulate several strategies over one trip together; one result per strategy.

    What :func:`simulate` returns with ``series=False`` and ``integrator="ab2"`` for each of
    ``strategies``, to the bit, in one pass over the trip: the runs are lanes of
    :func:`models.batch.integrate_lanes` (:data:`models.batch.LANES` at a time), which
    computes the trip's road, steps and cells once for all of them and each right-hand side
    on vector rows of the lanes (``bench/train.py``: the route's strategies 1.5-1.8 times
    faster than one after another).

    Parameters
    ----------
    strategies : sequence of str
        One run per entry (a strategy may appear more than once, e.g. with other
        ``law_params``).
    law_params : sequence of (models.control.LawParams or None), optional
        One per strategy (None: the train's own).
    Others as :func:`simulate` (controller ``options`` are shared by all runs).
    """
    from models import batch

    if not isinstance(params, TrainParams):
        raise ValueError(f"params must be a TrainParams, got {type(params).__name__}")
    strategies = list(strategies)
    if not strategies:
        raise ValueError("simulate_lanes needs at least one strategy")
    codes = [strategy_code(s) for s in strategies]
    lps = [None] * len(strategies) if law_params is None else list(law_params)
    if len(lps) != len(strategies):
        raise ValueError(f"law_params: one per strategy ({len(strategies)}), got {len(lps)}")
    dt, output_every, trajectory, knots = _checked_run(trajectory, dt, output_every, load_grid)
    ctrl = controller_options(options)
    tracks, x0, dx, nn = _tracks(road_left, road_right)
    grid = load_grid
    given = knots is None
    # whole groups of LANES runs; a remainder too small to fill a group's cost runs alone
    n_lanes = len(codes) // batch.LANES * batch.LANES
    if len(codes) - n_lanes >= batch.MIN_GROUP:
        n_lanes = len(codes)
    alone = [simulate(params, strategies[k], road_left, road_right, trajectory, dt,
                      output_every=output_every, wheel_delays=wheel_delays,
                      law_params=lps[k], load_grid=load_grid, series=False, integrator="ab2",
                      hold_at_rest=hold_at_rest, **options)
             for k in range(n_lanes, len(codes))]
    if not n_lanes:
        return alone
    codes = codes[:n_lanes]
    runs = [_law_system(params, lp, ctrl, wheel_delays) for lp in lps[:n_lanes]]
    outs = batch.run_lanes(
        [r[3] for r in runs], codes, tracks, x0, dx, nn,
        trajectory.chainage if given else None, trajectory.accel if given else None, dt,
        ctrl.hold_steps(dt), ctrl.damper_time_constant_s, [r[1] for r in runs],
        [r[2] for r in runs], output_every,
        **_kernel_options(ctrl, dt, trajectory, knots, grid, hold_at_rest))
    return [_result(out, STRATEGIES[c], r[0], r[3], dt, output_every, trajectory, knots, grid,
                    False) for out, c, r in zip(outs, codes, runs)] + alone


def _kernel_options(ctrl, dt: float, trajectory, knots, grid, hold_at_rest: bool) -> dict:
    """The keyword arguments that both kernels (:func:`models.multibody.run`,
    :func:`models.batch.run_lanes`) take alike: dwell, the steps' speeds and the load grid's
    cells and segments, the hold at rest, the knots."""
    given = knots is None
    return dict(dwell_steps=ctrl.dwell_steps(dt),
                speed=trajectory.speed if grid is not None and given else None,
                cell_dx=grid.cell_m if grid is not None else 0.0,
                n_cells=grid.n_cells if grid is not None else 0,
                segments=grid.segments if grid is not None else None,
                rest=(REST_VELOCITY, REST_ACCELERATION) if hold_at_rest else None,
                knots=knots)


def _checked_run(trajectory, dt, output_every, load_grid):
    """The checked (dt, output_every, trajectory at dt or None, knots or None) of a run."""
    dt = check_dt(dt)
    if not isinstance(trajectory, Trajectory | KnotTrajectory):
        raise ValueError(f"trajectory must be a models.train.Trajectory or KnotTrajectory, got "
                         f"{type(trajectory).__name__}")
    if int(output_every) != output_every or output_every < 1:
        raise ValueError(f"output_every must be a whole number >= 1, got {output_every!r}")
    if load_grid is not None and not isinstance(load_grid, LoadGrid):
        raise ValueError(f"load_grid must be a models.train.LoadGrid, got "
                         f"{type(load_grid).__name__}")
    knots = None
    if isinstance(trajectory, KnotTrajectory):
        knots = trajectory.with_dt(dt).knots()
    elif not math.isclose(trajectory.dt, dt, rel_tol=1e-9):
        trajectory = trajectory.resample(dt)
    return dt, int(output_every), trajectory, knots


def _law_system(params: TrainParams, law_params, ctrl, wheel_delays: bool):
    """(params, u, gain, compiled system) of a run with ``law_params`` (or the train's)."""
    gain = params.c_max if ctrl.mixed_gain is None else float(ctrl.mixed_gain)
    u = ctrl.mixed_weight
    thresholds = (None, None)
    if law_params is not None and law_params.given():
        lp = law_params.given()
        lo = lp.get("c_min", params.c_min)
        hi = lp.get("c_max", params.c_max)
        if lo < params.c_min - 1e-9 or hi > params.c_max + 1e-9:
            raise ValueError(f"law_params range [{lo:g}, {hi:g}] N s/m lies outside the "
                             f"damper's physical range [{params.c_min:g}, {params.c_max:g}]")
        c_passive, c_min, c_max, b1, b2, u, gain = law_params.resolve(
            params.c_passive, params.c_min, params.c_max, math.nan, math.nan, u, gain)
        params = dataclasses.replace(params, c_passive=c_passive, c_min=c_min, c_max=c_max)
        thresholds = (lp.get("b1"), lp.get("b2"))
    cp = params.system(wheel_delays=wheel_delays, thresholds=thresholds).compile(G)
    return params, u, gain, cp


def _result(out: dict, strategy: str, params: TrainParams, cp, dt: float, output_every: int,
            trajectory, knots, grid, series: bool) -> TrainResult:
    """The :class:`TrainResult` of a kernel's outputs (:func:`models.multibody.run`'s dict)."""
    sums = None if grid is None else LoadSums(
        grid, out["cell_d"], out["cell_f"], out["cell_s"], out["seg_d"], out["seg_f2"],
        out["seg_max"])
    nb = 3 * params.n_cars
    sl = slice(None, None, output_every)
    if knots is None:
        t_out, x_out, v_out, a_out = (np.ascontiguousarray(a[sl]) for a in (
            trajectory.t, trajectory.chainage, trajectory.speed, trajectory.accel))
    else:  # the stored steps' values (rows), as the kernel evaluated them; times as _resample's
        t_out = knots.t0 + dt * np.arange(0, knots.n_steps, output_every)
        x_out, v_out, a_out = out["traj"]
    return TrainResult(
        strategy=strategy, params=params, dt=dt, output_every=output_every,
        t=t_out, chainage=x_out, speed=v_out, accel=a_out, wheel_names=params.wheel_names,
        wheel_offset_m=cp.ty_off.copy(), static_wheel_load=cp.statics.tyre_load.copy(),
        tyre_force_dynamic=out["tyre"], wheel_displacement=out["q"][nb:],
        wheel_acceleration=out["acc"][nb:], floor_point_names=params.floor_point_names,
        floor_acceleration=out["sensor"], body_motion_names=params.body_motion_names,
        body_displacement=out["q"][:nb], body_acceleration=out["acc"][:nb],
        damping=out["c"], joint_names=params.joint_names,
        static_joint_force=cp.statics.joint_force.copy(), joint_force_dynamic=out["joint"],
        switches=out["switches"], lift_offs=out["lift_offs"], samples_off_road=out["off_road"],
        constraint_drift_m=out["drift"], constraint_drift_velocity_m_s=out["drift_velocity"],
        load_sums=sums, series=bool(series))


# --- linear analyses ------------------------------------------------------------------------

@dataclass(frozen=True)
class TrainModes(Mapping):
    """Modes of the passive train: a mapping name -> natural frequency [Hz], plus details.

    Names are unique: each mode takes the motion pattern with the largest share of its kinetic
    energy (``car<i>.bounce|pitch|roll``, ``car<i>.axle<j>.hop`` for the two wheels of an axle in
    phase, ``.tramp`` in anti-phase), patterns assigned one-to-one (Hungarian assignment).

    Attributes
    ----------
    names : tuple of str
    frequency_hz : ndarray
        Undamped natural frequency [Hz].
    damping_ratio : ndarray
        [-].
    participation : ndarray
        Share of the named pattern in the mode's kinetic energy [-].
    description : tuple of str
        The patterns holding at least 10 % of the energy, with their shares.
    shapes : ndarray
        Complex shapes over the model coordinates (coordinates x modes).
    coordinate_names : tuple of str
    """

    names: tuple[str, ...]
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    participation: np.ndarray
    description: tuple[str, ...]
    shapes: np.ndarray = field(repr=False)
    coordinate_names: tuple[str, ...] = field(repr=False)

    def __getitem__(self, name: str) -> float:
        try:
            return float(self.frequency_hz[self.names.index(name)])
        except ValueError:
            raise KeyError(name) from None

    def __iter__(self):
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def to_frame(self):
        import pandas as pd

        return pd.DataFrame({"mode": self.names, "frequency_hz": self.frequency_hz,
                             "damping_ratio": self.damping_ratio,
                             "participation": self.participation,
                             "description": self.description})

    def to_markdown(self) -> str:
        lines = ["| mode | f [Hz] | zeta [-] | energy share of the named pattern | patterns >= 10 % |",
                 "|---|---|---|---|---|"]
        for n, f, z, p, d in zip(self.names, self.frequency_hz, self.damping_ratio,
                                 self.participation, self.description):
            lines.append(f"| {n} | {f:.3f} | {z:.3f} | {p:.2f} | {d} |")
        return "\n".join(lines)


def modes(params: TrainParams, damper_c: float | None = None) -> TrainModes:
    """Natural frequencies [Hz], damping ratios and names of the passive train's modes.

    ``damper_c`` [N s/m]: damping of every damper (default ``params.c_passive``). Joints are
    eliminated exactly (null space of the constraint Jacobian); see
    :meth:`models.multibody.MultibodySystem.modal`.
    """
    from scipy.optimize import linear_sum_assignment

    system = params.system()
    md = system.modal(None if damper_c is None else damper_c)
    nb = 3 * params.n_cars
    mass = system.mass_vector
    shapes = md.shapes
    # energy in patterns: body coordinates; per axle, wheels in phase (hop) and anti-phase (tramp)
    pats, rows = [], []
    e_body = mass[:nb, None] * np.abs(shapes[:nb]) ** 2
    for i, nm in enumerate(params.body_motion_names):
        pats.append(nm)
        rows.append(e_body[i])
    for ci, c in enumerate(params.cars):
        for a in range(2):
            li = nb + 4 * ci + 2 * a
            ml = mass[li]
            s_l, s_r = shapes[li], shapes[li + 1]
            pats.append(f"{c.name}.{AXLES[a]}.hop")
            rows.append(ml * np.abs(s_l + s_r) ** 2 / 2)
            pats.append(f"{c.name}.{AXLES[a]}.tramp")
            rows.append(ml * np.abs(s_l - s_r) ** 2 / 2)
    energy = np.array(rows)
    energy = energy / energy.sum(axis=0)
    mi, pj = linear_sum_assignment(-energy.T)
    names = [""] * shapes.shape[1]
    part = np.zeros(shapes.shape[1])
    for m_, p_ in zip(mi, pj):
        names[m_] = pats[p_]
        part[m_] = energy[p_, m_]
    for m_ in range(len(names)):  # more modes than patterns cannot happen; guard anyway
        if not names[m_]:
            names[m_] = f"mode{m_ + 1}"
    desc = []
    for m_ in range(shapes.shape[1]):
        order = np.argsort(-energy[:, m_])
        desc.append(" + ".join(f"{pats[p]} {energy[p, m_]:.2f}" for p in order
                               if energy[p, m_] >= 0.10))
    return TrainModes(names=tuple(names), frequency_hz=md.frequency_hz,
                      damping_ratio=md.damping_ratio, participation=part,
                      description=tuple(desc), shapes=shapes,
                      coordinate_names=system.coordinate_names)


@dataclass(frozen=True)
class TrainFrequencyResponse:
    """Passive steady-state response to a harmonic road on each track, with wheelbase delays.

    For the left (index 0) or right (index 1) track elevation ``exp(j w t)`` at the nose
    chainage, each wheel on that track sees it delayed by ``offset / speed``. Arrays are
    frequencies x outputs x 2 tracks, complex.

    Attributes
    ----------
    frequency_hz : ndarray
    tyre_force : ndarray
        Dynamic tyre force per wheel [N per m of road].
    floor_acceleration : ndarray
        [m/s^2 per m].
    body_displacement : ndarray
        [m or rad per m] of the body coordinates.
    wheel_displacement : ndarray
        [m per m].
    """

    frequency_hz: np.ndarray
    tyre_force: np.ndarray
    floor_acceleration: np.ndarray
    body_displacement: np.ndarray
    wheel_displacement: np.ndarray


def frequency_response(params: TrainParams, frequency_hz, speed_m_s: float,
                       wheel_delays: bool = True) -> TrainFrequencyResponse:
    """Exact steady-state response of the passive linear train (no lift-off) [see the class]."""
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    if wheel_delays and not (speed_m_s > 0):
        raise ValueError(f"speed_m_s must be > 0 with wheel delays, got {speed_m_s!r}")
    system = params.system(wheel_delays=wheel_delays)
    h = system.frequency_response(f)  # freq x coords x tyres
    nt = len(system.tyres)
    u = np.zeros((f.size, nt, 2), dtype=complex)
    for ti, t in enumerate(system.tyres):
        delay = t.offset_m / speed_m_s if wheel_delays else 0.0
        u[:, ti, t.track] = np.exp(-2j * np.pi * f * delay)
    q = np.einsum("fct,ftk->fck", h, u)
    rows = np.array([system.point_row(t.point) for t in system.tyres])
    z_w = np.einsum("tc,fck->ftk", rows, q)
    kt = np.array([t.k for t in system.tyres])
    tyre = kt[None, :, None] * (u - z_w)
    srows = np.array([system.point_row(s.point) for s in system.sensors])
    w2 = (2 * np.pi * f) ** 2
    floor = -w2[:, None, None] * np.einsum("sc,fck->fsk", srows, q)
    nb = 3 * params.n_cars
    return TrainFrequencyResponse(frequency_hz=f, tyre_force=tyre, floor_acceleration=floor,
                                  body_displacement=q[:, :nb], wheel_displacement=q[:, nb:])


__all__ = [
    "TrainParams", "CarParams", "Trajectory", "TrainResult", "TrainStatics", "TrainModes",
    "TrainFrequencyResponse", "box_inertia", "constant_speed", "constant_accel", "simulate",
    "statics", "modes", "frequency_response",
]
