"""Attitude: unit quaternions for integration, the thesis' Euler sets for output (Chapter 2).

A rigid body's attitude is integrated as a unit quaternion q = (w, x, y, z) (scalar first), which
has no singular orientation; the Euler sets of Chapter 2 are computed from it only to report
(the Z-Y-X set of Eq. 2.1 for the aerostat, the Z-Y-Z set of Eq. 2.5 for the payload platform,
which the thesis had to keep away from beta = 0 by using beta = 1e-4 deg).
"""

from __future__ import annotations

import math

import numpy as np

from lar_sim.physics.geometry import rotation_zyx, rotation_zyz


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (length 3), broadcasting: np.cross without its axis handling,
    which costs ten times the arithmetic for the few vectors of the right-hand side."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b (scalar first)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def rotated(q0: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """q0 turned by the body-frame rotation vector theta: q0 * exp(theta / 2), normalised (the
    attitude's three unknowns in a solve or a linearisation about q0)."""
    angle = float(np.linalg.norm(theta))
    if angle == 0.0:
        return np.array(q0, float)
    dq = np.concatenate(([np.cos(angle / 2)], np.sin(angle / 2) * np.asarray(theta) / angle))
    q = quat_multiply(q0, dq)
    return q / np.linalg.norm(q)


def quat_rate(q: np.ndarray, omega_body: np.ndarray) -> np.ndarray:
    """dq/dt = 1/2 q * (0, omega) for the body-frame angular velocity omega."""
    w, x, y, z = q
    p, r1, r2 = omega_body
    return 0.5 * np.array([-x * p - y * r1 - z * r2,
                           w * p + y * r2 - z * r1,
                           w * r1 - x * r2 + z * p,
                           w * r2 + x * r1 - y * p])


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Body-to-inertial rotation matrix of a unit quaternion (scalar first)."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def quat_from_matrix(m: np.ndarray) -> np.ndarray:
    """Unit quaternion (scalar first, w >= 0) of a rotation matrix (Shepperd's method)."""
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s,
                      (m[1, 0] - m[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = np.empty(4)
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def zyx_from_matrix(m: np.ndarray) -> tuple[float, float, float]:
    """(psi, theta, phi) of Eq. 2.1 from a body-to-inertial matrix [rad]; theta in [-pi/2, pi/2].
    At theta = +-90 deg (the set's singularity) psi and phi are not separable: phi is set to 0."""
    st = max(-1.0, min(1.0, -m[2, 0]))
    theta = math.asin(st)
    if abs(st) < 1.0 - 1e-12:
        psi = math.atan2(m[1, 0], m[0, 0])
        phi = math.atan2(m[2, 1], m[2, 2])
    else:
        psi, phi = math.atan2(-m[0, 1], m[1, 1]), 0.0
    return psi, theta, phi


def zyz_from_matrix(m: np.ndarray) -> tuple[float, float, float]:
    """(alpha, beta, gamma) of Eq. 2.5 from a body-to-inertial matrix [rad]; beta in [0, pi].
    At beta = 0 (the set's singularity, inside the workspace) only alpha + gamma is defined:
    it is reported as alpha, with gamma = 0."""
    cb = max(-1.0, min(1.0, m[2, 2]))
    beta = math.acos(cb)
    if math.sin(beta) > 1e-12:
        alpha = math.atan2(m[1, 2], m[0, 2])
        gamma = math.atan2(m[2, 1], -m[2, 0])
    else:
        alpha, gamma = math.atan2(m[1, 0], m[0, 0]), 0.0
    return alpha, beta, gamma


# Below this beta [rad] a Z-Y-Z set's alpha and gamma are not separable (Eq. 2.5 turns about the
# same axis twice): only their sum is reported. 1e-3 rad = 0.06 deg, far below any tilt of interest.
ZYZ_SEPARABLE_BETA = 1e-3


def _wrap(a):
    """Angles wrapped into [-pi, pi)."""
    return (np.asarray(a, float) + math.pi) % (2 * math.pi) - math.pi


def zyz_error(q: np.ndarray, desired: tuple[float, float, float]) -> np.ndarray:
    """(alpha, beta, gamma, alpha + gamma) of attitude q minus the desired Z-Y-Z set [rad], each
    wrapped into [-pi, pi): the thesis' orientation errors (Section 4.3.3, Eq. 2.5). A rotation has
    two Z-Y-Z sets, (alpha, beta, gamma) and (alpha + pi, -beta, gamma + pi); the one nearer the
    desired set is taken, so a platform tilted past the desired beta on the far side reads as a
    negative beta error, not as alpha and gamma errors of 180 deg. The desired set is taken as
    given even at beta = 0 (the thesis' zenith 0: alpha = gamma = theta_az); where the attitude's
    own beta is below ZYZ_SEPARABLE_BETA, its alpha and gamma are not separable: their errors are
    NaN and only alpha + gamma's is defined."""
    a, b, g = zyz_from_matrix(matrix_from_quat(np.asarray(q, float)))
    ad, bd, gd = desired
    branches = [np.array([a - ad, b - bd, g - gd]),
                np.array([a + math.pi - ad, -b - bd, g + math.pi - gd])]
    err = min((_wrap(e) for e in branches), key=lambda e: float(e @ e))
    out = np.append(err, _wrap(a + g - ad - gd))
    if b < ZYZ_SEPARABLE_BETA:
        out[0] = out[2] = np.nan
        out[1] = b - bd
    return out


def quat_from_zyx(psi: float, theta: float, phi: float) -> np.ndarray:
    return quat_from_matrix(rotation_zyx(psi, theta, phi))


def quat_from_zyz(alpha: float, beta: float, gamma: float) -> np.ndarray:
    return quat_from_matrix(rotation_zyz(alpha, beta, gamma))


def ros_quaternion(q: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w), the order of geometry_msgs/Quaternion."""
    return float(q[1]), float(q[2]), float(q[3]), float(q[0])
