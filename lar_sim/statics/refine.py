"""The dynamic model's own equilibrium (beyond the thesis).

The Fitzsimmons procedure lumps each segment's mass at its midpoint (Fig. 3.1) while the
dynamics lumps it at the ends (Fig. 4.1), so its answer is not an exact equilibrium of the
dynamic model: that is the 1.5-3 mm drift of the thesis' Fig. 3.10. ``refine()`` solves, by
Newton from a strategy's answer, for every free node's net force zero with the CP at the
desired point and the tethers' unstretched lengths unknown.
"""

from __future__ import annotations

import numpy as np

from lar_sim.errors import StaticsError
from lar_sim.physics import dynamics
from lar_sim.physics.environment import WindField
from lar_sim.physics.model import SystemModel
from lar_sim.statics.equilibrium import Equilibrium
from lar_sim.statics.numerics import NewtonFailure, newton


def refine(model: SystemModel, start: Equilibrium, tol: float | None = None) -> Equilibrium:
    """The dynamic model's own equilibrium: all free nodes force-free with V = 0, the CP fixed
    at the desired point, the tethers' unstretched lengths unknown (segments kept equal)."""
    tol = model.scenario.statics.refine_force_tolerance if tol is None else tol
    wind = WindField(model.mean_wind)
    cp = start.desired_cp
    free = np.ones(model.n_free, bool)
    free[model.payload] = False
    zeros_v = np.zeros((model.n_free, 3))
    nt = model.n_tethers
    if nt != 3:
        raise StaticsError("refine: square only for 3 tethers")

    def unpack(x):
        X = np.empty((model.n_free, 3))
        X[free] = x[:-nt].reshape(-1, 3)
        X[model.payload] = cp
        return X, model.equal_segment_lengths(x[-nt:])

    def residual(x):
        X, l0 = unpack(x)
        F, _ = dynamics.forces(model, 0.0, X, zeros_v, l0, wind)
        return F.ravel()

    def fun_jac(x):
        r = residual(x)
        h = 1e-5
        J = np.empty((r.size, x.size))
        for j in range(x.size):  # central differences; 2 x 90 force evaluations
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            J[:, j] = (residual(xp) - residual(xm)) / (2 * h)
        return r, J

    x0 = np.concatenate([start.positions[free].ravel(), start.tether_lengths(model)])
    try:
        x, r, iters = newton(fun_jac, x0, tol=tol, max_iter=30)
    except NewtonFailure as exc:
        raise StaticsError(f"dynamic-model equilibrium did not converge: {exc}") from None
    X, l0 = unpack(x)
    _, _, _, _, length, _ = dynamics.segment_kinematics(model, X, zeros_v)
    tension = dynamics.internal_force(model, length, l0, np.zeros_like(l0))
    if np.any(tension <= 0):
        raise StaticsError("refined equilibrium has a slack segment")
    lower = model.lowermost()
    top = model.tether_segments[:, -1]
    details = dict(start.details)
    details.update({
        "fitzsimmons_residual_force": start.residual_force,
        "fitzsimmons_iterations": start.iterations,
        "fitzsimmons_unstretched_lengths": start.tether_lengths(model).tolist(),
        "refine_iterations": iters,
        "refine_shift_max": float(np.max(np.linalg.norm(X - start.positions, axis=1))),
    })
    return Equilibrium(
        method="refined", desired_cp=cp, positions=X, l0=l0,
        residual_force=float(np.max(np.linalg.norm(r.reshape(-1, 3), axis=1))),
        iterations=start.iterations, segment_tension=tension,
        winch_tensions=tension[lower], top_tensions=tension[top],
        leash_tension=float(tension[model.leash_segments[0]]), details=details)
