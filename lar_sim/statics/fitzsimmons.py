"""Fitzsimmons' statics of the triple-tethered system, Blocks A-G of Fig. 3.2 (thesis Chapter 3).

A no-wind elastic catenary analysis (Eqs. 3.1-3.5) gives unstretched lengths and top tensions;
the winch force follows (Eq. 3.6); each tether's profile in wind is marched segment by segment
from the winch (Eq. 3.7, Newton with an analytic Jacobian) and the winch force adjusted until
its top meets the CP (Eqs. 3.8-3.12); the leash is marched down from the aerostat (Block D6);
the resultant at the CP (Eq. 3.13) drives a length adjustment (Eqs. 3.14-3.16) until it
vanishes. The procedure lumps each segment's mass at its midpoint (Fig. 3.1).
"""

from __future__ import annotations

import numpy as np

from lar_sim.errors import StaticsError
from lar_sim.physics.geometry import check_pointing, desired_cp
from lar_sim.physics.model import SystemModel
from lar_sim.statics.equilibrium import Equilibrium
from lar_sim.statics.numerics import NewtonFailure, newton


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
        D, _, t, length = self.drag(q, p_known, l0, sigma)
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
    """Steady external force on the payload (which=0) or the aerostat (which=1) at rest."""
    rho = float(model.air(pos[2]))
    u = model.mean_wind.velocity(pos[None, :])[0]
    F = 0.5 * rho * model.body_drag_area[which] * np.linalg.norm(u) * u
    F[2] += (model.body_buoyancy[which] * rho / model.buoyancy_reference_density
             - model.body_mass[which] * model.gravity)
    return F


def _pointing(model: SystemModel, zenith_deg, azimuth_deg):
    p = model.scenario.pointing
    za = p.zenith_deg if zenith_deg is None else zenith_deg
    az = p.azimuth_deg if azimuth_deg is None else azimuth_deg
    check_pointing(za, az, p.max_zenith_deg)
    return desired_cp(model.scenario.geometry.focal_radius, za, az)


def fitzsimmons(model: SystemModel, cp: np.ndarray, progress=None) -> Equilibrium:
    """Fitzsimmons' statics, Blocks A-G of Fig. 3.2, for the desired CP."""
    scn = model.scenario
    st = scn.statics
    nt, nts = model.n_tethers, model.n_tether_segments
    if nt != 3:
        raise StaticsError(f"the Fitzsimmons statics is determinate for 3 tethers, not {nt}")
    tether, leash = scn.tether, scn.leash
    EA, w = tether.axial_stiffness, tether.linear_density * model.gravity
    winches = model.winches
    g = model.gravity

    # Block A: the CP, the payload and a first estimate of the leash pull (vertical, no wind).
    z_a = cp[2] + leash.length
    rho_a = float(model.air(z_a))
    T_lz = (model.body_buoyancy[1] * rho_a / model.buoyancy_reference_density
            - model.body_mass[1] * g - leash.linear_density * g * leash.length)
    W_p = model.body_mass[0] * g
    if T_lz <= W_p:
        raise StaticsError(f"the aerostat's net lift {T_lz:.0f} N cannot hold the payload "
                           f"({W_p:.0f} N)")

    # Block B: no-wind elastic catenaries (Eq. 3.1) with the CP balance (Eq. 3.2).
    d = winches - cp  # CP to winch (Fig. 3.4)
    dist = np.linalg.norm(d, axis=1)
    horiz = np.linalg.norm(d[:, :2], axis=1)
    e_h = d[:, :2] / horiz[:, None]  # horizontal unit vector from the CP toward each winch
    span, rise = horiz, cp[2] - winches[:, 2]
    A = (d / dist[:, None]).T  # Eq. 3.3
    T0 = np.linalg.solve(A, np.array([0.0, 0.0, -T_lz + W_p]))
    if np.any(T0 <= 0):
        raise StaticsError(f"no equilibrium with all tethers taut at CP {cp.round(3).tolist()}: "
                           f"straight-line tensions {T0.round(0).tolist()} N")
    HV = A * T0  # Eq. 3.4: columns (H_x, H_y, V) per tether, pointing from CP to winch
    H0 = np.linalg.norm(HV[:2], axis=0)
    V0 = -HV[2]  # vertical pull on the CP is downward; V is its magnitude
    x0 = np.concatenate([H0, V0, 0.99 * dist])  # Eq. 3.5

    def block_b(x):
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

    try:
        xb, _, it_b = newton(block_b, x0, tol=1e-6)
    except NewtonFailure as exc:
        raise StaticsError(f"no-wind analysis (Block B) failed: {exc}") from None
    H, V, L0 = xb[:3], xb[3:6], xb[6:9]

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

    def leash_profile(z_guess_shift):
        """Block D6: march the leash down from the aerostat; shift so its lower end is the CP."""
        top = cp + z_guess_shift
        for _ in range(20):
            F = _body_forces(model, top, 1)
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
            shift = cp - p
            top = top + shift
            if np.linalg.norm(shift) < 1e-10:
                break
        nodes = np.array(nodes[::-1]) + shift  # payload to aerostat
        return nodes, F, np.array(tens[::-1])  # F = -F_bot: the leash force on the CP

    def converge_tethers(L0, F_winch):
        """D1-D5: adjust each winch force until the tether top meets the CP (Eqs. 3.8-3.12)."""
        alpha = np.full(nt, st.alpha)
        prev = np.full(nt, np.inf)
        for inner in range(1, 500):
            nodes, F_cp, tens = tether_profiles(L0, F_winch)
            top = nodes[:, -1]
            err = np.linalg.norm(top - cp, axis=1)  # Eq. 3.8
            if np.all(err <= st.position_tolerance):
                return nodes, F_cp, tens, F_winch, inner
            # Adaptive alpha: halve where the error grew, grow by 10 % where it shrank.
            alpha = np.where(err > prev, np.maximum(alpha * 0.5, 0.05), np.minimum(alpha * 1.1, 1.0))
            prev = err
            P = top - winches
            P0 = cp - winches
            Q = alpha[:, None] * P0 + (1 - alpha[:, None]) * P  # Eq. 3.11
            nP, nQ = np.linalg.norm(P, axis=1), np.linalg.norm(Q, axis=1)
            dT = EA * (((nP / L0 - 1) / nP)[:, None] * P - ((nQ / L0 - 1) / nQ)[:, None] * Q)  # 3.12
            active = (err > st.position_tolerance)[:, None]
            F_winch = np.where(active, F_winch + dT, F_winch)
            if np.any(np.linalg.norm(F_winch, axis=1) <= 0):
                raise StaticsError("a tether went slack while matching the CP (Block D5)")
        raise StaticsError("tether tops did not reach the CP (Block D4) in 500 iterations")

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
        try:
            dL, _, _ = newton(block_f, np.zeros(3), tol=1e-9)
        except NewtonFailure as exc:
            raise StaticsError(f"length adjustment (Block F) failed: {exc}") from None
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
        details={"inner_iterations": inner_total, "no_wind_newton_iterations": it_b})
