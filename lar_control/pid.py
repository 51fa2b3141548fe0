"""The PID winch law of Eq. 4.6 (thesis Section 4.1, after Nahon 1999), one instance per tether.

Eq. 4.5 defines the desired and actual winch-to-CP distances L_d = |p_d - w|, L = |p - w|, and
Eq. 4.6 commands the unstretched length of the tether's lowermost segment:

    l_u1 = l_u10 - k_d (dL_d/dt - dL/dt) - k_p (L_d - L) - k_i int (L_d - L) dt      (as printed)

As printed the correction has the sign of positive feedback: when the CP is too far from winch i
(L > L_d) it would pay out tether i. We apply it with the opposite sign, l_u1 = l_u10 + k_d (...)
+ k_p (...) + k_i int (...), which reels in when L > L_d; test_control checks that the printed
sign diverges and this one converges.

The law runs at a fixed period (a discrete controller, as a winch-controller node would): the
rates are backward differences, the integral is a rectangle sum. The gains are ramped from zero
over ``gain_ramp_time`` after ``start_delay`` (thesis Section 4.3.3). The command sent to the
simulator is the tether's total unstretched length (l_u1 plus its other segments, unchanged).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GainSchedule:
    kd: float  # [s]
    kp: float
    ki: float  # [1/s]
    start_delay: float  # [s]
    ramp_time: float  # [s]

    def factor(self, t: float) -> float:
        if t < self.start_delay:
            return 0.0
        if self.ramp_time <= 0:
            return 1.0
        return min(1.0, (t - self.start_delay) / self.ramp_time)

    @classmethod
    def from_scenario(cls, ctrl) -> "GainSchedule":
        return cls(ctrl.kd, ctrl.kp, ctrl.ki, ctrl.start_delay, ctrl.gain_ramp_time)


class WinchPID:
    """Eq. 4.6 for one winch. ``update(t, cp, cp_desired)`` returns the total length command."""

    def __init__(self, winch_position, initial_length: float, gains: GainSchedule, period: float):
        self.winch = np.asarray(winch_position, dtype=float)
        self.initial_length = float(initial_length)
        self.gains = gains
        self.period = float(period)
        self.integral = 0.0
        self._prev_error = None

    def error(self, cp, cp_desired) -> float:
        """L_d - L (Eq. 4.5): positive when the CP is closer to the winch than desired."""
        L_d = math.sqrt(float(np.sum((np.asarray(cp_desired) - self.winch) ** 2)))
        L = math.sqrt(float(np.sum((np.asarray(cp) - self.winch) ** 2)))
        return L_d - L

    def gains_at(self, t: float, cp) -> tuple[float, float, float]:
        f = self.gains.factor(t)
        return f * self.gains.kd, f * self.gains.kp, f * self.gains.ki

    def update(self, t: float, cp, cp_desired) -> float:
        e = self.error(cp, cp_desired)
        de = 0.0 if self._prev_error is None else (e - self._prev_error) / self.period
        self._prev_error = e
        if t >= self.gains.start_delay:
            self.integral += e * self.period
        kd, kp, ki = self.gains_at(t, cp)
        return self.initial_length + kd * de + kp * e + ki * self.integral


class ScheduledPID(WinchPID):
    """Per-winch gains scheduled on the tether's geometry, as the thesis' Section 6.2 proposes.

    A tether's axial stiffness is EA / L: a long tether is softer and needs a larger length
    correction for the same CP error. The proportional and integral gains are therefore scaled by
    L_d / L_ref, where L_ref is the mean desired winch-to-CP distance over all winches, so that
    every winch contributes a similar force correction per metre of error.
    """

    def __init__(self, winch_position, initial_length, gains, period, reference_distance: float):
        super().__init__(winch_position, initial_length, gains, period)
        self.reference_distance = float(reference_distance)

    def gains_at(self, t, cp):
        kd, kp, ki = super().gains_at(t, cp)
        s = float(np.linalg.norm(np.asarray(cp) - self.winch)) / self.reference_distance
        return kd * s, kp * s, ki * s


def make_controller(law: str, winch_positions, index: int, initial_length: float,
                    gains: GainSchedule, period: float, cp_desired):
    if law == "pid":
        return WinchPID(winch_positions[index], initial_length, gains, period)
    if law == "scheduled":
        ref = float(np.mean(np.linalg.norm(np.asarray(winch_positions) - cp_desired, axis=1)))
        return ScheduledPID(winch_positions[index], initial_length, gains, period, ref)
    raise ValueError(f"unknown controller law {law!r}")
