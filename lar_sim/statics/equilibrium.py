"""What every statics strategy returns: an equilibrium in the dynamic model's terms (node
positions and unstretched lengths, the state the dynamics start from), and the checks and
figures shared by the strategies."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lar_sim.errors import StaticsError
from lar_sim.physics.model import SystemModel


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """A static equilibrium in the dynamic model's terms (the state dynamics start from)."""

    method: str  # "fitzsimmons" or "refined"
    desired_cp: np.ndarray
    positions: np.ndarray  # (n_free, 3) free node positions
    l0: np.ndarray  # (n_seg,) unstretched length of every segment
    residual_force: float  # [N] |sum F at CP| (fitzsimmons) or max |net force| on a node (refined)
    iterations: int
    segment_tension: np.ndarray  # (n_seg,) axial tension of each segment
    winch_tensions: np.ndarray  # (n_tethers,) [N]
    top_tensions: np.ndarray  # (n_tethers,) [N]
    leash_tension: float  # at the CP [N]
    details: dict = field(default_factory=dict)
    attitudes: tuple | None = None  # unit quaternion of each rigid body (None: all unrotated)

    def attitude_of(self, model: SystemModel, node: int) -> np.ndarray:
        """The unit quaternion (w, x, y, z) of the rigid body at a free node (identity for a
        point body)."""
        for rn, q in zip(model.rigid, self.attitudes or ()):
            if rn.node == node:
                return np.asarray(q, float)
        return np.array([1.0, 0.0, 0.0, 0.0])

    def tether_lengths(self, model: SystemModel) -> np.ndarray:
        return model.tether_lengths(self.l0)

    def node_lists(self, model: SystemModel) -> list:
        P = model.extended(self.positions)
        return [P[model.tether_nodes[i]].tolist() for i in range(model.n_tethers)]

    def summary(self, model: SystemModel) -> dict:
        """The JSON contract of ``lar-sim statics --json``."""
        P = model.extended(self.positions)
        return {
            "method": self.method,
            "unstretched_lengths": self.tether_lengths(model).tolist(),
            "winch_tensions": self.winch_tensions.tolist(),
            "top_tensions": self.top_tensions.tolist(),
            "payload_position": self.positions[model.payload].tolist(),
            "aerostat_position": self.positions[model.aerostat].tolist(),
            "nodes": self.node_lists(model),
            "leash_nodes": P[model.leash_nodes].tolist(),
            "leash_tension": self.leash_tension,
            "residual_force": self.residual_force,
            "iterations": self.iterations,
            "desired_cp": self.desired_cp.tolist(),
            # unit quaternions (w, x, y, z); the identity for a point body
            "payload_attitude": self.attitude_of(model, model.payload).tolist(),
            "aerostat_attitude": self.attitude_of(model, model.aerostat).tolist(),
            **self.details,
        }


# --------------------------------------------------------------------------------------------
# Block B: the elastic catenary (Eq. 3.1)


def check_strain(model: SystemModel, eq: Equilibrium) -> None:
    """Refuse an equilibrium beyond the linear-elastic cable (scenario statics.max_strain)."""
    scn = model.scenario
    ea = np.full(len(eq.segment_tension), scn.tether.axial_stiffness)
    ea[np.asarray(model.leash_segments)] = scn.leash.axial_stiffness
    strain = np.asarray(eq.segment_tension) / ea
    k = int(np.argmax(strain))
    if strain[k] > scn.statics.max_strain:
        raise StaticsError(f"the equilibrium stretches a cable by {100 * strain[k]:.2f} % "
                           f"(tension {eq.segment_tension[k]:.0f} N), beyond 'statics.max_strain' "
                           f"({100 * scn.statics.max_strain:g} %): a stiffer or thicker cable, or "
                           "less wind, is needed")


def net_lift(model: SystemModel, altitude: float) -> float:
    """Aerostat buoyancy minus weight at an altitude [N] (Section 5.1 quotes 34 895 N at 600 m)."""
    rho = float(model.air(altitude))
    return float(model.buoyancy(np.array([rho, rho]))[1] - model.body_weight[1])
