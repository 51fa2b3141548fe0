"""Statics: equilibria for a pointing, as a package of strategies sharing the model's loads.

- ``fitzsimmons``: Blocks A-G of Fig. 3.2 for three tethers to a point (thesis Chapter 3);
- ``refine``: the dynamic model's own equilibrium, started from a strategy's answer.
``equilibrium()`` runs the scenario's choice: Fitzsimmons, then (``statics.refine``) refined.
"""

from __future__ import annotations

from lar_sim.physics.geometry import desired_cp
from lar_sim.physics.model import SystemModel
from lar_sim.statics.equilibrium import Equilibrium, check_strain, net_lift
from lar_sim.statics.fitzsimmons import _pointing, catenary, fitzsimmons
from lar_sim.statics.refine import refine


def equilibrium(model: SystemModel, zenith_deg: float | None = None,
                azimuth_deg: float | None = None, refine_result: bool | None = None,
                progress=None) -> Equilibrium:
    """Statics for a pointing (defaults: the scenario's): Fitzsimmons, then refined."""
    cp = _pointing(model, zenith_deg, azimuth_deg)
    fz = fitzsimmons(model, cp, progress=progress)
    do_refine = model.scenario.statics.refine if refine_result is None else refine_result
    eq = refine(model, fz) if do_refine else fz
    check_strain(model, eq)
    return eq


__all__ = ["Equilibrium", "catenary", "check_strain", "desired_cp", "equilibrium", "fitzsimmons",
           "net_lift", "refine"]
