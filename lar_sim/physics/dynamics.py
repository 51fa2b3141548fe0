"""Equations of motion of the lumped-mass system (thesis Section 4.1), vectorized over nodes.

Every segment is a spring-damper carrying only tension (Fig. 4.1): EA (l - l0) / l0 when taut,
plus the internal damping of Eq. 4.3, C_v times the rate of stretch dl/dt (the relative velocity
of its ends along it), and nothing when slack (a cable carries no compression). As in Eq. 4.3 the
reel rate of a winch does not enter the damping: reeling changes the tension only through l0.
(With the reel rate subtracted, as a material strain-rate model would, the damper passes
C_v dl0/dt straight to the tether and the Eq. 4.6 loop with the thesis' k_d = 2 s goes unstable.) Each segment's weight and cross-flow drag are split half to each end
node, and so is its mass (Eq. 4.4). The payload (Eq. 4.2) and the aerostat (Eq. 4.1) are point
masses at the top of the tethers and of the leash, with weight, buoyancy, drag and added mass.

State: y = [X.ravel(), V.ravel()] with X, V of shape (n_free, 3). Inputs held over a step:
the unstretched length of every segment at the step's start and its rate (the winches).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lar_sim.physics.model import SystemModel


@dataclass
class StepInputs:
    """Control inputs held over one integration step (MuJoCo-style: separate from the state)."""

    l0: np.ndarray  # unstretched length of each segment at t0 [m]
    l0_rate: np.ndarray  # d l0 / dt of each segment (non-zero on the reeled segments) [m/s]
    t0: float
    inv_mass: np.ndarray  # (n_free, 1) 1 / (mass + added mass), frozen over the step


def _rowdot(a, b):
    return np.einsum("ij,ij->i", a, b)


def segment_kinematics(model: SystemModel, X: np.ndarray, V: np.ndarray):
    P = np.concatenate((X, model.winches))
    U = np.concatenate((V, np.zeros((model.n_tethers, 3))))
    pa, pb = P[model.seg_a], P[model.seg_b]
    va, vb = U[model.seg_a], U[model.seg_b]
    dx = pb - pa
    length = np.sqrt(_rowdot(dx, dx))
    tangent = dx / length[:, None]
    return pa, pb, va, vb, length, tangent


def internal_force(model, length, l0, stretch_rate):
    """Tension plus Eq. 4.3 damping of every segment; zero when slack, never compressive."""
    f = model.EA * (length - l0) / l0 + model.cv * stretch_rate
    return np.where(length > l0, np.maximum(f, 0.0), 0.0)


def node_masses(model: SystemModel, X: np.ndarray, l0: np.ndarray) -> np.ndarray:
    """Mass plus added mass at each free node (Eqs. 4.1, 4.2, 4.4), with local air density."""
    P = np.concatenate((X, model.winches))
    z_mid = 0.5 * (P[model.seg_a, 2] + P[model.seg_b, 2])
    rho = model.air(np.concatenate((z_mid, X[model.body_nodes, 2])))
    ns = model.n_segments
    seg_mass = (model.mu + model.ca * rho[:ns] * np.pi * model.diameter ** 2 / 4.0) * l0
    m = model.mass_incidence @ seg_mass
    m[model.body_nodes] += model.body_mass + rho[ns:] * model.body_added_volume
    return m


_ONES3 = np.ones(3)


def forces(model: SystemModel, t: float, X: np.ndarray, V: np.ndarray, l0: np.ndarray, wind):
    """Net force on every free node (n_free, 3) and the internal force of every segment.

    Written as a few dense products with precomputed incidence maps (model.gather, scatter_*):
    at 30 nodes numpy's per-call cost dominates, so fewer, larger operations are faster than
    fancy indexing; row-wise dot products are (a * b) @ ones."""
    ns = model.n_segments
    G = model.gather @ X + model.gather_fixed  # segment vectors, midpoints, body positions
    Gv = model.gather @ V  # their velocities (the winches are fixed)
    dx = G[:ns]
    length = np.sqrt((dx * dx) @ _ONES3)
    tangent = dx / length[:, None]
    stretch_rate = (Gv[:ns] * tangent) @ _ONES3  # Eq. 4.3
    f_int = np.maximum(model.EA * (length - l0) / l0 + model.cv * stretch_rate, 0.0) * (length > l0)

    points = G[ns:]  # segment midpoints, then payload and aerostat
    rho = model.air(points[:, 2])
    u = wind.velocity(t, points) - Gv[ns:]  # air velocity relative to each element
    # Cross-flow drag uses the component normal to the segment; bodies see all of it.
    us = u[:ns]
    us -= ((us * tangent) @ _ONES3)[:, None] * tangent
    coef = model.drag_coef * rho
    coef[:ns] *= length
    load = (coef * np.sqrt((u * u) @ _ONES3))[:, None] * u
    load[:ns, 2] -= model.segment_weight_per_l0 * l0  # segment weight (half per end in scatter)
    load[ns:, 2] += model.body_buoyancy_per_rho * rho[ns:] - model.body_weight
    F = model.scatter_tension @ (f_int[:, None] * tangent) + model.scatter_load @ load
    return F, f_int


def split(model: SystemModel, y: np.ndarray):
    n3 = 3 * model.n_free
    return y[:n3].reshape(-1, 3), y[n3:].reshape(-1, 3)


def pack(X: np.ndarray, V: np.ndarray) -> np.ndarray:
    return np.concatenate((X.ravel(), V.ravel()))


def rhs(model: SystemModel, t: float, y: np.ndarray, inp: StepInputs, wind) -> np.ndarray:
    """dy/dt: the 180 first-order ODEs of Section 4.1 (for three tethers of 10 segments)."""
    X, V = split(model, y)
    l0 = inp.l0 + inp.l0_rate * (t - inp.t0)
    F, _ = forces(model, t, X, V, l0, wind)
    return np.concatenate((V.ravel(), (F * inp.inv_mass).ravel()))


def make_inputs(model: SystemModel, X: np.ndarray, l0, l0_rate=None, t0: float = 0.0) -> StepInputs:
    l0 = np.asarray(l0, dtype=float)
    rate = np.zeros_like(l0) if l0_rate is None else np.asarray(l0_rate, dtype=float)
    return StepInputs(l0=l0, l0_rate=rate, t0=t0,
                      inv_mass=(1.0 / node_masses(model, X, l0))[:, None])


def mechanical_energy(model: SystemModel, X: np.ndarray, V: np.ndarray, l0: np.ndarray) -> float:
    """Kinetic + gravitational + elastic energy, minus the buoyancy work (exact for constant air
    density, when buoyancy is a uniform conservative force). Mass includes added mass."""
    m = node_masses(model, X, l0)
    ke = 0.5 * float(np.sum(m * _rowdot(V, V)))
    _, _, _, _, length, _ = segment_kinematics(model, X, V)
    stretch = np.maximum(length - l0, 0.0)
    elastic = 0.5 * float(np.sum(model.EA / l0 * stretch ** 2))
    P = np.concatenate((X, model.winches))
    seg_weight = model.mu * l0 * model.gravity
    grav = float(np.sum(0.5 * seg_weight * (P[model.seg_a, 2] + P[model.seg_b, 2])))
    zb = X[model.body_nodes, 2]
    rho_b = model.air(zb)
    grav += float(np.sum(model.body_mass * model.gravity * zb))
    grav -= float(np.sum(model.body_buoyancy * rho_b / model.buoyancy_reference_density * zb))
    return ke + elastic + grav
