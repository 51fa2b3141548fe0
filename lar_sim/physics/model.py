"""The lumped-mass model of the multi-tethered aerostat system (thesis Section 4.1, Fig. 4.1).

Immutable topology and parameters, built once from a Scenario. Each main tether has
``tether.segments`` segments (nodes 0..n, node 0 the winch, fixed; node n the payload) and the
leash ``leash.segments`` segments (node 0 the payload, the last node the aerostat). With
3 x 10 + 2 segments this gives the thesis' 30 free nodes and 180 first-order ODEs.

Free nodes are stored in one (N, 3) array, in this order: the internal nodes of tether 1, of
tether 2, ..., the payload, the internal leash nodes, the aerostat. The fixed winch nodes follow
them in the "extended" node array used to index segment ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lar_sim.physics.aerostat import StreamlinedAerostat
from lar_sim.physics.environment import AirDensity, MeanWind
from lar_sim.physics.geometry import winch_positions
from lar_sim.physics.rigid_body import RigidBody
from lar_sim.physics.wake import WAKE_STATES, WakeOscillator
from lar_sim.scenario import Aerostat, Scenario, Sphere


def _frozen(a) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class RigidNode:
    """A free node that is a rigid body's centre of mass: the body (inertia, body-frame
    attachment points) and where its attachments enter the segment arrays. Segment ends on an
    attachment sit at r + R p instead of r; their tension and half-segment loads act there,
    and so give the moment of Eq. 4.14 about the centre."""

    node: int  # free-node index of the centre of mass
    body: RigidBody
    attach_gather: np.ndarray  # (2 n_seg + 2, k): world attachment offsets -> segment vectors, midpoints
    attach_tension: np.ndarray  # (k, n_seg): segment tension vectors -> force at each attachment
    attach_load: np.ndarray  # (k, n_seg + 2): segment loads -> the half lumped at each attachment
    # A streamlined aerostat's aerodynamics (lar_sim.physics.aerostat.StreamlinedAerostat), whose
    # loads and body-frame added mass (m_11, m_22, m_33 of Section 5.2.5) the dynamics add.
    aero: object = None


@dataclass(frozen=True, eq=False)
class SystemModel:
    scenario: Scenario
    n_tethers: int
    n_tether_segments: int
    n_leash_segments: int
    n_free: int
    payload: int  # index of the payload (CP) node among the free nodes
    aerostat: int  # index of the aerostat node
    winches: np.ndarray  # (n_tethers, 3)
    seg_a: np.ndarray  # (n_seg,) extended index of each segment's lower end
    seg_b: np.ndarray  # (n_seg,) extended index of each segment's upper end
    seg_cable: np.ndarray  # (n_seg,) tether number 0..n-1, or -1 for the leash
    EA: np.ndarray  # (n_seg,) axial stiffness [N]
    mu: np.ndarray  # (n_seg,) mass per unstretched metre [kg/m]
    diameter: np.ndarray  # (n_seg,)
    cd: np.ndarray  # (n_seg,) normal drag coefficient
    cv: np.ndarray  # (n_seg,) internal damping C_v of Eq. 4.3 [N s/m]
    ca: np.ndarray  # (n_seg,) added-mass coefficient
    tether_segments: np.ndarray  # (n_tethers, n_ts) segment indices, bottom to top
    leash_segments: np.ndarray  # (n_ls,) segment indices, payload to aerostat
    tether_nodes: np.ndarray  # (n_tethers, n_ts + 1) extended node indices, winch to payload
    leash_nodes: np.ndarray  # (n_ls + 1,) extended node indices, payload to aerostat
    incidence: np.ndarray  # (n_ext, 2 n_seg): sums end forces [f_a; f_b] onto nodes
    mass_incidence: np.ndarray  # (n_free, n_seg): half of each segment onto each free end
    body_nodes: np.ndarray  # (2,) [payload, aerostat]
    body_mass: np.ndarray  # (2,) [kg]
    body_drag_area: np.ndarray  # (2,) Cd * frontal area [m^2]
    body_added_volume: np.ndarray  # (2,) Ca * volume [m^3]
    body_buoyancy: np.ndarray  # (2,) buoyancy at the reference density [N]
    buoyancy_reference_density: float
    gravity: float
    air: AirDensity
    mean_wind: MeanWind
    # Linear maps of the hot path (so the right-hand side is a few matrix products):
    gather: np.ndarray  # (2 n_seg + 2, n_free): X -> [segment vectors; midpoints; body positions]
    gather_fixed: np.ndarray  # (2 n_seg + 2, 3): the winches' contribution to the same rows
    scatter_tension: np.ndarray  # (n_free, n_seg): segment tension vectors -> node forces
    scatter_load: np.ndarray  # (n_free, n_seg + 2): half of each segment load per end; bodies
    drag_coef: np.ndarray  # (n_seg + 2,) 0.5 Cd d per segment (per metre), then 0.5 Cd A per body
    segment_weight_per_l0: np.ndarray  # (n_seg,) mu g
    body_weight: np.ndarray  # (2,) m g
    body_buoyancy_per_rho: np.ndarray  # (2,) buoyancy / reference density (scaled with the air)
    body_buoyancy_fixed: np.ndarray  # (2,) buoyancy that does not scale with the air density [N]
    rigid: tuple = ()  # RigidNode of each free node that is a 6-DOF body (attitude states follow V)
    wake: object = None  # the sphere aerostat's WakeOscillator (lar_sim.physics.wake), or None

    @property
    def n_segments(self) -> int:
        return int(self.seg_a.size)

    @property
    def n_ext(self) -> int:
        return self.n_free + self.n_tethers

    @property
    def n_states(self) -> int:
        """X and V of every free node, (q, omega_body) of each rigid body, then the wake."""
        return 6 * self.n_free + 7 * len(self.rigid) + (WAKE_STATES if self.wake is not None else 0)

    def buoyancy(self, rho) -> np.ndarray:
        """(2,) buoyancy of the payload and the aerostat at air densities rho (2,) [N]."""
        return self.body_buoyancy_per_rho * rho + self.body_buoyancy_fixed

    def extended(self, X: np.ndarray) -> np.ndarray:
        """Free node positions followed by the fixed winch positions."""
        return np.concatenate([X, self.winches])

    def tether_lengths(self, l0: np.ndarray) -> np.ndarray:
        """Total unstretched length of each main tether."""
        return l0[self.tether_segments].sum(axis=1)

    def lowermost(self) -> np.ndarray:
        """Segment index of each tether's lowermost segment (l_u1 of Eq. 4.6)."""
        return self.tether_segments[:, 0]

    def equal_segment_lengths(self, tether_lengths) -> np.ndarray:
        """Per-segment unstretched lengths: each tether split equally, the leash as prescribed."""
        l0 = np.empty(self.n_segments)
        l0[self.tether_segments] = np.asarray(tether_lengths, float)[:, None] / self.n_tether_segments
        l0[self.leash_segments] = self.scenario.leash.length / self.n_leash_segments
        return l0


