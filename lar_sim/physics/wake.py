"""Vortex shedding from the spherical aerostat: a wake-oscillator model (beyond the thesis).

The thesis' sphere sheds no vortices (Sections 4.2.9 and 6.2 name it as future work), yet a
tethered sphere in steady flow oscillates across it by about two diameters peak to peak
(Govardhan & Williamson 1997) and Lambert's one-third-scale LAR model oscillated sideways at
about 0.2 Hz (Section 5.5). Following Facchinetti, de Langre & Biolley (2004, J. Fluids
Struct. 19, 123-140), the near wake is a van der Pol oscillator q driven by the body's
acceleration, and the fluctuating lift is proportional to it:

    q'' + eps Omega (q^2 - 1) q' + Omega^2 q = (A / D) a_perp,    C_L = (C_L0 / 2) q,

with Omega = 2 pi St U / D the Strouhal frequency at the relative air speed U and a_perp the
body's acceleration across the flow (horizontal, normal to it). The in-line force fluctuates at
twice that frequency (as in Postnikov, Pavlovskaia & Wiercigroch 2017's two-degree-of-freedom
wake oscillators): a second oscillator p at 2 Omega, driven by the in-line acceleration, with
C_D' = (C_D0' / 2) p along the flow. The parameters are config/aerostats/sphere_wake.yaml.

The wake state (q, q', p, p') follows the rigid bodies' states in the state vector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

WAKE_STATES = 4  # q, dq/dt (across the flow), p, dp/dt (along it)
_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class WakeOscillator:
    """Immutable parameters of the wake oscillators of one sphere."""

    diameter: float  # D [m]
    area: float  # frontal area [m^2]
    strouhal: float  # St
    epsilon: float  # van der Pol parameter of the cross-flow wake
    coupling: float  # A of the acceleration coupling
    lift_amplitude: float  # C_L0: the lift coefficient of the wake's limit cycle (q = 2)
    inline_epsilon: float
    inline_coupling: float
    drag_amplitude: float  # C_D0': the in-line coefficient of its limit cycle (p = 2)

    def directions(self, u_rel: np.ndarray):
        """(U, along, across) of the relative air velocity u_rel (3,): its speed, its unit
        vector, and the horizontal unit vector normal to it (up x along)."""
        speed = float(np.sqrt(u_rel @ u_rel))
        if speed < 1e-9:
            return 0.0, np.zeros(3), np.zeros(3)
        along = u_rel / speed
        across = np.array([-along[1], along[0], 0.0])  # _UP x along
        n = math.hypot(across[0], across[1])
        return speed, along, (across / n if n > 1e-9 else np.zeros(3))

    def force(self, u_rel: np.ndarray, rho: float, wake: np.ndarray) -> np.ndarray:
        """The shedding force on the body (3,): lift across the flow and the fluctuating drag
        along it, for the wake state (q, q', p, p')."""
        speed, along, across = self.directions(u_rel)
        q0s = 0.5 * rho * speed * speed * self.area
        return q0s * (0.5 * self.lift_amplitude * wake[0] * across
                      + 0.5 * self.drag_amplitude * wake[2] * along)

    def rate(self, u_rel: np.ndarray, wake: np.ndarray, accel: np.ndarray) -> np.ndarray:
        """d/dt of the wake state for the body's acceleration ``accel`` (3,)."""
        speed, along, across = self.directions(u_rel)
        om = 2.0 * math.pi * self.strouhal * speed / self.diameter
        q, dq, p, dp = wake
        ddq = (-self.epsilon * om * (q * q - 1.0) * dq - om * om * q
               + self.coupling / self.diameter * float(accel @ across))
        om2 = 2.0 * om
        ddp = (-self.inline_epsilon * om2 * (p * p - 1.0) * dp - om2 * om2 * p
               + self.inline_coupling / self.diameter * float(accel @ along))
        return np.array([dq, ddq, dp, ddp])


def initial_state() -> np.ndarray:
    """A small seed: van der Pol's origin is unstable, so the wake grows to its limit cycle."""
    return np.array([0.1, 0.0, 0.1, 0.0])
