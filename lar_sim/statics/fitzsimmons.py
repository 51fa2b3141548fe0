"""Fitzsimmons' statics of the triple-tethered system, Blocks A-G of Fig. 3.2 (thesis Chapter 3).

A no-wind elastic catenary analysis (Eqs. 3.1-3.5) gives unstretched lengths and top tensions;
the winch force follows (Eq. 3.6); each tether's profile in wind is marched segment by segment
from the winch (Eq. 3.7, Newton with an analytic Jacobian) and the winch force adjusted until
its top meets the CP (Eqs. 3.8-3.12); the leash is marched down from the aerostat (Block D6);
the resultant at the CP (Eq. 3.13) drives a length adjustment (Eqs. 3.14-3.16) until it
vanishes. The procedure lumps each segment's mass at its midpoint (Fig. 3.1).

With three tethers Blocks B and F are square and solved by Newton. With more (the redundant
six-tether system, Section 4.2.5) they are constrained optimisations, solved here with
scipy's SLSQP and analytic gradients in place of the thesis' CFSQP: Block B minimises a
no-wind objective (Eq. 4.7, or one of Table 4.2's) subject to the CP balance (Eq. 4.8), the
catenaries (Eq. 4.9) and no slack tether (Eq. 4.10); Block F minimises the length changes
(Eq. 4.12) subject to the CP balance with them (Eq. 4.11). As in the thesis the optimiser can
also solve the three-tether case (``statics.block_solver: optimize``).

A rigid payload platform with its tethers on body-fixed points (Section 4.3) gets the thesis'
compromise (Section 4.3.2.1): the platform at its desired orientation (Section 4.3.2), each
tether's top at its attachment point there instead of at the CP and the leash's lower end at its
own; the forces balanced as above, the platform's moments ignored (``refine`` balances them).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from lar_sim.errors import StaticsError
from lar_sim.physics.dynamics import body_loads
from lar_sim.physics.geometry import (check_pointing, desired_cp, desired_platform_zyz,
                                       pointing_of, rotation_zyz)
from lar_sim.physics.model import SystemModel
from lar_sim.physics.rotations import matrix_from_quat, quat_from_matrix
from lar_sim.statics.equilibrium import Equilibrium
from lar_sim.statics.numerics import NewtonFailure, newton
from lar_sim.statics import streamlined


_EQ_3_12_ITERATIONS = 200  # Eq. 3.12's own iterations before the Newton fallback


def platform_targets(model: SystemModel, cp: np.ndarray):
    """Section 4.3.2.1's compromise for a rigid payload with attachment points: (each tether's
    top, the leash's lower end, the payload's attitude quaternion) with the platform at ``cp``
    in its desired orientation (Section 4.3.2); for a point payload (or every attachment at the
    centre) the tops and the leash end are the CP and the attitude None."""
    scn = model.scenario
    tops, leash_point = scn.attachment_points()
    if scn.payload.body != "rigid" or not (np.any(tops) or np.any(leash_point)):
        return np.tile(cp, (model.n_tethers, 1)), np.array(cp, float), None
    _, za, az = pointing_of(cp)
    R = rotation_zyz(*desired_platform_zyz(za, az))
    return cp + np.asarray(tops) @ R.T, cp + R @ np.asarray(leash_point), quat_from_matrix(R)


def catenary(H, V, L0, EA, w):
    """Eq. 3.1: span l and rise h of an elastic catenary with top tension components (H, V),
    unstretched length L0, weight per unstretched length w; and d(l, h)/d(H, V, L0).

    Arrays broadcast. Returns (l, h, J) with J of shape (..., 2, 3)."""
    W = w * L0
    a, b = V / H, (V - W) / H
    sa, sb = np.sqrt(1 + a * a), np.sqrt(1 + b * b)
    l = H * L0 / EA + (H / w) * (np.arcsinh(a) - np.arcsinh(b))
    h = (L0 / EA) * (V - W / 2) + (H / w) * (sa - sb)
    dl = np.stack([L0 / EA + (np.arcsinh(a) - np.arcsinh(b) - a / sa + b / sb) / w,
                   (1 / sa - 1 / sb) / w,
                   H / EA + 1 / sb], axis=-1)
    dh = np.stack([(1 / sa - 1 / sb) / w,
                   L0 / EA + (a / sa - b / sb) / w,
                   (V - W) / EA + b / sb], axis=-1)
    return l, h, np.stack([dl, dh], axis=-2)


# --------------------------------------------------------------------------------------------
# Block D1: one segment in steady wind (Eq. 3.7, reduced)

class _SegmentMarch:
    """Eq. 3.7 for a segment with its mass, weight and drag at the midpoint (Fig. 3.5).

    Force balance: F_bot + F_top + D + W = 0; moment balance about the midpoint: the segment is
    parallel to F_top - F_bot. Writing q = T_a t (axial tension times unit tangent) solves the
    moment equations exactly and leaves three equations in q, solved by Newton with the
    analytic Jacobian below. sigma = +1 marches upward from a known lower-end force F_bot,
    sigma = -1 downward from a known upper-end force F_top (the leash, Block D6).
    """

    def __init__(self, model: SystemModel, cable):
        self.model = model
        self.EA = cable.axial_stiffness
        self.w = cable.linear_density * model.gravity
        self.c = 0.5 * cable.normal_drag_coefficient * cable.diameter
        self.wind = model.mean_wind
        self.air = model.air

    def drag(self, q, p_known, l0, sigma):
        """Drag D (k, 3) at the midpoint and dD/dq (k, 3, 3)."""
        T = np.linalg.norm(q, axis=1)
        t = q / T[:, None]
        length = l0 * (1 + T / self.EA)
        cm = p_known + sigma * 0.5 * length[:, None] * t
        z = cm[:, 2]
        eye = np.eye(3)
        dt = (eye - t[:, :, None] * t[:, None, :]) / T[:, None, None]
        dl = (l0 / self.EA)[:, None] * t  # (k, 3)
        dcm = sigma * 0.5 * (t[:, :, None] * dl[:, None, :] + length[:, None, None] * dt)
        U = self.wind.speed_at(z)
        dUdz = _dspeed_dz(self.wind, z)
        rho = self.air(z)
        drho = _ddensity_dz(self.air, z)
        e = self.wind.direction
        u = U[:, None] * e
        du = e[None, :, None] * (dUdz[:, None] * dcm[:, 2, :])[:, None, :]
        ut = np.einsum("ki,ki->k", u, t)
        un = u - ut[:, None] * t
        proj = eye - t[:, :, None] * t[:, None, :]
        dun = (np.einsum("kij,kjl->kil", proj, du)
               - np.einsum("kij,kjl->kil", t[:, :, None] * u[:, None, :] + ut[:, None, None] * eye, dt))
        s = np.linalg.norm(un, axis=1)
        s_safe = np.where(s > 0, s, 1.0)
        ds = np.einsum("ki,kij->kj", un, dun) / s_safe[:, None]
        drho_q = drho[:, None] * dcm[:, 2, :]
        D = (self.c * rho * length * s)[:, None] * un
        dD = self.c * (un[:, :, None] * (s * length)[:, None, None] * drho_q[:, None, :]
                       + un[:, :, None] * (rho * s)[:, None, None] * dl[:, None, :]
                       + un[:, :, None] * (rho * length)[:, None, None] * ds[:, None, :]
                       + (rho * length * s)[:, None, None] * dun)
        return D, dD, t, length

    def solve(self, F_known, p_known, l0, sigma, q0=None):
        """Solve one segment for each of k cables at once. Returns (q, F_other, p_other, D)."""
        k = F_known.shape[0]
        W = np.zeros((k, 3))
        W[:, 2] = -self.w * l0
        q = (-sigma * (F_known + 0.5 * W)) if q0 is None else q0.copy()
        for _ in range(50):
            D, dD, t, length = self.drag(q, p_known, l0, sigma)
            r = sigma * q + F_known + 0.5 * (D + W)
            if np.max(np.abs(r)) <= 1e-9 * max(1.0, float(np.max(np.abs(F_known)))):
                break
            J = sigma * np.eye(3) + 0.5 * dD
            q = q - np.linalg.solve(J, r[:, :, None])[:, :, 0]
        else:
            raise StaticsError("segment profile (Eq. 3.7) did not converge")
        F_other = sigma * q - 0.5 * (D + W)
        p_other = p_known + sigma * length[:, None] * t
        return q, F_other, p_other, D


def _dspeed_dz(wind, z):
    h = np.asarray(z, dtype=float)
    inside = (h > 0) & (h < wind.gradient_height)
    hs = np.where(inside, h, 1.0)
    return np.where(inside, wind.speed_at(hs) * wind.exponent / hs, 0.0)


def _ddensity_dz(air, z):
    z = np.asarray(z, dtype=float)
    if air.model == "constant":
        return np.zeros_like(z)
    base = 1.0 - air.lapse * z / air.T0
    return -air.rho0 * air.exponent * (air.lapse / air.T0) * base ** (air.exponent - 1.0)


# --------------------------------------------------------------------------------------------

def _body_forces(model: SystemModel, pos: np.ndarray, which: int) -> np.ndarray:
    """Steady external force on the payload (which=0) or the aerostat (which=1) at rest in the
    mean wind: the dynamics' body loads (dynamics.body_loads)."""
    rho = model.air(np.array([pos[2], pos[2]]))
    u = model.mean_wind.velocity(np.array([pos, pos]))
    return body_loads(model, rho, u)[which]