def build(scn: Scenario) -> SystemModel:
    nt = scn.n_tethers
    nts = scn.tether.segments
    nls = scn.leash.segments
    n_internal = nts - 1
    payload = nt * n_internal
    n_free = payload + 1 + (nls - 1) + 1
    aerostat = n_free - 1
    winch_base = n_free  # extended index of winch 0

    tether_nodes = np.empty((nt, nts + 1), dtype=np.intp)
    for i in range(nt):
        tether_nodes[i, 0] = winch_base + i
        tether_nodes[i, 1:nts] = i * n_internal + np.arange(n_internal)
        tether_nodes[i, nts] = payload
    leash_nodes = np.concatenate([[payload], payload + 1 + np.arange(nls - 1), [aerostat]])

    seg_a = np.concatenate([tether_nodes[:, :-1].ravel(), leash_nodes[:-1]])
    seg_b = np.concatenate([tether_nodes[:, 1:].ravel(), leash_nodes[1:]])
    n_seg = seg_a.size
    seg_cable = np.concatenate([np.repeat(np.arange(nt), nts), np.full(nls, -1)])
    tether_segments = np.arange(nt * nts).reshape(nt, nts)
    leash_segments = nt * nts + np.arange(nls)

    def per_segment(attr):
        return np.where(seg_cable >= 0, getattr(scn.tether, attr), getattr(scn.leash, attr))

    t, lsh = scn.tether, scn.leash
    EA = np.where(seg_cable >= 0, t.axial_stiffness, lsh.axial_stiffness)
    mu = np.where(seg_cable >= 0, t.linear_density, lsh.linear_density)

    n_ext = n_free + nt
    incidence = np.zeros((n_ext, 2 * n_seg))
    incidence[seg_a, np.arange(n_seg)] = 1.0
    incidence[seg_b, n_seg + np.arange(n_seg)] = 1.0
    mass_incidence = 0.5 * (incidence[:n_free, :n_seg] + incidence[:n_free, n_seg:])

    air = AirDensity.from_scenario(scn.atmosphere)
    inc_a, inc_b = incidence[:, :n_seg], incidence[:, n_seg:]  # (n_ext, n_seg)
    body_sel = np.zeros((2, n_ext))
    body_sel[0, payload] = body_sel[1, aerostat] = 1.0
    gather_ext = np.vstack([(inc_b - inc_a).T, 0.5 * (inc_a + inc_b).T, body_sel])
    winch_xyz = winch_positions(scn.tethers)
    scatter_load = np.hstack([mass_incidence, body_sel[:, :n_free].T])
    bodies: tuple[Sphere, Aerostat] = (scn.payload, scn.aerostat)
    rigid = ()
    if scn.payload.body == "rigid":
        rigid = (_rigid_payload(scn, payload, tether_segments, leash_segments, n_seg),)
    g = scn.atmosphere.gravity
    # [payload, aerostat]: mass in the motion equations, weight, drag area, added volume, buoyancy
    mass = [b.mass for b in bodies]
    weight = [b.mass * g for b in bodies]
    drag_area = [b.drag_coefficient * b.frontal_area for b in bodies]
    added_volume = [b.added_mass_coefficient * b.volume for b in bodies]
    # The thesis gives no payload buoyancy (Section 3.1.2: gravity, drag, tethers only).
    buoyancy, ref_alt = [0.0, scn.aerostat.buoyancy], scn.aerostat.buoyancy_reference_altitude
    if scn.streamlined is not None:  # Chapter 5: a 6-DOF body with component aerodynamics
        d = scn.streamlined
        aero = _rigid_aerostat(d, aerostat, leash_segments, n_seg)
        rigid = rigid + (aero,)
        mass[1], weight[1], drag_area[1], added_volume[1] = d.mass, d.weight, 0.0, 0.0
        buoyancy, ref_alt = [0.0, d.helium_lift], d.buoyancy_reference_altitude
    rho_ref = float(air(ref_alt))
    scaled = scn.streamlined is None or scn.streamlined.buoyancy_scales_with_density
    per_rho = np.array(buoyancy) / rho_ref if scaled else np.zeros(2)
    fixed = np.zeros(2) if scaled else np.array(buoyancy)
    return SystemModel(
        scenario=scn, n_tethers=nt, n_tether_segments=nts, n_leash_segments=nls,
        n_free=n_free, payload=payload, aerostat=aerostat,
        winches=_frozen(winch_positions(scn.tethers)),
        seg_a=_frozen(seg_a), seg_b=_frozen(seg_b), seg_cable=_frozen(seg_cable),
        EA=_frozen(EA), mu=_frozen(mu), diameter=_frozen(per_segment("diameter")),
        cd=_frozen(per_segment("normal_drag_coefficient")),
        cv=_frozen(per_segment("damping_coefficient")),
        ca=_frozen(per_segment("added_mass_coefficient")),
        tether_segments=_frozen(tether_segments), leash_segments=_frozen(leash_segments),
        tether_nodes=_frozen(tether_nodes), leash_nodes=_frozen(leash_nodes),
        incidence=_frozen(incidence), mass_incidence=_frozen(mass_incidence),
        body_nodes=_frozen([payload, aerostat]),
        body_mass=_frozen(mass), body_drag_area=_frozen(drag_area),
        body_added_volume=_frozen(added_volume), body_buoyancy=_frozen(buoyancy),
        buoyancy_reference_density=rho_ref,
        gravity=g, air=air,
        mean_wind=MeanWind.from_scenario(scn.wind),
        gather=_frozen(gather_ext[:, :n_free]),
        gather_fixed=_frozen(gather_ext[:, n_free:] @ winch_xyz),
        scatter_tension=_frozen((inc_a - inc_b)[:n_free]),
        scatter_load=_frozen(scatter_load),
        drag_coef=_frozen(0.5 * np.concatenate([per_segment("normal_drag_coefficient")
                                                 * per_segment("diameter"), drag_area])),
        segment_weight_per_l0=_frozen(mu * g),
        body_weight=_frozen(weight),
        body_buoyancy_per_rho=_frozen(per_rho), body_buoyancy_fixed=_frozen(fixed),
        rigid=rigid,
        wake=None if scn.wake is None else WakeOscillator(
            diameter=scn.aerostat.diameter, area=scn.aerostat.frontal_area,
            **{k: getattr(scn.wake, k) for k in ("strouhal", "epsilon", "coupling", "lift_amplitude",
                                                 "inline_epsilon", "inline_coupling",
                                                 "drag_amplitude")}),
    )


