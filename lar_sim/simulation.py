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

from . import dynamics
from .environment import WindField
from .errors import SimulationError
from .geometry import cp_error, focal_plane_basis, pointing_of
from .integrators import rk4_step, stable_step, step_for_period
from .model import SystemModel
from .scenario import Winch as WinchConfig
from .statics import Equilibrium


class Winches:
    """Each winch reels its tether's lowermost segment toward the commanded total length,
    within rate and acceleration limits, braking time-optimally; rejects bad commands and
    holds (brakes) when its controller has been silent longer than the timeout."""

    def __init__(self, cfg: WinchConfig, lower_length: np.ndarray, other_length: np.ndarray,
                 period: float):
        self.cfg = cfg
        self.period = period
        self.length = lower_length.astype(float).copy()  # l_u1 of each tether [m]
        self.other = other_length.astype(float).copy()  # the tether's other segments [m]
        self.initial_total = self.length + self.other
        self.target = self.length.copy()
        self.rate = np.zeros_like(self.length)
        self.last_command_time = np.full(self.length.shape, -math.inf)
        self.holding = np.zeros(self.length.shape, bool)
        self.rejected = 0

    @property
    def total(self) -> np.ndarray:
        return self.length + self.other

    def check(self, i: int, total_length: float) -> str | None:
        """Why a command is rejected, or None."""
        if not math.isfinite(total_length):
            return f"tether {i + 1}: non-finite length command {total_length!r}"
        if total_length <= 0:
            return f"tether {i + 1}: non-positive length command {total_length:.6g} m"
        if abs(total_length - self.initial_total[i]) > self.cfg.max_length_change:
            return (f"tether {i + 1}: length command {total_length:.6g} m is more than "
                    f"{self.cfg.max_length_change:g} m from the initial {self.initial_total[i]:.6g} m")
        if total_length - self.other[i] < self.cfg.min_length:
            return (f"tether {i + 1}: length command {total_length:.6g} m leaves the lowermost "
                    f"segment shorter than {self.cfg.min_length:g} m")
        return None

    def command(self, i: int, total_length: float, t: float) -> str | None:
        reason = self.check(i, total_length)
        if reason is not None:
            self.rejected += 1
            return reason
        self.target[i] = total_length - self.other[i]
        self.last_command_time[i] = t
        self.holding[i] = False
        return None

    def plan(self, t: float, expect_commands: bool) -> np.ndarray:
        """The reel rate of each winch over the coming period."""
        if expect_commands:
            silent = (t - self.last_command_time) > self.cfg.command_timeout
            newly = silent & ~self.holding
            self.holding |= silent
            self.target = np.where(newly, self.length, self.target)
        target = np.where(self.holding, self.length, self.target)
        err = target - self.length
        a, T = self.cfg.max_acceleration, self.period
        v_des = np.sign(err) * np.minimum.reduce(
            [np.full(err.shape, self.cfg.max_rate), np.sqrt(2 * a * np.abs(err)), np.abs(err) / T])
        v = np.clip(v_des, self.rate - a * T, self.rate + a * T)
        v = np.maximum(v, (self.cfg.min_length - self.length) / T)
        self.rate = v
        return v

    def finish_period(self):
        self.length = self.length + self.rate * self.period


@dataclass
class Measurement:
    """What the simulator reports at the start of a control period."""

    t: float
    payload_position: np.ndarray
    payload_velocity: np.ndarray
    aerostat_position: np.ndarray
    aerostat_velocity: np.ndarray
    top_positions: np.ndarray  # (n_t, 3) each tether's top node (all equal: the CP)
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
        self.winches = Winches(scn.winch, self.l0[self.lower],
                               model.tether_lengths(self.l0) - self.l0[self.lower], self.period)
        self._rate = np.zeros(model.n_segments)
        self.h_max = self.limiting_eigenvalue = None
        dt = scn.integrator.time_step if time_step is None else time_step
        if dt <= 0:
            inp = dynamics.make_inputs(model, start.positions, self.l0)
            self.h_max, self.limiting_eigenvalue = stable_step(
                lambda t, y: dynamics.rhs(model, t, y, inp, self.wind), 0.0, self.y)
            dt, self.steps_per_period = step_for_period(
                self.h_max, scn.integrator.stability_safety, self.period)
        else:
            self.steps_per_period = max(1, round(self.period / dt))
            dt = self.period / self.steps_per_period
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
            lengths=m.tether_lengths(self.l0), reel_rates=self.winches.rate.copy(),
            winch_tensions=winch_t, top_tensions=f[m.tether_segments[:, -1]],
            leash_tension=float(f[m.leash_segments[0]]),
            wind_payload=wind[0], wind_aerostat=wind[1],
            cp_error=cp_error(X[m.payload], self.cp_desired, self.basis),
            winch_power=-winch_t * self.winches.rate, holding=self.winches.holding.copy(),
            slack_segments=int(np.sum(length <= self.l0)),
            node_positions=m.extended(X))

    # -- time stepping -----------------------------------------------------------------------
    def advance(self, expect_commands: bool = False) -> None:
        """Integrate one control period with the winch rates planned now."""
        m = self.model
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
