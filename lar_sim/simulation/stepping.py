"""The ROS-free simulation loop: the dynamics, the winches and the control period.

One control period is the unit of exchange with controllers (headless or ROS nodes alike): at
t_k the simulator reports its measurements, each winch takes its latest length command, and the
dynamics advance by one period in fixed RK4 steps with each winch reeling at a rate held over
the period. The headless run and the lockstep ROS bring-up drive this same object, so their
results agree to round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lar_sim.errors import ScenarioError, SimulationError
from lar_sim.physics import dynamics
from lar_sim.physics.environment import WindField
from lar_sim.physics.geometry import cp_error, focal_plane_basis, pointing_of
from lar_sim.physics.model import SystemModel
from lar_sim.scenario import Winch as WinchConfig
from lar_sim.simulation.integrators import rk4_step, stable_step, step_for_period
from lar_sim.statics import Equilibrium


def check_winch_range(cfg: WinchConfig, totals: np.ndarray) -> None:
    """The equilibrium's tether lengths must lie inside the winches' command range, or the
    controllers could not even hold the start."""
    for i, L in enumerate(totals):
        if not cfg.min_length <= L <= cfg.max_length:
            raise ScenarioError(
                f"tether {i + 1} needs {L:.1f} m at this pointing, outside the winch range "
                f"['winch.min_length', 'winch.max_length'] = [{cfg.min_length:g}, "
                f"{cfg.max_length:g}] m: widen the range")


class Winches:
    """Each winch reels its tether toward the commanded total unstretched length, within rate
    and acceleration limits, braking time-optimally; it rejects bad commands and holds (brakes)
    when its controller has been silent longer than the timeout. Reeling changes the tether's
    lowermost segment (l_u1 of Eq. 4.6); ``Simulation`` re-meshes a tether whose lowermost
    segment has drifted far from the others' length."""

    def __init__(self, cfg: WinchConfig, totals: np.ndarray, period: float):
        self.cfg = cfg
        self.period = period
        self.total = totals.astype(float).copy()  # total unstretched length of each tether [m]
        self.target = self.total.copy()
        self.rate = np.zeros_like(self.total)
        self.last_command_time = np.full(self.total.shape, -math.inf)
        self.holding = np.zeros(self.total.shape, bool)
        self.rejected = 0

    def check(self, i: int, total_length: float) -> str | None:
        """Why a command is rejected, or None."""
        if not math.isfinite(total_length):
            return f"tether {i + 1}: non-finite length command {total_length!r}"
        if total_length <= 0:
            return f"tether {i + 1}: non-positive length command {total_length:.6g} m"
        if not self.cfg.min_length <= total_length <= self.cfg.max_length:
            return (f"tether {i + 1}: length command {total_length:.6g} m is outside the winch's "
                    f"range [{self.cfg.min_length:g}, {self.cfg.max_length:g}] m")
        return None

    def command(self, i: int, total_length: float, t: float) -> str | None:
        reason = self.check(i, total_length)
        if reason is not None:
            self.rejected += 1
            return reason
        self.target[i] = total_length
        self.last_command_time[i] = t
        self.holding[i] = False
        return None

    def plan(self, t: float, expect_commands: bool) -> np.ndarray:
        """The reel rate of each winch over the coming period."""
        if expect_commands:
            silent = (t - self.last_command_time) > self.cfg.command_timeout
            newly = silent & ~self.holding
            self.holding |= silent
            self.target = np.where(newly, self.total, self.target)
        target = np.where(self.holding, self.total, self.target)
        err = target - self.total
        a, T = self.cfg.max_acceleration, self.period
        # The fastest rate from which braking by a T per period still stops on the target:
        # periods at v, v - aT, ..., aT cover (v^2 + v a T) / (2a) <= |err|.
        v_brake = 0.5 * (np.sqrt((a * T) ** 2 + 8.0 * a * np.abs(err)) - a * T)
        v_des = np.sign(err) * np.minimum.reduce(
            [np.full(err.shape, self.cfg.max_rate), v_brake, np.abs(err) / T])
        v = np.clip(v_des, self.rate - a * T, self.rate + a * T)
        self.rate = v
        return v

    def finish_period(self):
        self.total = self.total + self.rate * self.period