def _rigid_payload(scn: Scenario, payload: int, tether_segments, leash_segments,
                   n_seg: int) -> RigidNode:
    """The payload as a 6-DOF platform (Section 4.3): tether i's top segment ends on attachment
    i, the leash's first segment starts on the last one (scenario tethers.attachment, payload.leash_attachment).

    The half-segment masses lumped at the attachments move with the centre (their rotary
    inertia, a few per cent of the platform's for offsets of metres, is neglected); their
    weight and drag act at the attachment."""
    tops, leash_point = scn.attachment_points()
    points = np.array(list(tops) + [leash_point], float)
    # tether i's upper end on attachment i, the leash's lower end on the last one
    A, St, Sl = _attachment_maps(n_seg, [(seg, "b") for seg in tether_segments[:, -1]]
                                 + [(leash_segments[0], "a")])
    body = RigidBody(mass=scn.payload.mass, inertia=np.diag(scn.payload.inertia),
                     attachments=points, added_mass=0.0)
    return RigidNode(node=payload, body=body, attach_gather=A, attach_tension=St,
                     attach_load=Sl)


def _attachment_maps(n_seg: int, ends) -> tuple:
    """The maps of RigidNode for attachments given as (segment, end) pairs, one per body-frame
    point in order: end "b" is the segment's upper end, "a" its lower end."""
    k = len(ends)
    A = np.zeros((2 * n_seg + 2, k))
    St = np.zeros((k, n_seg))
    Sl = np.zeros((k, n_seg + 2))
    for i, (seg, end) in enumerate(ends):
        sign = 1.0 if end == "b" else -1.0
        A[seg, i] = sign  # the segment vector b - a moves with the end's offset
        A[n_seg + seg, i] = 0.5
        St[i, seg] = -sign  # the tension pulls each end toward the other
        Sl[i, seg] = 0.5
    return _frozen(A), _frozen(St), _frozen(Sl)


def _rigid_aerostat(d, aerostat: int, leash_segments, n_seg: int) -> RigidNode:
    """The streamlined aerostat of Chapter 5 as a 6-DOF body: the leash's top segment ends on
    its leash attachment (Section 5.2.2.3); inertia Table 5.4 plus Section 5.2.5's added inertia.
    Its aerodynamics, buoyancy moment and body-frame added mass are in ``aero``."""
    aero = StreamlinedAerostat.from_data(d)
    A, St, Sl = _attachment_maps(n_seg, [(leash_segments[-1], "b")])
    body = RigidBody(mass=d.mass, inertia=aero.inertia, attachments=[aero.leash_attachment],
                     added_mass=0.0, added_inertia=aero.added_inertia)
    return RigidNode(node=aerostat, body=body, attach_gather=A, attach_tension=St,
                     attach_load=Sl, aero=aero)
