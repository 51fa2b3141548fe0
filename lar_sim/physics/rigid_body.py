"""A rigid body with six degrees of freedom: the payload platform of Section 4.3 (Eq. 4.13,
4.14) and the TCOM 71M aerostat of Chapter 5 (Eq. 5.11, 5.12).

State (13 numbers): position of the centre of mass r [m, inertial], attitude as a unit
quaternion q (scalar first; body to inertial), velocity v [m/s, inertial], angular velocity
omega [rad/s, body frame]. Newton's law in the inertial frame, Euler's in the body frame
(Eq. 4.13: M = I omega_dot + omega x I omega), the quaternion kinematics dq/dt = q * (0, omega) / 2.
No Euler angle is integrated, so no attitude is singular; Chapter 2's sets are for output.

Loads are handed in as forces at body-fixed points (tether and leash attachments, each
component's centre of pressure): their moments about the centre of mass are Eq. 4.14,
M = sum r_i x T_i. The added mass is isotropic and the added inertia a body-frame matrix
(enough for a sphere and a disk; the streamlined hull's coupled added mass is its own model).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lar_sim.physics.rotations import matrix_from_quat, quat_rate

STATE_SIZE = 13


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class RigidBody:
    """Immutable parameters of one rigid body; the state lives in a separate array."""

    mass: float  # [kg]
    inertia: np.ndarray  # (3, 3) about the centre of mass, body frame [kg m^2]
    attachments: np.ndarray = field(default_factory=lambda: _frozen(np.zeros((0, 3))))  # (k, 3) body frame [m]
    added_mass: float = 0.0  # [kg], isotropic
    added_inertia: np.ndarray = field(default_factory=lambda: _frozen(np.zeros((3, 3))))

    def __post_init__(self):
        J = np.asarray(self.inertia, float) + np.asarray(self.added_inertia, float)
        if J.shape != (3, 3) or not np.allclose(J, J.T) or np.any(np.linalg.eigvalsh(J) <= 0):
            raise ValueError("a rigid body's inertia must be a symmetric positive-definite 3 x 3")
        object.__setattr__(self, "inertia", _frozen(self.inertia))
        object.__setattr__(self, "added_inertia", _frozen(self.added_inertia))
        object.__setattr__(self, "attachments", _frozen(np.reshape(self.attachments, (-1, 3))))
        object.__setattr__(self, "_J", _frozen(J))
        object.__setattr__(self, "_J_inv", _frozen(np.linalg.inv(J)))

    @property
    def total_mass(self) -> float:
        return self.mass + self.added_mass

    # -- state access ------------------------------------------------------------------------
    @staticmethod
    def state(position, quaternion, velocity=(0, 0, 0), omega=(0, 0, 0)) -> np.ndarray:
        return np.concatenate([np.asarray(position, float), np.asarray(quaternion, float),
                               np.asarray(velocity, float), np.asarray(omega, float)])

    @staticmethod
    def rotation(y: np.ndarray) -> np.ndarray:
        return matrix_from_quat(y[3:7])

    def points(self, y: np.ndarray, body_points: np.ndarray | None = None) -> np.ndarray:
        """Inertial positions of body-fixed points (default: the attachments)."""
        b = self.attachments if body_points is None else np.reshape(body_points, (-1, 3))
        return y[:3] + b @ self.rotation(y).T

    def point_velocities(self, y: np.ndarray, body_points: np.ndarray | None = None) -> np.ndarray:
        """Inertial velocities of body-fixed points: v + R (omega x r_b)."""
        b = self.attachments if body_points is None else np.reshape(body_points, (-1, 3))
        return y[7:10] + np.cross(y[10:13], b) @ self.rotation(y).T

    # -- dynamics ----------------------------------------------------------------------------
    def wrench(self, y: np.ndarray, forces: np.ndarray, body_points: np.ndarray | None = None):
        """Net force (inertial) and moment about the centre of mass (body frame) of inertial
        forces acting at body-fixed points (Eq. 4.14)."""
        b = self.attachments if body_points is None else np.reshape(body_points, (-1, 3))
        f = np.reshape(forces, (-1, 3))
        f_body = f @ self.rotation(y)  # R^T f for each row
        return f.sum(axis=0), np.cross(b, f_body).sum(axis=0)

    def derivative(self, y: np.ndarray, force: np.ndarray, moment_body: np.ndarray) -> np.ndarray:
        """dy/dt for a net inertial force and a body-frame moment about the centre of mass."""
        w = y[10:13]
        dw = self._J_inv @ (moment_body - np.cross(w, self._J @ w))  # Eq. 4.13
        return np.concatenate([y[7:10], quat_rate(y[3:7], w), force / self.total_mass, dw])

    @staticmethod
    def normalized(y: np.ndarray) -> np.ndarray:
        """The state with its quaternion projected back onto the unit sphere (after a step)."""
        out = y.copy()
        out[3:7] /= np.linalg.norm(out[3:7])
        return out

    # -- invariants (for tests and energy checks) --------------------------------------------
    def kinetic_energy(self, y: np.ndarray) -> float:
        w = y[10:13]
        return 0.5 * self.total_mass * float(y[7:10] @ y[7:10]) + 0.5 * float(w @ self._J @ w)

    def angular_momentum(self, y: np.ndarray) -> np.ndarray:
        """About the centre of mass, inertial frame."""
        return self.rotation(y) @ (self._J @ y[10:13])