@dataclass
class Measurement:
    """What the simulator reports at the start of a control period."""

    t: float
    payload_position: np.ndarray
    payload_velocity: np.ndarray
    aerostat_position: np.ndarray
    aerostat_velocity: np.ndarray
    top_positions: np.ndarray  # (n_t, 3) each tether's top node (all equal: the CP)
    top_velocities: np.ndarray  # (n_t, 3) their velocities
    lengths: np.ndarray  # (n_t,) total unstretched length of each tether
    reel_rates: np.ndarray  # (n_t,)
    winch_tensions: np.ndarray  # (n_t,) tension of the lowermost segment
    top_tensions: np.ndarray  # (n_t,)
    leash_tension: float
    wind_payload: np.ndarray
    wind_aerostat: np.ndarray
    cp_error: np.ndarray  # [in-plane zenith, in-plane azimuth, out of plane]
    winch_power: np.ndarray  # (n_t,) tension x reel-in speed [W]
    holding: np.ndarray  # (n_t,) bool
    slack_segments: int
    node_positions: np.ndarray  # (n_ext, 3)


class Simulation:
    """Dynamics + winches from an equilibrium; ``advance()`` integrates one control period."""

    def __init__(self, model: SystemModel, start: Equilibrium, wind: WindField | None = None,
                 time_step: float | None = None, period: float | None = None,
                 cp_desired: np.ndarray | None = None):
        scn = model.scenario
        self.model = model
        self.wind = wind or WindField(model.mean_wind)
        self.period = scn.controller.period if period is None else period
        self.y = dynamics.pack(start.positions, np.zeros_like(start.positions))
        self.l0 = start.l0.copy()
        self.t = 0.0
        self.k = 0  # periods completed; t = k * period without accumulated round-off
        self.lower = model.lowermost()
        self.cp_desired = start.desired_cp if cp_desired is None else np.asarray(cp_desired)
        _, za, az = pointing_of(self.cp_desired)
        self.basis = focal_plane_basis(za, az)
        self.winches = Winches(scn.winch, model.tether_lengths(self.l0), self.period)
        self.remeshes = 0
        self._rate = np.zeros(model.n_segments)
        self.h_max = self.limiting_eigenvalue = None
        dt = scn.integrator.time_step if time_step is None else time_step
        check_winch_range(scn.winch, self.winches.total)
        inp = dynamics.make_inputs(model, start.positions, self.l0)
        self.h_max, self.limiting_eigenvalue = stable_step(
            lambda t, y: dynamics.rhs(model, t, y, inp, self.wind), 0.0, self.y)
        if dt <= 0:
            dt, self.steps_per_period = step_for_period(
                self.h_max, scn.integrator.stability_safety, self.period)
        else:
            self.steps_per_period = max(1, round(self.period / dt))
            dt = self.period / self.steps_per_period
            if dt > self.h_max:
                raise ScenarioError(
                    f"'integrator.time_step' {dt:.6g} s is above the RK4 stability limit "
                    f"{self.h_max:.6g} s of this system (its stiffest mode, "
                    f"{self.limiting_eigenvalue.real:.4g} 1/s): the run would diverge; use at most "
                    f"{scn.integrator.stability_safety * self.h_max:.3g} s, or 0 to choose it")
        self.dt = dt
        self.rhs_evaluations = 0

    # -- state access ------------------------------------------------------------------------
    @property
    def X(self):
        return dynamics.split(self.model, self.y)[0]

    @property
    def V(self):
        return dynamics.split(self.model, self.y)[1]

    def measure(self) -> Measurement:
        m = self.model
        X, V = dynamics.split(m, self.y)
        _, _, va, vb, length, tangent = dynamics.segment_kinematics(m, X, V)
        rate = np.einsum("ij,ij->i", vb - va, tangent)
        f = dynamics.internal_force(m, length, self.l0, rate)
        pts = X[[m.payload, m.aerostat]]
        wind = self.wind.velocity(self.t, pts, ids=[m.n_segments, m.n_segments + 1])
        winch_t = f[self.lower]
        return Measurement(
            t=self.t, payload_position=X[m.payload].copy(), payload_velocity=V[m.payload].copy(),
            aerostat_position=X[m.aerostat].copy(), aerostat_velocity=V[m.aerostat].copy(),
            top_positions=np.repeat(X[m.payload][None, :], m.n_tethers, axis=0),
            top_velocities=np.repeat(V[m.payload][None, :], m.n_tethers, axis=0),
            lengths=self.winches.total.copy(), reel_rates=self.winches.rate.copy(),
            winch_tensions=winch_t, top_tensions=f[m.tether_segments[:, -1]],
            leash_tension=float(f[m.leash_segments[0]]),
            wind_payload=wind[0], wind_aerostat=wind[1],
            cp_error=cp_error(X[m.payload], self.cp_desired, self.basis),
            winch_power=-winch_t * self.winches.rate, holding=self.winches.holding.copy(),
            slack_segments=int(np.sum(length <= self.l0)),
            node_positions=m.extended(X))

    # -- time stepping -----------------------------------------------------------------------
    def remesh(self) -> None:
        """Re-mesh each tether whose lowermost segment is outside [remesh_min_ratio,
        remesh_max_ratio] (config: integrator, 0.5 and 1.5) x the others' mean
        (a long re-pointing reels hundreds of metres): the tether's unstretched length is split
        equally again and its internal nodes are moved, with their velocities, to the new
        material points, interpolated along the present shape by unstretched arc length from
        the CP (the material near the CP does not move when the winch reels)."""
        m = self.model
        X, V = dynamics.split(m, self.y)
        P, U = m.extended(X), np.concatenate((V, np.zeros((m.n_tethers, 3))))
        changed = False
        lo, hi = m.scenario.integrator.remesh_min_ratio, m.scenario.integrator.remesh_max_ratio
        for i in range(m.n_tethers):
            segs = m.tether_segments[i]
            l0 = self.l0[segs]
            mean_other = float(np.mean(l0[1:]))
            if lo * mean_other <= l0[0] <= hi * mean_other:
                continue
            nodes = m.tether_nodes[i]
            s_old = np.concatenate(([0.0], np.cumsum(l0[::-1])))[::-1]  # from the CP, per node
            L = float(s_old[0])
            n = m.n_tether_segments
            s_new = (n - np.arange(n + 1)) * L / n
            for c in range(3):
                P[nodes[1:-1], c] = np.interp(s_new[1:-1], s_old[::-1], P[nodes, c][::-1])
                U[nodes[1:-1], c] = np.interp(s_new[1:-1], s_old[::-1], U[nodes, c][::-1])
            self.l0[segs] = L / n
            changed = True
            self.remeshes += 1
        if changed:
            self.y = dynamics.pack(P[:m.n_free], U[:m.n_free])

    def advance(self, expect_commands: bool = False) -> None:
        """Integrate one control period with the winch rates planned now."""
        m = self.model
        self.remesh()
        v = self.winches.plan(self.t, expect_commands)
        self._rate = np.zeros(m.n_segments)
        self._rate[self.lower] = v
        X = dynamics.split(m, self.y)[0]
        inv_mass = (1.0 / dynamics.node_masses(m, X, self.l0))[:, None]
        t0, l0_start = self.t, self.l0
        y, h = self.y, self.dt
        for k in range(self.steps_per_period):
            ts = t0 + k * h
            inp = dynamics.StepInputs(l0_start + self._rate * (ts - t0), self._rate, ts, inv_mass)
            y = rk4_step(lambda t, yy: dynamics.rhs(m, t, yy, inp, self.wind), ts, y, h)
        self.rhs_evaluations += 4 * self.steps_per_period
        if not np.all(np.isfinite(y)):
            raise SimulationError(f"the dynamics diverged near t = {t0:.3f} s (non-finite state)")
        self.y = y
        self.winches.finish_period()
        self.l0 = l0_start + self._rate * self.period
        self.k += 1
        self.t = self.k * self.period