def _pointing(model: SystemModel, zenith_deg, azimuth_deg):
    p = model.scenario.pointing
    za = p.zenith_deg if zenith_deg is None else zenith_deg
    az = p.azimuth_deg if azimuth_deg is None else azimuth_deg
    check_pointing(za, az, p.max_zenith_deg)
    return desired_cp(model.scenario.geometry.focal_radius, za, az)


def no_wind_objective(number: int, H, V, L0, dist):
    """Table 4.2's no-wind objectives (1-4) and Section 4.2.8's objective 5, with their
    gradients in (H, V, L0): (f, df/dH, df/dV, df/dL0). T_i = sqrt(H_i^2 + V_i^2) is the top
    tension, d_i the winch-to-CP distance. Objective 2 is Eq. 4.7."""
    T = np.sqrt(H * H + V * V)
    z = np.zeros_like(H)
    if number == 1:
        return float(T.sum()), H / T, V / T, z
    if number == 2:
        return float(np.sum(T * T)), 2 * H, 2 * V, z
    if number == 3:
        return float(np.sum(L0 * L0)), z, z, 2 * L0
    if number == 4:
        return float(np.sum((L0 / dist) ** 2)), z, z, 2 * L0 / dist ** 2
    if number == 5:
        e = np.zeros_like(H)
        e[0] = 1.0
        return float(T[0] ** 2), 2 * H * e, 2 * V * e, z
    raise ValueError(f"no-wind objective {number} is not one of 1-5")


