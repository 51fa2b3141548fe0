"""The determinate system's orientation workspace (thesis Section 4.3.2.1, and beyond it).

The thesis added the platform's moment equations (Eq. 4.14) to Blocks B and F and could not
get a solution above 45 deg zenith, and asked whether the orientation workspace is limited.

The platform is a rigid body: in equilibrium the six top tensions t_i, along their tethers' top
directions u_i (from the attachment toward the node below), balance the force F that acts at
its centre (leash, weight, buoyancy, drag) and have no moment about it:

    sum t_i u_i = -F,        sum t_i (R r_i) x u_i = 0                    (Eq. 4.14)

with R the platform's attitude and r_i its body-fixed attachments: six equations, six
tensions, one answer t(R) per attitude (the cable-robot wrench-feasibility test). The attitude
R can be held by tethers (chosen lengths) when t(R) has every tension above a floor.

The layout is architecturally singular. Six attachments on a circle matched to six winches on a
circle at the same azimuths are two planar hexagons related by a similarity, the Gough-Stewart
geometry that is singular in every pose (Karger, "Architecture singular planar parallel
manipulators", Mech. Mach. Theory 38, 2003; Ma & Angeles, 1991): with straight tethers the
structure matrix below has rank 5 at every CP and attitude (``straight_structure_matrix``;
test_six_determinate). At zenith 0 one sees it directly: every tether's line meets the platform's
axis, and each tether's moment about its tangential axis is proportional to its horizontal pull,
so the wind's drag cannot be balanced without a tilt. Pairing the attachments (a semi-regular
hexagon) removes the singularity; the thesis' own layout keeps it.

Only the tethers' sag and drag, which turn each top direction off the chord to its winch, make
the matrix invertible, and badly so (condition numbers of 1e2 to 1e15 over the pointings). The
tensions that would hold the desired orientation then include a negative one at every pointing
of Table 3.3: no moment-balanced equilibrium with taut tethers exists there, which is what the
thesis' CFSQP and fsolve ran into; the platform instead settles where the moments vanish, 12-15
deg off. The map (``orientation_workspace``) gives, per pointing, the conditioning with the
compromise's top directions (Section 4.3.2.1) and the least and largest of those tensions.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from lar_sim.errors import LarSimError, StaticsError
from lar_sim.physics import dynamics
from lar_sim.physics.environment import WindField
from lar_sim.physics.geometry import desired_cp
from lar_sim.physics.model import SystemModel
from lar_sim.physics.rotations import matrix_from_quat
from lar_sim.statics.equilibrium import Equilibrium
from lar_sim.statics.fitzsimmons import fitzsimmons


@dataclass(frozen=True)
class Platform:
    """What the wrench test needs from an equilibrium that holds the platform at a CP: each
    tether's top direction u_i, the body-fixed attachments r_i and the force F at the centre."""

    directions: np.ndarray  # (n, 3) unit vectors from each attachment toward the node below
    attachments: np.ndarray  # (n, 3) body frame [m]
    force: np.ndarray  # (3,) everything but the tethers, acting at the centre [N]
    desired: np.ndarray  # (3, 3) the desired attitude (Section 4.3.2)

    @classmethod
    def of(cls, model: SystemModel, eq: Equilibrium) -> "Platform":
        rn = next((r for r in model.rigid if r.node == model.payload), None)
        if rn is None or model.scenario.payload.body != "rigid":
            raise StaticsError("the orientation workspace needs a rigid payload platform "
                               "('payload.body: rigid') with its tethers on attachment points")
        P = model.extended(eq.positions)
        R = matrix_from_quat(eq.attitude_of(model, model.payload))
        r = np.asarray(rn.body.attachments[:model.n_tethers], float)
        ends = eq.positions[model.payload] + r @ R.T
        u = P[model.tether_nodes[:, -2]] - ends
        u /= np.linalg.norm(u, axis=1)[:, None]
        z = np.zeros_like(eq.positions)
        att = [(np.asarray(a, float), np.zeros(3)) for a in (eq.attitudes or ())]
        F, _, _ = dynamics.loads(model, 0.0, eq.positions, z, eq.l0, WindField(model.mean_wind),
                                 att)
        # the platform's net force minus its tethers' share is what acts at its centre
        other = F[model.payload] - (eq.top_tensions[:, None] * u).sum(axis=0)
        return cls(u, r, other, R)

    def matrix(self, R: np.ndarray) -> np.ndarray:
        """The 6 x n structure matrix: tension -> (force, moment about the centre)."""
        arms = self.attachments @ R.T
        return np.vstack([self.directions.T, np.cross(arms, self.directions).T])

    def tensions(self, R: np.ndarray) -> np.ndarray:
        """t(R): the top tensions that balance the platform at attitude R (module docstring)."""
        return np.linalg.solve(self.matrix(R), np.concatenate([-self.force, np.zeros(3)]))


def straight_structure_matrix(winches, attachments, cp, R) -> np.ndarray:
    """The structure matrix with straight tethers (each top direction the chord to its winch):
    rank 5 for the thesis' determinate layout at every CP and attitude (module docstring)."""
    ends = np.asarray(cp, float) + np.asarray(attachments, float) @ np.asarray(R).T
    u = np.asarray(winches, float) - ends
    u /= np.linalg.norm(u, axis=1)[:, None]
    return np.vstack([u.T, np.cross(ends - cp, u).T])


@dataclass(frozen=True)
class PoseResult:
    """One pointing of the map."""

    zenith_deg: float
    azimuth_deg: float
    condition: float  # condition number of the structure matrix, compromise's top directions
    straight_condition: float  # the same with straight tethers (architecturally singular)
    min_tension: float  # [N] smallest tension that would hold the desired attitude (< 0: none)
    max_tension: float  # [N] largest
    seconds: float
    message: str = ""


def pose(model: SystemModel, zenith_deg: float, azimuth_deg: float) -> PoseResult:
    """The wrench test at one pointing (module docstring): the compromise statics, then the
    structure matrix and t(R) at the desired attitude."""
    t0 = time.perf_counter()
    nan = float("nan")
    cp = desired_cp(model.scenario.geometry.focal_radius, zenith_deg, azimuth_deg)
    try:
        platform = Platform.of(model, fitzsimmons(model, cp))
    except LarSimError as exc:
        return PoseResult(zenith_deg, azimuth_deg, nan, nan, nan, nan, time.perf_counter() - t0,
                          f"compromise statics: {exc}")
    R = platform.desired
    straight = straight_structure_matrix(model.winches, platform.attachments, cp, R)
    try:
        t = platform.tensions(R)
    except np.linalg.LinAlgError:
        t = np.full(len(platform.attachments), -math.inf)
    return PoseResult(zenith_deg, azimuth_deg, float(np.linalg.cond(platform.matrix(R))),
                      float(np.linalg.cond(straight)), float(np.min(t)), float(np.max(t)),
                      time.perf_counter() - t0)


def orientation_workspace(model: SystemModel, zeniths, azimuths, progress=None) -> list[PoseResult]:
    """``pose`` over a grid of pointings; ``progress(done, total, result)`` after each."""
    grid = [(float(za), float(az)) for za in zeniths for az in azimuths
            if not (za == 0 and az != azimuths[0])]  # zenith 0 is one pose whatever the azimuth
    out = []
    for k, (za, az) in enumerate(grid):
        out.append(pose(model, za, az))
        if progress is not None:
            progress(k + 1, len(grid), out[-1])
    return out
