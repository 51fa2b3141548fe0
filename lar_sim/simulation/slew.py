"""The setpoint path between two pointings: along the great circle of the focal sphere, with a
rest-to-rest trapezoidal angular-rate profile (``pointing.slew_rate_deg_s``,
``pointing.slew_acceleration_deg_s2``). Not in the thesis, which studies fixed pointings; a
smooth path keeps each tether's length change within its winch's rate."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np


def slerp(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """Great-circle interpolation between two points (radius interpolated linearly)."""
    ra, rb = np.linalg.norm(a), np.linalg.norm(b)
    ua, ub = a / ra, b / rb
    omega = math.acos(max(-1.0, min(1.0, float(ua @ ub))))
    if omega < 1e-12:
        u = ua
    else:
        u = (math.sin((1 - s) * omega) * ua + math.sin(s * omega) * ub) / math.sin(omega)
    return (ra + (rb - ra) * s) * u


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """[rad] between two directions from the reflector centre."""
    c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.acos(max(-1.0, min(1.0, c)))


def trapezoid_duration(angle: float, rate: float, accel: float) -> float:
    """Time to slew ``angle`` with a trapezoidal (or triangular) rate profile."""
    t_ramp = rate / accel
    if angle <= rate * t_ramp:  # triangular: never reaches the full rate
        return 2.0 * math.sqrt(angle / accel)
    return angle / rate + t_ramp


def trapezoid_angle(t: float, angle: float, rate: float, accel: float) -> float:
    """Angle covered after t seconds of a rest-to-rest trapezoidal slew (clamped to [0, angle])."""
    if t <= 0:
        return 0.0
    T = trapezoid_duration(angle, rate, accel)
    if t >= T:
        return angle
    peak = min(rate, math.sqrt(angle * accel))
    t_ramp = peak / accel
    if t < t_ramp:
        return 0.5 * accel * t * t
    if t > T - t_ramp:
        return angle - 0.5 * accel * (T - t) ** 2
    return 0.5 * peak * t_ramp + peak * (t - t_ramp)


@dataclass(frozen=True)
class SlewPath:
    """One re-pointing: from ``start`` to ``end`` beginning at ``t0`` [s, sim time]."""

    start: np.ndarray
    end: np.ndarray
    t0: float
    rate_deg_s: float
    accel_deg_s2: float

    @cached_property
    def angle_deg(self) -> float:
        """The path's angle [deg] (computed once: every setpoint asks for it)."""
        return math.degrees(angle_between(self.start, self.end))

    @property
    def duration(self) -> float:
        return trapezoid_duration(self.angle_deg, self.rate_deg_s, self.accel_deg_s2)

    def fraction(self, t: float) -> float:
        """How far along the path (0..1) the setpoint is at time t."""
        ang = self.angle_deg
        if ang <= 0:
            return 1.0
        return trapezoid_angle(t - self.t0, ang, self.rate_deg_s, self.accel_deg_s2) / ang

    def at(self, t: float) -> np.ndarray:
        """The setpoint at time t: exactly the start until t0, exactly the end once done."""
        s = self.fraction(t)
        if s >= 1.0:
            return self.end.copy()
        return self.start.copy() if s <= 0.0 else slerp(self.start, self.end, s)