def _block_b_optimize(objective, span, rise, e_h, W_p, T_lz, EA, w, dist, x0):
    """Block B as Section 4.2.5's optimisation: minimise the objective over (H, V, L0) subject
    to the CP balance (Eq. 4.8), the catenaries (Eq. 4.9) and V_i >= W_i (Eq. 4.10)."""
    n = span.size
    scale = max(1.0, float(np.max(np.abs(x0[:2 * n]))))  # forces ~1e4 N, lengths ~1e3 m

    def unpack(y):
        return y[:n] * scale, y[n:2 * n] * scale, y[2 * n:]

    def f(y):
        H, V, L0 = unpack(y)
        val, gH, gV, gL = objective(H, V, L0, dist)
        s0 = scale * scale
        return val / s0, np.concatenate([gH * scale, gV * scale, gL]) / s0

    def eq(y):
        H, V, L0 = unpack(y)
        l, h, _ = catenary(H, V, L0, EA, w)
        return np.concatenate([l - span, h - rise,
                               [np.sum(H * e_h[:, 0]) / scale, np.sum(H * e_h[:, 1]) / scale,
                                (-np.sum(V) - W_p + T_lz) / scale]])

    def eq_jac(y):
        H, V, L0 = unpack(y)
        _, _, Jc = catenary(H, V, L0, EA, w)
        J = np.zeros((2 * n + 3, 3 * n))
        i = np.arange(n)
        for r, rows in ((0, i), (1, n + i)):
            J[rows, i] = Jc[:, r, 0] * scale
            J[rows, n + i] = Jc[:, r, 1] * scale
            J[rows, 2 * n + i] = Jc[:, r, 2]
        J[2 * n, :n], J[2 * n + 1, :n], J[2 * n + 2, n:2 * n] = e_h[:, 0], e_h[:, 1], -1.0
        return J

    def slack(y):  # Eq. 4.10: V_i - W_i >= 0
        H, V, L0 = unpack(y)
        return (V - w * L0) / scale

    def slack_jac(y):
        J = np.zeros((n, 3 * n))
        i = np.arange(n)
        J[i, n + i] = 1.0
        J[i, 2 * n + i] = -w / scale
        return J

    y0 = np.concatenate([x0[:2 * n] / scale, x0[2 * n:]])
    res = minimize(f, y0, jac=True, method="SLSQP",
                   constraints=[{"type": "eq", "fun": eq, "jac": eq_jac},
                                {"type": "ineq", "fun": slack, "jac": slack_jac}],
                   options={"maxiter": 500, "ftol": 1e-15})
    viol = np.max(np.abs(eq(res.x)))
    if viol > 1e-7 or np.min(slack(res.x)) < -1e-9:
        raise StaticsError(f"no-wind analysis (Block B, Section 4.2.5) found no feasible "
                           f"equilibrium: {res.message} (largest constraint violation {viol:.3g})")
    H, V, L0 = unpack(res.x)
    return H, V, L0, int(res.nit)


