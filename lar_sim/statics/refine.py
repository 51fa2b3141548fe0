"""The dynamic model's own equilibrium (beyond the thesis).

The Fitzsimmons procedure lumps each segment's mass at its midpoint (Fig. 3.1) while the
dynamics lumps it at the ends (Fig. 4.1), so its answer is not an exact equilibrium of the
dynamic model: that is the 1.5-3 mm drift of the thesis' Fig. 3.10. ``refine()`` solves, by
Newton from a strategy's answer, for every free node's net force zero (and every rigid body's
moment, Eq. 4.14) with the CP at the desired point and the tethers' unstretched lengths unknown.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from lar_sim.errors import StaticsError
from lar_sim.physics import dynamics
from lar_sim.physics.environment import WindField
from lar_sim.physics.model import SystemModel
from lar_sim.physics.rotations import rotated
from lar_sim.statics.equilibrium import Equilibrium
from lar_sim.statics.numerics import NewtonFailure, newton


def refine(model: SystemModel, start: Equilibrium, tol: float | None = None) -> Equilibrium:
    """The dynamic model's own equilibrium: all free nodes force-free with V = 0 and every rigid
    body moment-free (Eq. 4.14), the CP fixed at the desired point; unknowns the other nodes'
    positions, the tethers' unstretched lengths (segments kept equal) and the rigid bodies'
    attitudes. Square for three tethers (Newton); otherwise the unknowns outnumber the balance
    equations and the least-squares solution nearest the start is taken (scipy)."""
    tol = model.scenario.statics.refine_force_tolerance if tol is None else tol
    wind = WindField(model.mean_wind)
    cp = start.desired_cp
    free = np.ones(model.n_free, bool)
    free[model.payload] = False
    zeros_v = np.zeros((model.n_free, 3))
    nt, nr = model.n_tethers, len(model.rigid)
    q_start = ([np.array([1.0, 0, 0, 0])] * nr if start.attitudes is None
               else [np.asarray(q, float) for q in start.attitudes])
    n_pos = 3 * int(free.sum())
    # A body with every attachment at its centre feels no moment: its attitude is free, and is
    # neither an unknown nor balanced. A streamlined aerostat's attitude is held at the start's
    # when the statics takes its pitch from Eq. 5.10 (the thesis' approximation, Section 5.4.1).
    hold = model.scenario.statics.aerostat_pitch == "eq5.10"
    turning = [j for j, rn in enumerate(model.rigid)
               if np.any(rn.body.attachments) and not (hold and rn.aero is not None)]

    def unpack(x):
        X = np.empty((model.n_free, 3))
        X[free] = x[:n_pos].reshape(-1, 3)
        X[model.payload] = cp
        l0 = model.equal_segment_lengths(x[n_pos:n_pos + nt])
        qs = list(q_start)
        for n, j in enumerate(turning):
            qs[j] = rotated(q_start[j], x[n_pos + nt + 3 * n:n_pos + nt + 3 * n + 3])
        return X, l0, qs

    def residual(x):
        X, l0, qs = unpack(x)
        att = [(q, np.zeros(3)) for q in qs]
        F, _, moments = dynamics.loads(model, 0.0, X, zeros_v, l0, wind, att)
        return np.concatenate([F.ravel()] + [moments[j] for j in turning])

    def jacobian(x):
        h = 1e-5
        cols = []
        for j in range(x.size):  # central differences; 2 x 90 force evaluations
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            cols.append((residual(xp) - residual(xm)) / (2 * h))
        return np.column_stack(cols)

    x0 = np.concatenate([start.positions[free].ravel(), start.tether_lengths(model),
                         np.zeros(3 * len(turning))])
    if x0.size == residual(x0).size:
        try:
            x, r, iters = newton(lambda x: (residual(x), jacobian(x)), x0, tol=tol, max_iter=30)
        except NewtonFailure as exc:
            raise StaticsError(f"dynamic-model equilibrium did not converge: {exc}") from None
    else:
        sol = least_squares(residual, x0, jac=lambda x: jacobian(x), method="trf", x_scale="jac",
                            xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=100)
        x, r, iters = sol.x, sol.fun, int(sol.nfev)
        if np.max(np.abs(r)) > tol:
            raise StaticsError(f"dynamic-model equilibrium did not converge: largest residual "
                               f"{np.max(np.abs(r)):.3g} N after {iters} evaluations")
    X, l0, qs = unpack(x)
    att = [(q, np.zeros(3)) for q in qs]
    length, _, _ = dynamics.segment_state(model, X, zeros_v, att)
    tension = dynamics.internal_force(model, length, l0, np.zeros_like(l0))
    if np.any(tension <= 0):
        raise StaticsError("refined equilibrium has a slack segment")
    lower = model.lowermost()
    top = model.tether_segments[:, -1]
    details = dict(start.details)
    nf = 3 * model.n_free
    details.update({
        "fitzsimmons_residual_force": start.residual_force,
        "fitzsimmons_iterations": start.iterations,
        "fitzsimmons_unstretched_lengths": start.tether_lengths(model).tolist(),
        "refine_iterations": iters,
        "refine_shift_max": float(np.max(np.linalg.norm(X - start.positions, axis=1))),
    })
    if turning:
        details["residual_moment"] = float(np.max(np.abs(r[nf:])))
    return Equilibrium(
        method="refined", desired_cp=cp, positions=X, l0=l0,
        residual_force=float(np.max(np.linalg.norm(r[:nf].reshape(-1, 3), axis=1))),
        iterations=start.iterations, segment_tension=tension,
        winch_tensions=tension[lower], top_tensions=tension[top],
        leash_tension=float(tension[model.leash_segments[0]]), details=details,
        attitudes=tuple(qs) if nr else None)
