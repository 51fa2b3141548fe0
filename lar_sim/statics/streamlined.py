"""A streamlined aerostat in the statics (thesis Section 5.4.1).

At equilibrium the aerostat faces into the mean wind with zero roll; only its pitch is unknown.
The thesis takes it from Eq. 5.10, a fit of Table 5.6's dynamics results in the wind speed at
the aerostat (Eq. 5.9). Beyond the thesis, ``moment_balance`` solves the pitch at which the
moment of the aerodynamic loads, the buoyancy and the weight about the leash attachment
vanishes (the leash, attached there, exerts none); the dynamic-model polish (refine) then
balances all three moments of the whole body. ``statics.aerostat_pitch`` chooses.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from lar_sim.errors import StaticsError
from lar_sim.physics import dynamics
from lar_sim.physics.environment import WindField
from lar_sim.physics.geometry import rotation_zyx
from lar_sim.physics.model import SystemModel
from lar_sim.physics.rotations import quat_from_matrix


def eq_5_10(speed: float) -> float:
    """Eq. 5.10: the thesis' steady pitch [deg] at the wind speed U at the aerostat (Eq. 5.9)."""
    return -6.716 - 0.0005833 * speed - 0.01375 * speed ** 2 + 0.0003958 * speed ** 3


def aerostat_node(model: SystemModel):
    """The RigidNode of the streamlined aerostat, and its index among the rigid bodies."""
    for j, rn in enumerate(model.rigid):
        if rn.aero is not None:
            return j, rn
    raise ValueError("the model's aerostat is the sphere")


def heading(model: SystemModel) -> float:
    """Yaw [rad] that points the nose into the mean wind."""
    d = model.mean_wind.direction
    return math.atan2(-d[1], -d[0])


def rotation(model: SystemModel, pitch_deg: float) -> np.ndarray:
    """Body-to-inertial rotation facing the mean wind at a pitch (Z-Y-X set of Chapter 2;
    negative pitch is nose up), zero roll."""
    return rotation_zyx(heading(model), math.radians(pitch_deg), 0.0)


def external_load(model: SystemModel, top: np.ndarray, R: np.ndarray):
    """Inertial force and body-frame moment about the leash attachment of everything but the
    leash acting on the aerostat at rest with its attachment at ``top`` in the mean wind:
    aerodynamics (Eq. 5.12), buoyancy at the centre of buoyancy and weight."""
    _, rn = aerostat_node(model)
    p = rn.aero.leash_attachment
    x = top - R @ p
    rho = float(model.air(x[2]))
    body = dynamics.body_loads(model, np.array([rho, rho]), np.zeros((2, 3)))[1]
    f_aero, m_cm = dynamics.streamlined_loads(model, rn, 0.0, x, np.zeros(3), R, np.zeros(3),
                                              WindField(model.mean_wind), rho)
    F = body + f_aero
    return F, m_cm - np.cross(p, R.T @ F)


def pitch(model: SystemModel, top: np.ndarray) -> float:
    """The equilibrium pitch [deg] with the leash attachment at ``top``: Eq. 5.10, or the root
    of the pitching moment about the attachment (statics.aerostat_pitch)."""
    _, rn = aerostat_node(model)
    if model.scenario.statics.aerostat_pitch == "eq5.10":
        theta = eq_5_10(0.0)
        for _ in range(50):  # the wind at the centre of mass, which the pitch moves a little
            x = top - rotation(model, theta) @ rn.aero.leash_attachment
            theta, last = eq_5_10(float(model.mean_wind.speed_at(x[2]))), theta
            if abs(theta - last) < 1e-12:
                break
        return theta

    def moment(theta_deg):
        return float(external_load(model, top, rotation(model, theta_deg))[1][1])

    lo, hi = -45.0, 30.0
    if moment(lo) * moment(hi) > 0:
        raise StaticsError(f"no pitch in [{lo}, {hi}] deg balances the streamlined aerostat's "
                           "moment about its leash attachment")
    return float(brentq(moment, lo, hi, xtol=1e-10))


def attitude(model: SystemModel, top: np.ndarray) -> np.ndarray:
    """Unit quaternion of the equilibrium attitude (``pitch``) facing the wind."""
    return quat_from_matrix(rotation(model, pitch(model, top)))