def _block_f_optimize(R, d, L0, EA, max_iter: int = 30):
    """Block F as Section 4.2.5's optimisation: the length changes of least square sum
    (Eq. 4.12) that cancel the CP resultant R (Eq. 4.11).

    With g(dL) = 0 the constraint and J its Jacobian, the optimum satisfies g = 0 and
    dL = J^T lambda (the objective's gradient 2 dL lies in the constraint normals' span). Each
    step takes the least-norm solution of the linearised constraint, J dL' = J dL - g; a fixed
    point satisfies both conditions, and the steps converge quadratically (2-5 here). SLSQP
    gives the same point (to 1e-9 m, with the larger optimality residual: test_six_tethers),
    but its stopping test is on the objective's change, which meets round-off first: it ran to
    its iteration limit on nearly every call, 20-50 times the work. It remains the fallback
    should the steps not settle."""
    def eq(dL):
        return R - EA * (d.T @ (dL / (L0 * (L0 + dL))))

    def eq_jac(dL):
        return -EA * d.T * (1.0 / (L0 + dL) ** 2)[None, :]

    dL = np.linalg.lstsq(eq_jac(np.zeros_like(L0)), -R, rcond=None)[0]  # the linearised answer
    for _ in range(max_iter):
        J = eq_jac(dL)
        new = np.linalg.lstsq(J, J @ dL - eq(dL), rcond=None)[0]
        step = float(np.max(np.abs(new - dL)))
        dL = new
        if step <= 1e-13 * max(1.0, float(np.max(np.abs(dL)))):
            if np.max(np.abs(eq(dL))) <= 1e-6:
                return dL
            break
    res = minimize(lambda x: (float(x @ x), 2 * x), dL, jac=True, method="SLSQP",
                   constraints=[{"type": "eq", "fun": eq, "jac": eq_jac}],
                   options={"maxiter": 200, "ftol": 1e-18})
    if np.max(np.abs(eq(res.x))) > 1e-6:
        raise StaticsError(f"length adjustment (Block F, Eq. 4.11) failed: {res.message}")
    return res.x


