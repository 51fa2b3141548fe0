"""The tethered-sphere rig that calibrates the wake oscillator (``lar-sim viv``).

Govardhan & Williamson (1997) tethered a sphere to a fixed point in steady flow and saw it
oscillate across the flow by about two diameters peak to peak. The rig is that experiment for a
scenario's sphere: the aerostat (its mass, added mass, buoyancy, drag) on its leash (a massless
elastic line of the leash's length and stiffness) anchored at a fixed point, in uniform wind of
the scenario's speed and direction, with the wake oscillators of lar_sim.physics.wake. It is
integrated with scipy's adaptive Runge-Kutta from the static lay-over and the wake's seed.
``calibrate`` finds the lift amplitude C_L0 that gives a target peak-to-peak amplitude.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from lar_sim.physics.environment import AirDensity
from lar_sim.physics.wake import WakeOscillator, initial_state
from lar_sim.scenario import Scenario


def rig_oscillator(scn: Scenario, lift_amplitude: float | None = None) -> WakeOscillator:
    w = scn.wake
    kw = {k: getattr(w, k) for k in ("strouhal", "epsilon", "coupling", "lift_amplitude",
                                     "inline_epsilon", "inline_coupling", "drag_amplitude")}
    if lift_amplitude is not None:
        kw["lift_amplitude"] = lift_amplitude
    return WakeOscillator(diameter=scn.aerostat.diameter, area=scn.aerostat.frontal_area, **kw)


def tethered_sphere(scn: Scenario, duration: float = 900.0, lift_amplitude: float | None = None,
                    sample: float = 0.5):
    """Times and the sphere's (lateral, in-line, vertical) displacements from its mean lay-over
    position (n, 3), for the rig of ``scn`` (see the module docstring)."""
    ae, leash = scn.aerostat, scn.leash
    wake = rig_oscillator(scn, lift_amplitude)
    g = scn.atmosphere.gravity
    air = AirDensity.from_scenario(scn.atmosphere)
    height = scn.geometry.focal_radius + leash.length  # where the aerostat flies
    rho = float(air(height))
    ref = float(air(ae.buoyancy_reference_altitude))
    a = math.radians(scn.wind.direction_deg)
    wind = scn.wind.speed * np.array([math.cos(a), math.sin(a), 0.0])
    m = ae.mass + ae.added_mass_coefficient * rho * ae.volume
    lift = ae.buoyancy * rho / ref - ae.mass * g
    cda = 0.5 * rho * ae.drag_coefficient * ae.frontal_area
    EA, L0 = leash.axial_stiffness, leash.length

    def rhs(t, s):
        r, v, wk = s[:3], s[3:6], s[6:]
        d = math.sqrt(r @ r)
        T = max(EA * (d - L0) / L0, 0.0)
        u = wind - v
        F = -T * r / d + cda * math.sqrt(u @ u) * u + np.array([0.0, 0.0, lift])
        F = F + wake.force(u, rho, wk)
        acc = F / m
        return np.concatenate([v, acc, wake.rate(u, wk, acc)])

    drag = cda * scn.wind.speed ** 2
    pull = math.hypot(drag, lift)
    r0 = (L0 + L0 * pull / EA) * np.array([drag * math.cos(a), drag * math.sin(a), lift]) / pull
    s0 = np.concatenate([r0, np.zeros(3), initial_state()])
    ts = np.arange(0.0, duration + 1e-9, sample)
    sol = solve_ivp(rhs, (0.0, duration), s0, t_eval=ts, rtol=1e-8, atol=1e-8, max_step=0.5)
    across = np.array([-math.sin(a), math.cos(a), 0.0])
    along = np.array([math.cos(a), math.sin(a), 0.0])
    r = sol.y[:3].T - r0
    return sol.t, np.column_stack([r @ across, r @ along, r[:, 2]])


def amplitude(scn: Scenario, lift_amplitude: float | None = None, duration: float = 900.0) -> float:
    """Peak-to-peak lateral amplitude of the rig over the second half of the run, in diameters."""
    t, d = tethered_sphere(scn, duration, lift_amplitude)
    late = t >= duration / 2
    return float(np.ptp(d[late, 0]) / scn.aerostat.diameter)


def calibrate(scn: Scenario, target: float = 2.0, lo: float = 0.02, hi: float = 1.0) -> float:
    """The lift amplitude C_L0 at which the rig's peak-to-peak amplitude is ``target`` diameters."""
    return float(brentq(lambda c: amplitude(scn, c) - target, lo, hi, xtol=1e-4))


def with_wake(scn: Scenario) -> Scenario:
    """The scenario with the sphere's wake oscillator on."""
    if scn.wake is not None:
        return scn
    return scn.with_overrides(**{"aerostat.vortex_shedding": "wake_oscillator"})
