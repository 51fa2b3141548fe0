"""Frames and pointing geometry (thesis Chapter 2 and Fig. 1.3).

Inertial frame O_I X_I Y_I Z_I: origin at the reflector centre, Z up, X toward the base of
tether 1 (Section 2.1). The desired confluence point (CP) lies on the hemisphere of radius R
at a zenith and an azimuth angle; the focal plane is tangent to that hemisphere there.
"""

from __future__ import annotations

import math

import numpy as np

from lar_sim.errors import WorkspaceError
from lar_sim.scenario import Tethers


def rotation_zyx(psi: float, theta: float, phi: float) -> np.ndarray:
    """Eq. 2.1: body-to-inertial rotation of the Z-Y-X Euler set (psi about Z, theta, phi)."""
    cps, sps = math.cos(psi), math.sin(psi)
    cth, sth = math.cos(theta), math.sin(theta)
    cph, sph = math.cos(phi), math.sin(phi)
    return np.array([
        [cth * cps, sph * sth * cps - cph * sps, cph * sth * cps + sph * sps],
        [cth * sps, sph * sth * sps + cph * cps, cph * sth * sps - sph * cps],
        [-sth, sph * cth, cph * cth]])


def zyx_rates_matrix(theta: float, phi: float) -> np.ndarray:
    """Eq. 2.3: [phi_dot, theta_dot, psi_dot] = E(theta, phi) [p, q, r] (singular at theta = 90 deg)."""
    ct, st, cp, sp = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
    return np.array([[1.0, sp * st / ct, cp * st / ct],
                     [0.0, cp, -sp],
                     [0.0, sp / ct, cp / ct]])


def rotation_zyz(alpha: float, beta: float, gamma: float) -> np.ndarray:
    """Eq. 2.5: body-to-inertial rotation of the Z-Y-Z Euler set."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    cg, sg = math.cos(gamma), math.sin(gamma)
    return np.array([
        [ca * cb * cg - sa * sg, -ca * cb * sg - sa * cg, ca * sb],
        [sa * cb * cg + ca * sg, -sa * cb * sg + ca * cg, sa * sb],
        [-sb * cg, sb * sg, cb]])


def desired_platform_zyz(zenith_deg: float, azimuth_deg: float) -> tuple[float, float, float]:
    """Section 4.3.2: the payload platform's desired Z-Y-Z set (alpha, beta, gamma) = (theta_az,
    theta_za, -theta_az) [rad]: alpha and beta point the feed's axis (body z) at the reflector
    centre, gamma = -theta_az keeps each rim attachment toward its winch."""
    za, az = math.radians(zenith_deg), math.radians(azimuth_deg)
    return az, za, -az


def desired_attachment(cp_desired, body_point) -> np.ndarray:
    """Eq. 4.15: where a body-fixed attachment point r_i should be, p_d = p_CP + R(alpha, beta,
    gamma) r_i, with the platform at the desired CP and its desired orientation there (Section
    4.3.2, the Z-Y-Z set of ``desired_platform_zyz`` at the CP's zenith and azimuth)."""
    cp_desired = np.asarray(cp_desired, dtype=float)
    _, za, az = pointing_of(cp_desired)
    return cp_desired + rotation_zyz(*desired_platform_zyz(za, az)) @ np.asarray(body_point, float)


def quaternion_from_matrix(m: np.ndarray) -> np.ndarray:
    """(x, y, z, w) unit quaternion of a rotation matrix (for geometry_msgs/Pose)."""
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    return np.array(q)


def winch_positions(tethers: Tethers) -> np.ndarray:
    """(n, 3) winch positions, from each tether's azimuth, radius and height."""
    az = np.radians(np.asarray(tethers.winch_azimuth_deg))
    r = np.asarray(tethers.winch_radius, float)
    return np.column_stack([r * np.cos(az), r * np.sin(az), np.asarray(tethers.winch_height, float)])


def check_pointing(zenith_deg: float, azimuth_deg: float, max_zenith_deg: float) -> None:
    for name, v in (("zenith", zenith_deg), ("azimuth", azimuth_deg)):
        if not math.isfinite(v):
            raise WorkspaceError(f"{name} angle must be finite, got {v}")
    if not 0.0 <= zenith_deg <= max_zenith_deg:
        raise WorkspaceError(
            f"zenith angle {zenith_deg} deg is outside the workspace [0, {max_zenith_deg}] deg")


def desired_cp(radius: float, zenith_deg: float, azimuth_deg: float) -> np.ndarray:
    """CP on the hemisphere of radius R (Fig. 1.3)."""
    za, az = math.radians(zenith_deg), math.radians(azimuth_deg)
    return radius * np.array([math.sin(za) * math.cos(az), math.sin(za) * math.sin(az), math.cos(za)])


def pointing_of(point: np.ndarray) -> tuple[float, float, float]:
    """(radius, zenith_deg, azimuth_deg) of a point seen from the reflector centre."""
    r = float(np.linalg.norm(point))
    za = math.degrees(math.acos(max(-1.0, min(1.0, point[2] / r))))
    az = math.degrees(math.atan2(point[1], point[0])) if za > 1e-9 else 0.0
    return r, za, az


def focal_plane_basis(zenith_deg: float, azimuth_deg: float) -> np.ndarray:
    """Rows: unit vectors along Delta_za (zenith direction), Delta_az (azimuth), and the normal.

    The focal plane is tangent to the R hemisphere at the desired CP (Section 3.4); at zenith 0
    the azimuth sets which horizontal axis is Delta_za.
    """
    za, az = math.radians(zenith_deg), math.radians(azimuth_deg)
    e_za = np.array([math.cos(za) * math.cos(az), math.cos(za) * math.sin(az), -math.sin(za)])
    e_az = np.array([-math.sin(az), math.cos(az), 0.0])
    e_n = np.array([math.sin(za) * math.cos(az), math.sin(za) * math.sin(az), math.cos(za)])
    return np.vstack([e_za, e_az, e_n])


def cp_error(actual: np.ndarray, desired: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """(..., 3): [in-plane along zenith, in-plane along azimuth, out of the focal plane] [m]."""
    return (np.asarray(actual) - desired) @ basis.T