def fitzsimmons(model: SystemModel, cp: np.ndarray, progress=None, solver: str | None = None,
                objective: int | None = None) -> Equilibrium:
    """Fitzsimmons' statics, Blocks A-G of Fig. 3.2, for the desired CP. ``solver``: "newton"
    (three tethers: Blocks B and F square) or "optimize" (Section 4.2.5); default the
    scenario's ``statics.block_solver``. ``objective``: Block B's no-wind objective (Table 4.2
    numbers 1-4, 5 = T_1^2), default ``statics.no_wind_objective``."""
    scn = model.scenario
    st = scn.statics
    nt, nts = model.n_tethers, model.n_tether_segments
    solver = st.block_solver if solver is None else solver
    objective = st.no_wind_objective if objective is None else objective
    if solver == "newton" and nt != 3:
        raise StaticsError(f"'statics.block_solver' newton solves the determinate 3-tether system; "
                           f"this one has {nt} tethers: use 'optimize' (Section 4.2.5)")
    tether, leash = scn.tether, scn.leash
    EA, w = tether.axial_stiffness, tether.linear_density * model.gravity
    winches = model.winches
    g = model.gravity

    # Block A: the CP, the payload and a first estimate of the leash pull (vertical, no wind).
    z_a = cp[2] + leash.length
    rho_a = float(model.air(z_a))
    T_lz = (model.buoyancy(np.array([rho_a, rho_a]))[1] - model.body_weight[1] - leash.linear_density * g * leash.length)
    W_p = model.body_weight[0]
    if T_lz <= W_p:
        raise StaticsError(f"the aerostat's net lift {T_lz:.0f} N cannot hold the payload "
                           f"({W_p:.0f} N)")

    tops, leash_end, payload_q = platform_targets(model, cp)

    # Block B: no-wind elastic catenaries (Eq. 3.1) with the CP balance (Eq. 3.2).
    d = winches - tops  # CP (or the tether's attachment point) to winch (Fig. 3.4)
    dist = np.linalg.norm(d, axis=1)
    horiz = np.linalg.norm(d[:, :2], axis=1)
    e_h = d[:, :2] / horiz[:, None]  # horizontal unit vector from the CP toward each winch
    span, rise = horiz, tops[:, 2] - winches[:, 2]
    A = (d / dist[:, None]).T  # Eq. 3.3
    # the straight-line tensions (least-norm when redundant: a start for the optimiser)
    T0 = np.linalg.lstsq(A, np.array([0.0, 0.0, -T_lz + W_p]), rcond=None)[0]
    if np.any(T0 <= 0):
        raise StaticsError(f"no equilibrium with all tethers taut at CP {cp.round(3).tolist()}: "
                           f"straight-line tensions {T0.round(0).tolist()} N")
    HV = A * T0  # Eq. 3.4: columns (H_x, H_y, V) per tether, pointing from CP to winch
    H0 = np.linalg.norm(HV[:2], axis=0)
    V0 = -HV[2]  # vertical pull on the CP is downward; V is its magnitude
    x0 = np.concatenate([H0, V0, 0.99 * dist])  # Eq. 3.5

    def block_b(x):  # the square Newton form (three tethers)
        H, V, L0 = x[:3], x[3:6], x[6:9]
        l, h, Jc = catenary(H, V, L0, EA, w)
        r = np.concatenate([l - span, h - rise,
                            [np.sum(H * e_h[:, 0]), np.sum(H * e_h[:, 1]), -np.sum(V) - W_p + T_lz]])
        J = np.zeros((9, 9))
        for i in range(3):
            J[i, [i, 3 + i, 6 + i]] = Jc[i, 0]
            J[3 + i, [i, 3 + i, 6 + i]] = Jc[i, 1]
        J[6, 0:3], J[7, 0:3], J[8, 3:6] = e_h[:, 0], e_h[:, 1], -1.0
        return r, J

    if solver == "newton":
        try:
            xb, _, it_b = newton(block_b, x0, tol=1e-6)
        except NewtonFailure as exc:
            raise StaticsError(f"no-wind analysis (Block B) failed: {exc}") from None
        H, V, L0 = xb[:3], xb[3:6], xb[6:9]
    else:
        H, V, L0, it_b = _block_b_optimize(
            lambda H, V, L0, dist: no_wind_objective(objective, H, V, L0, dist),
            span, rise, e_h, W_p, T_lz, EA, w, dist, x0)

    # Block C: winch force on each tether's lower end (Eq. 3.6).
    F_winch = np.column_stack([H * e_h[:, 0], H * e_h[:, 1], -(V - w * L0)])

    march_t = _SegmentMarch(model, tether)
    march_l = _SegmentMarch(model, leash)
    nls = model.n_leash_segments

    def tether_profiles(L0, F_winch):
        """Block D for the main tethers: march from each winch; returns node positions (k, n+1, 3),
        the force on the CP from each tether, axial tensions, and the winch force used."""
        l0s = L0 / nts
        F = F_winch.copy()
        p = winches.copy()
        nodes = [p]
        tens = []
        for _ in range(nts):
            q, F_top, p, _ = march_t.solve(F, p, l0s, +1)
            tens.append(np.linalg.norm(q, axis=1))
            nodes.append(p)
            F = -F_top
        return np.stack(nodes, axis=1), F, np.array(tens).T  # F = -F_top: force on the CP

    aero_q = []  # a streamlined aerostat's attitude at the leash top (Section 5.4.1)

    def aerostat_force(top):
        if scn.streamlined is None:
            return _body_forces(model, top, 1)
        q = streamlined.attitude(model, top)
        aero_q[:] = [q]
        return streamlined.external_load(model, top, matrix_from_quat(q))[0]

    def leash_profile(z_guess_shift):
        """Block D6: march the leash down from the aerostat (its attachment point, for a
        streamlined one); shift so its lower end is the CP (or the leash's attachment point)."""
        top = leash_end + z_guess_shift
        for _ in range(20):
            F = aerostat_force(top)
            p = top.copy()
            nodes = [p]
            tens = []
            for _ in range(nls):
                q, F_bot, p, _ = march_l.solve(F[None, :], p[None, :],
                                               np.array([leash.length / nls]), -1)
                q, F_bot, p = q[0], F_bot[0], p[0]
                tens.append(float(np.linalg.norm(q)))
                nodes.append(p)
                F = -F_bot
            shift = leash_end - p
            top = top + shift
            if np.linalg.norm(shift) < 1e-10:
                break
        nodes = np.array(nodes[::-1]) + shift  # payload to aerostat
        return nodes, F, np.array(tens[::-1])  # F = -F_bot: the leash force on the CP

    def converge_tethers(L0, F_winch):
        """D1-D5: adjust each winch force until the tether top meets the CP (Eqs. 3.8-3.12).
        Where Eq. 3.12's update does not settle (long, low-tension tethers sagging in wind: the
        six-tether system's far side), the winch forces of those tethers are found instead by
        Newton on the top's position, with a finite-difference Jacobian (beyond the thesis)."""
        F_entry = F_winch.copy()
        alpha = np.full(nt, st.alpha)
        prev = np.full(nt, np.inf)
        err = np.full(nt, np.inf)
        for inner in range(1, 0 if newton_d4 else _EQ_3_12_ITERATIONS + 1):
            nodes, F_cp, tens = tether_profiles(L0, F_winch)
            top = nodes[:, -1]
            err = np.linalg.norm(top - tops, axis=1)  # Eq. 3.8
            if np.all(err <= st.position_tolerance):
                return nodes, F_cp, tens, F_winch, inner
            # Adaptive alpha: halve where the error grew, grow by 10 % where it shrank.
            alpha = np.where(err > prev, np.maximum(alpha * 0.5, 0.05), np.minimum(alpha * 1.1, 1.0))
            prev = err
            P = top - winches
            P0 = tops - winches
            Q = alpha[:, None] * P0 + (1 - alpha[:, None]) * P  # Eq. 3.11
            nP, nQ = np.linalg.norm(P, axis=1), np.linalg.norm(Q, axis=1)
            dT = EA * (((nP / L0 - 1) / nP)[:, None] * P - ((nQ / L0 - 1) / nQ)[:, None] * Q)  # 3.12
            active = (err > st.position_tolerance)[:, None]
            F_winch = np.where(active, F_winch + dT, F_winch)
            if np.any(np.linalg.norm(F_winch, axis=1) <= 0):
                break
        settled = err <= st.position_tolerance
        F_winch = np.where(settled[:, None], F_winch, F_entry)
        newton_d4.append(True)  # the later outer iterations go straight to Newton
        for newton_it in range(1, 51):
            nodes, F_cp, tens = tether_profiles(L0, F_winch)
            r = nodes[:, -1] - tops
            err = np.linalg.norm(r, axis=1)
            if np.all(err <= st.position_tolerance):
                return nodes, F_cp, tens, F_winch, _EQ_3_12_ITERATIONS + newton_it
            J = np.empty((nt, 3, 3))
            for c in range(3):
                h = 1e-6 * np.maximum(np.linalg.norm(F_winch, axis=1), 1.0)
                Fp = F_winch.copy()
                Fp[:, c] += h
                J[:, :, c] = (tether_profiles(L0, Fp)[0][:, -1] - nodes[:, -1]) / h[:, None]
            step = np.linalg.solve(J, -r[:, :, None])[:, :, 0]
            # damp a step that would change a winch force by more than half of it
            limit = 0.5 * np.linalg.norm(F_winch, axis=1)
            scale = np.minimum(1.0, limit / np.maximum(np.linalg.norm(step, axis=1), 1e-300))
            active = (err > st.position_tolerance)[:, None]
            F_winch = np.where(active, F_winch + scale[:, None] * step, F_winch)
        raise StaticsError(f"tether tops did not reach the CP (Block D4): {np.max(err):.3g} m off "
                           f"after Eq. 3.12 and Newton")

    newton_d4: list = []  # non-empty once Eq. 3.12 has failed to settle in this solve
    leash_nodes, F_leash, leash_tens = leash_profile(np.array([0.0, 0.0, leash.length]))
    F_payload = _body_forces(model, cp, 0)
    inner_total = 0
    for it in range(1, st.max_iterations + 1):
        nodes, F_cp, tens, F_winch, inner = converge_tethers(L0, F_winch)
        inner_total += inner
        if np.any(tens <= 0):
            raise StaticsError("a tether segment is slack: no taut equilibrium for this pointing")
        R = F_cp.sum(axis=0) + F_leash + F_payload  # Block E
        res = float(np.linalg.norm(R))
        tol = st.force_tolerance if it <= st.relax_after_iterations else st.relaxed_force_tolerance
        if progress:
            progress(it, res)
        if res <= tol:  # Eq. 3.13
            break

        # Block F: unstretched-length changes that cancel the resultant (Eqs. 3.14-3.16).
        def block_f(dL):
            r = R - EA * (d.T @ (dL / (L0 * (L0 + dL))))
            J = -EA * d.T * (1.0 / (L0 + dL) ** 2)[None, :]
            return r, J
        if solver == "newton":
            try:
                dL, _, _ = newton(block_f, np.zeros(3), tol=1e-9)
            except NewtonFailure as exc:
                raise StaticsError(f"length adjustment (Block F) failed: {exc}") from None
        else:
            dL = _block_f_optimize(R, d, L0, EA)
        L0 = L0 + dL
    else:
        raise StaticsError(f"CP force did not converge in {st.max_iterations} iterations "
                           f"(|sum F| = {res:.3g} N)")

    # Block G: assemble the dynamic model's state from the profiles.
    X = np.empty((model.n_free, 3))
    for i in range(nt):
        X[model.tether_nodes[i, 1:-1]] = nodes[i, 1:-1]
    X[model.payload] = cp
    X[model.leash_nodes[1:]] = leash_nodes[1:]
    attitudes = None
    if payload_q is not None:
        attitudes = tuple(payload_q if rn.node == model.payload and rn.aero is None
                          else np.array([1.0, 0, 0, 0]) for rn in model.rigid)
    if aero_q:  # the leash's top is the attachment; the node is the centre of mass
        j, rn = streamlined.aerostat_node(model)
        X[model.aerostat] -= matrix_from_quat(aero_q[0]) @ rn.aero.leash_attachment
        attitudes = tuple(aero_q[0] if k == j else (np.array([1.0, 0, 0, 0]) if attitudes is None
                                                     else attitudes[k])
                          for k in range(len(model.rigid)))
    l0 = model.equal_segment_lengths(L0)
    seg_t = np.empty(model.n_segments)
    seg_t[model.tether_segments] = tens
    seg_t[model.leash_segments] = leash_tens
    return Equilibrium(
        method="fitzsimmons", desired_cp=cp, positions=X, l0=l0, residual_force=res,
        iterations=it, segment_tension=seg_t,
        winch_tensions=np.linalg.norm(F_winch, axis=1),
        top_tensions=np.linalg.norm(F_cp, axis=1),
        leash_tension=float(np.linalg.norm(F_leash)),
        details={"inner_iterations": inner_total, "no_wind_iterations": it_b,
                 "block_solver": solver, "no_wind_objective": None if solver == "newton" else objective},
        attitudes=attitudes)
