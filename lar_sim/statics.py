"""Statics of the triple-tethered system (thesis Chapter 3), then the dynamic model's own
equilibrium (beyond the thesis).

``fitzsimmons()`` follows Fitzsimmons' procedure, Blocks A-G of Fig. 3.2: a no-wind elastic
catenary analysis (Eqs. 3.1-3.5) gives unstretched lengths and top tensions; the winch force
follows (Eq. 3.6); each tether's profile in wind is marched segment by segment from the winch
(Eq. 3.7, Newton with an analytic Jacobian) and the winch force adjusted until its top meets
the CP (Eqs. 3.8-3.12); the leash is marched down from the aerostat (Block D6); the resultant
at the CP (Eq. 3.13) drives a length adjustment (Eqs. 3.14-3.16) until it vanishes.

The statics lumps each segment's mass at its midpoint (Fig. 3.1) while the dynamics lumps it
at the ends (Fig. 4.1), so the Fitzsimmons answer is not an exact equilibrium of the dynamic
model: that is the 1.5-3 mm drift of the thesis' Fig. 3.10. ``equilibrium()`` therefore
finishes with a Newton solve of the dynamic model's own equilibrium (every free node's net
force zero, the CP at the desired point, the three unstretched lengths unknown), started from
the Fitzsimmons answer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import dynamics
from .environment import WindField
from .errors import StaticsError
from .geometry import check_pointing, desired_cp
from .model import SystemModel
from .numerics import NewtonFailure, newton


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
            **self.details,
        }


# --------------------------------------------------------------------------------------------
# Block B: the elastic catenary (Eq. 3.1)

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
    return float(model.body_buoyancy[1] * rho / model.buoyancy_reference_density
                 - model.body_mass[1] * model.gravity)


__all__ = ["Equilibrium", "catenary", "equilibrium", "fitzsimmons", "refine", "net_lift"]
