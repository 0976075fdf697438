"""Quarter-car simulation with a semi-active damper (paper eqs 29-31 with eqs 32-45).

Fixed-step classical Runge-Kutta (RK4) compiled with numba, with the controller sampled and held
as a real damper controller is (:class:`models.control.ControllerOptions`). Between controller
samples the damping is constant, so the model is a smooth ODE on each step and RK4 is accurate to
O(dt^4) (about 1e-9 relative at 1 kHz for the 4.5 Hz wheel mode); lift-off (tyre force clamped at
zero) is the only non-smooth term and is rare on roads of class A-C.

The road elevation under the tyre is given at every integration step; inside a step it is taken
as linear between samples (first-order hold).

State: body displacement z2, body velocity z2', wheel displacement z1, wheel velocity z1',
measured from static equilibrium, positive up [m, m/s].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from models.control import ControllerOptions, LawParams, damping_law, strategy_code
from models.vehicle import QuarterCar, switching_thresholds


@numba.njit(cache=True, inline="always")
def _deriv(z2, v2, z1, v1, c, q, m2, m1, k, kt, w_static):
    f_susp = k * (z2 - z1) + c * (v2 - v1)
    f_tyre = kt * (q - z1)
    if f_tyre < -w_static:
        f_tyre = -w_static
    return v2, -f_susp / m2, v1, (f_susp + f_tyre) / m1


@numba.njit(cache=True)
def _integrate(code, road, dt, m2, m1, k, kt, c_passive, c_min, c_max, b1, b2, u, gain,
               hold, tau, out, dwell=0):
    """RK4 over all samples of ``road``; fills ``out`` (8 x n) and returns (switches, lift-offs).

    ``dwell``: minimum integration steps between two switches of the command (0: none); a
    switch asked for sooner is not made, the command is held.

    Rows of ``out``: z2, z1, z2', z1', z2'', z1'', dynamic tyre force, applied damping.
    """
    n = road.shape[0]
    w_static = (m1 + m2) * 9.81
    z2 = 0.0
    v2 = 0.0
    z1 = 0.0
    v1 = 0.0
    a2_meas = 0.0
    a1_meas = 0.0
    c_cmd = damping_law(code, 0.0, 0.0, 0.0, 0.0, c_passive, c_min, c_max, b1, b2, u, gain)
    c_act = c_cmd
    switch_level = 0.5 * (c_max - c_min)
    switches = 0
    last_switch = -(2 ** 62)
    lift_offs = 0
    in_air = False
    lag = 1.0 - np.exp(-dt / tau) if tau > 0.0 else 1.0
    for i in range(n):
        q0 = road[i]
        if i % hold == 0:
            # controller sample: velocities now, accelerations measured at the previous sample
            c_new = damping_law(code, v2, v1, a2_meas, a1_meas, c_passive, c_min, c_max,
                                b1, b2, u, gain)
            if switch_level > 0.0 and abs(c_new - c_cmd) > switch_level:
                if dwell > 0 and i - last_switch < dwell:
                    c_new = c_cmd  # the valve has not dwelt long enough: hold
                else:
                    switches += 1
                    last_switch = i
            c_cmd = c_new
            # what the accelerometers read now (force of the damping in force until now)
            _, a2_meas, _, a1_meas = _deriv(z2, v2, z1, v1, c_act, q0, m2, m1, k, kt, w_static)
        if tau > 0.0:
            c_act = c_act + (c_cmd - c_act) * lag
        else:
            c_act = c_cmd
        d1z2, d1v2, d1z1, d1v1 = _deriv(z2, v2, z1, v1, c_act, q0, m2, m1, k, kt, w_static)
        out[0, i] = z2
        out[1, i] = z1
        out[2, i] = v2
        out[3, i] = v1
        out[4, i] = d1v2
        out[5, i] = d1v1
        f_tyre = kt * (q0 - z1)
        if f_tyre <= -w_static:
            f_tyre = -w_static
            if not in_air:
                lift_offs += 1
            in_air = True
        else:
            in_air = False
        out[6, i] = f_tyre
        out[7, i] = c_act
        if i == n - 1:
            break
        q1 = road[i + 1]
        qm = 0.5 * (q0 + q1)
        h2 = 0.5 * dt
        d2z2, d2v2, d2z1, d2v1 = _deriv(z2 + h2 * d1z2, v2 + h2 * d1v2, z1 + h2 * d1z1,
                                        v1 + h2 * d1v1, c_act, qm, m2, m1, k, kt, w_static)
        d3z2, d3v2, d3z1, d3v1 = _deriv(z2 + h2 * d2z2, v2 + h2 * d2v2, z1 + h2 * d2z1,
                                        v1 + h2 * d2v1, c_act, qm, m2, m1, k, kt, w_static)
        d4z2, d4v2, d4z1, d4v1 = _deriv(z2 + dt * d3z2, v2 + dt * d3v2, z1 + dt * d3z1,
                                        v1 + dt * d3v1, c_act, q1, m2, m1, k, kt, w_static)
        s6 = dt / 6.0
        z2 += s6 * (d1z2 + 2.0 * d2z2 + 2.0 * d3z2 + d4z2)
        v2 += s6 * (d1v2 + 2.0 * d2v2 + 2.0 * d3v2 + d4v2)
        z1 += s6 * (d1z1 + 2.0 * d2z1 + 2.0 * d3z1 + d4z1)
        v1 += s6 * (d1v1 + 2.0 * d2v1 + 2.0 * d3v1 + d4v1)
    return switches, lift_offs


@dataclass(frozen=True)
class QuarterCarResult:
    """One quarter-car simulation.

    Attributes
    ----------
    strategy : str
    car : QuarterCar
    dt : float
        Integration step [s].
    t : ndarray
        Time [s].
    body_displacement, wheel_displacement : ndarray
        z2, z1 from static equilibrium [m].
    body_velocity, wheel_velocity : ndarray
        [m/s].
    body_acceleration, wheel_acceleration : ndarray
        [m/s^2].
    tyre_force_dynamic : ndarray
        Tyre force minus the static load [N], positive when the tyre presses harder than static;
        never below minus the static load (lift-off clamp).
    damping : ndarray
        Damping coefficient applied [N s/m].
    switches : int
        Controller samples at which the command moved by more than half the range c_max - c_min.
    lift_offs : int
        Times the tyre left the road.
    """

    strategy: str
    car: QuarterCar
    dt: float
    t: np.ndarray = field(repr=False)
    body_displacement: np.ndarray = field(repr=False)
    wheel_displacement: np.ndarray = field(repr=False)
    body_velocity: np.ndarray = field(repr=False)
    wheel_velocity: np.ndarray = field(repr=False)
    body_acceleration: np.ndarray = field(repr=False)
    wheel_acceleration: np.ndarray = field(repr=False)
    tyre_force_dynamic: np.ndarray = field(repr=False)
    damping: np.ndarray = field(repr=False)
    switches: int = 0
    lift_offs: int = 0

    @property
    def duration_s(self) -> float:
        """Simulated time [s]."""
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    @property
    def switches_per_second(self) -> float:
        """Switching rate [1/s]: chattering shows here."""
        return self.switches / self.duration_s if self.duration_s > 0 else 0.0

    def summary(self, skip_s: float = 0.0) -> dict[str, float]:
        """Rms values after ``skip_s`` seconds of transient [SI units]."""
        sel = self.t >= self.t[0] + skip_s

        def rms(x):
            return float(np.sqrt(np.mean(x[sel] ** 2)))

        return {
            "rms_body_acceleration_m_s2": rms(self.body_acceleration),
            "rms_wheel_acceleration_m_s2": rms(self.wheel_acceleration),
            "rms_tyre_force_dynamic_n": rms(self.tyre_force_dynamic),
            "rms_suspension_travel_m": rms(self.body_displacement - self.wheel_displacement),
            "rms_body_displacement_m": rms(self.body_displacement),
            "mean_damping_n_s_m": float(np.mean(self.damping[sel])),
            "dlc": rms(self.tyre_force_dynamic) / self.car.static_tyre_load,
            "switches_per_s": self.switches_per_second,
            "lift_offs": float(self.lift_offs),
        }

    def to_frame(self):
        """The time series as a pandas DataFrame, one row per sample, SI units in the names."""
        import pandas as pd

        return pd.DataFrame({
            "time_s": self.t,
            "body_displacement_m": self.body_displacement,
            "wheel_displacement_m": self.wheel_displacement,
            "body_velocity_m_s": self.body_velocity,
            "wheel_velocity_m_s": self.wheel_velocity,
            "body_acceleration_m_s2": self.body_acceleration,
            "wheel_acceleration_m_s2": self.wheel_acceleration,
            "tyre_force_dynamic_n": self.tyre_force_dynamic,
            "damping_n_s_m": self.damping,
        })


_OPTION_NAMES = ("sample_rate_hz", "damper_time_constant_s", "mixed_weight", "mixed_gain",
                 "min_dwell_s")


def controller_options(options: dict) -> ControllerOptions:
    """Build :class:`ControllerOptions` from keyword options; ``controller=`` passes one whole.

    Raises TypeError for an unknown keyword, naming it and the allowed ones.
    """
    options = dict(options)
    ctrl = options.pop("controller", None)
    unknown = sorted(set(options) - set(_OPTION_NAMES))
    if unknown:
        raise TypeError(f"unknown option(s) {', '.join(unknown)}; allowed: controller, "
                        + ", ".join(_OPTION_NAMES))
    if ctrl is not None:
        if options:
            raise TypeError("give either controller= or individual controller options, not both")
        if not isinstance(ctrl, ControllerOptions):
            raise TypeError(f"controller must be a ControllerOptions, got {type(ctrl).__name__}")
        return ctrl
    return ControllerOptions(**options)


def check_dt(dt) -> float:
    """Validate an integration step [s]."""
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}") from None
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0 s, got {dt!r}")
    return dt


def check_signal(name: str, x, min_len: int = 2) -> np.ndarray:
    """A finite 1-D float array, or ValueError naming ``name`` and the first bad index."""
    a = np.ascontiguousarray(np.asarray(x, dtype=float))
    if a.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {a.shape}")
    if a.size < min_len:
        raise ValueError(f"{name} needs at least {min_len} samples, got {a.size}")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{name} must be finite; sample {i} is {a[i]!r}")
    return a


def simulate(car: QuarterCar, strategy: str, road_z, dt: float, *,
             law_params: LawParams | None = None, **options) -> QuarterCarResult:
    """Simulate a quarter car with damper strategy ``strategy`` over a road input.

    Parameters
    ----------
    car : QuarterCar
    strategy : str
        One of :data:`models.control.STRATEGIES`.
    road_z : array_like
        Road elevation under the tyre [m], sampled every ``dt`` seconds from t = 0.
    dt : float
        Integration step and road sample interval [s] (1e-3 s is usual).
    **options
        Controller options (:class:`models.control.ControllerOptions` fields:
        ``sample_rate_hz``, ``damper_time_constant_s``, ``mixed_weight``, ``mixed_gain``), or
        ``controller=ControllerOptions(...)``.
    law_params : models.control.LawParams, optional
        The law's own parameters (tuned per route) over the car's values and the controller's
        u and gain; None (default) keeps those.

    Returns
    -------
    QuarterCarResult

    Notes
    -----
    Equations of motion (eqs 29-31, static equilibrium removed)::

        m2 z2'' = -k (z2 - z1) - c (z2' - z1')
        m1 z1'' =  k (z2 - z1) + c (z2' - z1') + max(kt (q - z1), -(m1 + m2) g)

    with c from the strategy (eqs 32-45) sampled and held. The thresholds b1 = 2 pi w4 and
    b2 = 2 pi w1 are derived from ``car`` (:func:`models.vehicle.switching_thresholds`).
    The system starts at rest in static equilibrium.
    """
    if not isinstance(car, QuarterCar):
        raise ValueError(f"car must be a QuarterCar, got {type(car).__name__}")
    code = strategy_code(strategy)
    dt = check_dt(dt)
    road = check_signal("road_z", road_z)
    ctrl = controller_options(options)
    hold = ctrl.hold_steps(dt)
    b1, b2 = switching_thresholds(car)
    gain = car.c_max if ctrl.mixed_gain is None else float(ctrl.mixed_gain)
    c_passive, c_min, c_max, b1, b2, u, gain = (law_params or LawParams()).resolve(
        car.c_passive, car.c_min, car.c_max, b1, b2, ctrl.mixed_weight, gain)
    out = np.empty((8, road.size))
    switches, lift_offs = _integrate(
        code, road, dt, car.m_sprung, car.m_unsprung, car.k_suspension, car.k_tyre,
        c_passive, c_min, c_max, b1, b2, u, gain, hold,
        ctrl.damper_time_constant_s, out, ctrl.dwell_steps(dt))
    return QuarterCarResult(
        strategy=strategy.strip().lower(), car=car, dt=dt, t=np.arange(road.size) * dt,
        body_displacement=out[0], wheel_displacement=out[1], body_velocity=out[2],
        wheel_velocity=out[3], body_acceleration=out[4], wheel_acceleration=out[5],
        tyre_force_dynamic=out[6], damping=out[7], switches=int(switches),
        lift_offs=int(lift_offs))


def simulate_on_profile(car: QuarterCar, strategy: str, road_profile, speed_m_s: float,
                        dt: float = 1e-3, duration_s: float | None = None,
                        **options) -> QuarterCarResult:
    """Run :func:`simulate` at constant speed over a :func:`models.road.profile` result.

    Parameters
    ----------
    road_profile : models.road.RoadProfile
        Uses its ``chainage`` [m] and ``elevation`` [m] (the left track of a two-track profile).
    speed_m_s : float
        Constant speed [m/s].
    dt : float
        Step [s].
    duration_s : float, optional
        Simulated time [s]; default: the time to cover the profile.
    """
    if not (np.isfinite(speed_m_s) and speed_m_s > 0):
        raise ValueError(f"speed_m_s must be > 0, got {speed_m_s!r}")
    x = np.asarray(road_profile.chainage, dtype=float)
    z = np.asarray(road_profile.elevation, dtype=float)
    length = x[-1] - x[0]
    if duration_s is None:
        duration_s = length / speed_m_s
    n = int(np.floor(duration_s / dt)) + 1
    xs = x[0] + speed_m_s * dt * np.arange(n)
    if xs[-1] > x[-1] + 1e-9:
        raise ValueError(f"duration_s={duration_s!r} at {speed_m_s} m/s runs past the profile "
                         f"end ({length:.1f} m)")
    return simulate(car, strategy, np.interp(xs, x, z), dt, **options)
