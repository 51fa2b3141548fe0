"""Scenario: the immutable parameters of one run, read from a ROS 2 parameter file.

A scenario file is a ROS 2 parameter file (``/**: ros__parameters: ...``) so that the
nodes and the headless CLI load the very same YAML. Every key is required: the shipped
files in config/ carry each value with its source, so no value hides in code.
"""

from __future__ import annotations

import dataclasses
import math
import os
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from lar_sim.errors import ScenarioError


@dataclass(frozen=True)
class Geometry:
    focal_radius: float  # R [m], Section 3.1


@dataclass(frozen=True)
class Tethers:
    """The main tethers, one value per tether in every list (a ROS 2 parameter file holds
    arrays, not lists of maps). Every tether is of the ``tether`` cable."""

    winch_azimuth_deg: tuple  # azimuth of each winch from +X [deg]
    winch_radius: tuple  # distance of each winch from the reflector centre [m]
    winch_height: tuple  # Z of each winch [m]
    attachment: tuple  # where each tether's top ends on the payload: x, y, z per tether, body frame [m]

    @property
    def count(self) -> int:
        return len(self.winch_azimuth_deg)


@dataclass(frozen=True)
class Pointing:
    zenith_deg: float
    azimuth_deg: float
    max_zenith_deg: float  # edge of the workspace
    slew_rate_deg_s: float  # angular rate of the setpoint path between pointings [deg/s]
    slew_acceleration_deg_s2: float  # its angular acceleration [deg/s^2]
    setpoint_rate: float  # [Hz, sim time] how often /lar/cp_setpoint samples the path (logs, viewers)


@dataclass(frozen=True)
class Atmosphere:
    model: str  # "isa" (troposphere) or "constant"
    sea_level_density: float  # [kg/m^3]
    sea_level_temperature: float  # [K]
    lapse_rate: float  # [K/m]
    gravity: float  # [m/s^2]


@dataclass(frozen=True)
class Turbulence:
    enabled: bool
    exceedance_probability: float  # MIL-HDBK-1797 Fig. 266 column for h > 1000 ft
    intensity_scale: float  # multiplies the MIL-HDBK-1797 intensities
    lateral_intensity_scale: float  # multiplies sigma_v once more (a sensitivity knob)
    sample_rate: float  # [Hz] of the precomputed gust series
    coherence_decay: float  # a of the IEC 61400-1 coherence
    coherence_length: float  # L_c of the IEC 61400-1 coherence [m]


@dataclass(frozen=True)
class Wind:
    speed: float  # U_g of Eq. 3.17 [m/s]
    gradient_height: float  # z_g of Eq. 3.17 [m]
    exponent: float  # 0.19 in Eq. 3.17
    direction_deg: float  # angle from +X to the wind vector [deg]
    turbulence: Turbulence


@dataclass(frozen=True)
class Cable:
    diameter: float  # [m]
    youngs_modulus: float  # [N/m^2]
    density: float  # [kg/m^3]
    normal_drag_coefficient: float
    added_mass_coefficient: float
    damping_coefficient: float  # C_v of Eq. 4.3 [N s/m]
    segments: int

    @property
    def area(self) -> float:
        return math.pi * self.diameter ** 2 / 4.0

    @property
    def axial_stiffness(self) -> float:
        """EA [N]."""
        return self.youngs_modulus * self.area

    @property
    def linear_density(self) -> float:
        """Mass per unstretched metre [kg/m]."""
        return self.density * self.area


@dataclass(frozen=True)
class Leash(Cable):
    length: float  # prescribed unstretched length [m]


@dataclass(frozen=True)
class Sphere:
    mass: float  # [kg]
    diameter: float  # [m]
    drag_coefficient: float
    added_mass_coefficient: float

    @property
    def frontal_area(self) -> float:
        return math.pi * self.diameter ** 2 / 4.0

    @property
    def volume(self) -> float:
        return math.pi * self.diameter ** 3 / 6.0


@dataclass(frozen=True)
class Payload(Sphere):
    body: str  # "point" (3 DOF, Section 3.1.2) or "rigid" (6 DOF, Section 4.3)
    inertia: tuple  # principal moments about the centre, body frame [kg m^2] (rigid only)
    leash_attachment: tuple  # where the leash starts on the payload, body frame [m]


@dataclass(frozen=True)
class Events:
    cut_tether: int  # tether number 1..n cut during the run; 0: none
    cut_time: float  # [s]
    cut_end: str  # "winch": it parts at its winch and hangs from the payload; "top": at the payload


@dataclass(frozen=True)
class Aerostat(Sphere):
    """The sphere's values (Table 3.1); ``model`` chooses it or a streamlined aerostat, whose
    data come from config/aerostats/<model>.yaml (the sphere's keys are then unused)."""

    buoyancy: float  # [N] at buoyancy_reference_altitude
    buoyancy_reference_altitude: float  # [m]
    model: str  # "sphere" (Table 3.1, a point mass) or "tcom71m" (Chapter 5, a 6-DOF body)
    vortex_shedding: str  # the sphere's: "none" (the thesis') or "wake_oscillator" (sphere_wake.yaml)


@dataclass(frozen=True)
class Wake:
    """The sphere's wake-oscillator parameters (config/aerostats/sphere_wake.yaml)."""

    strouhal: float
    epsilon: float
    coupling: float
    lift_amplitude: float
    inline_epsilon: float
    inline_coupling: float
    drag_amplitude: float


@dataclass(frozen=True)
class Hull:
    """Jones and DeLaurier's hull terms (Eq. 5.1-5.5)."""

    k3_minus_k1: float
    efficiency: float  # eta_k
    crossflow_drag: float  # (Cd_c)_h
    axial_drag: float  # (Cd_h)_0
    reference_area: float  # S_h [m^2]
    I1: float  # [m^2]
    I3: float  # [m^3]
    J1: float  # [m^2]
    J2: float  # [m^3]
    cp_origin: float  # Eq. 5.5 [m]
    cp_slope_0: float
    cp_slope_alpha: float  # [1/rad]
    cp_height: float  # [m]


@dataclass(frozen=True)
class LiftingPlanes:
    """Identical lifting planes (the fins, the bulge): Eq. 5.6, 5.7 and Table 5.5."""

    area: float  # [m^2]
    aspect_ratio: float
    lift_slope: float  # C_L_alpha [1/rad]
    parasite_drag: float  # C_D0
    oswald: float  # e
    roll_deg: tuple  # span direction of each, about X from +Z [deg]
    cp_x: float  # [m] body frame
    cp_radius: float  # distance of the centre of pressure from the hull axis [m]


@dataclass(frozen=True)
class Streamlined:
    """A streamlined aerostat's data (config/aerostats/*.yaml), body frame of Fig. 5.3."""

    volume: float  # [m^3]
    length: float  # [m]
    mass: float  # in the motion equations [kg]
    weight: float  # gross structural weight [N]
    helium_lift: float  # [N] at buoyancy_reference_altitude
    buoyancy_reference_altitude: float  # [m]
    buoyancy_scales_with_density: bool  # False: the helium lift is the same at every altitude
    center_of_buoyancy: tuple
    leash_attachment: tuple
    nose_x: float
    axis_z: float
    inertia: tuple  # Ixx, Iyy, Izz, Ixz [kg m^2]
    added_mass: tuple  # [kg]
    added_inertia: tuple  # [kg m^2]
    hull: Hull
    fins: LiftingPlanes
    bulge: LiftingPlanes


@dataclass(frozen=True)
class Integrator:
    method: str  # "rk4"
    time_step: float  # [s]; 0 selects the step from the stability limit
    stability_safety: float  # fraction of the RK4 stability limit used when time_step is 0
    remesh_min_ratio: float  # re-mesh a tether when its lowermost segment is shorter than
    remesh_max_ratio: float  # ... or longer than these times its other segments' mean


@dataclass(frozen=True)
class Winch:
    max_rate: float  # [m/s]
    max_acceleration: float  # [m/s^2]
    min_length: float  # shortest total tether length a command may ask for [m]
    max_length: float  # longest total tether length the drum holds [m]
    command_timeout: float  # [s] a silent controller makes its winch hold


@dataclass(frozen=True)
class Controller:
    law: str  # "pid" (Eq. 4.6) or "scheduled"
    target: str  # "cp" (Eq. 4.5) or "attachments" (Eq. 4.15-4.16)
    period: float  # [s]
    kd: float  # [s]
    kp: float  # [-]
    ki: float  # [1/s]
    start_delay: float  # [s]
    gain_ramp_time: float  # [s]


@dataclass(frozen=True)
class Statics:
    force_tolerance: float  # epsilon_f of Eq. 3.13 [N]
    relaxed_force_tolerance: float  # [N]
    relax_after_iterations: int
    position_tolerance: float  # epsilon_p of Eq. 3.8 [m]
    alpha: float  # Eq. 3.11
    max_iterations: int
    refine: bool  # solve the dynamic model's own equilibrium afterwards
    refine_force_tolerance: float  # [N]
    max_strain: float  # largest tether strain an equilibrium may have [-]
    block_solver: str  # Blocks B and F: "newton" (3 tethers, square) or "optimize" (Section 4.2.5)
    no_wind_objective: int  # Block B's objective when optimising: Table 4.2's 1-4, 5 = T_1^2
    aerostat_pitch: str  # a streamlined aerostat's pitch: "moment_balance" or "eq5.10"


@dataclass(frozen=True)
class Recording:
    rate: float  # [Hz] state topics
    marker_rate: float  # [Hz] /lar/markers


@dataclass(frozen=True)
class Scenario:
    name: str
    seed: int
    duration: float
    geometry: Geometry
    tethers: Tethers
    pointing: Pointing
    atmosphere: Atmosphere
    wind: Wind
    tether: Cable
    leash: Leash
    aerostat: Aerostat
    payload: Payload
    integrator: Integrator
    winch: Winch
    controller: Controller
    statics: Statics
    recording: Recording
    events: Events
    source_text: str = field(default="", compare=False, repr=False)
    # The streamlined aerostat's data when aerostat.model names one (read from config/aerostats).
    streamlined: Streamlined | None = field(default=None, compare=False, repr=False)
    # The sphere's vortex-shedding parameters when aerostat.vortex_shedding is on.
    wake: Wake | None = field(default=None, compare=False, repr=False)

    @property
    def n_tethers(self) -> int:
        return self.tethers.count

    def attachment_points(self) -> tuple:
        """((x, y, z) of each tether's top on the payload, (x, y, z) of the leash), body frame."""
        a = self.tethers.attachment
        return (tuple(tuple(a[3 * i:3 * i + 3]) for i in range(self.n_tethers)),
                tuple(self.payload.leash_attachment))

    def with_overrides(self, **kw) -> "Scenario":
        """Copy with dotted-name overrides, e.g. ``{"pointing.zenith_deg": 60.0}``."""
        data = to_dict(self)
        for dotted, value in kw.items():
            if value is None:
                continue
            node = data
            parts = dotted.split(".")
            for p in parts[:-1]:
                node = node[p]
            if parts[-1] not in node:
                raise ScenarioError(f"unknown scenario key '{dotted}'")
            node[parts[-1]] = value
        return _build(Scenario, data, "", self.source_text)


def to_dict(obj) -> dict:
    out = {}
    for f in dataclasses.fields(obj):
        if f.name in _DERIVED:
            continue
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            v = to_dict(v)
        elif isinstance(v, tuple):
            v = list(v)
        out[f.name] = v
    return out


_DERIVED = ("source_text", "streamlined", "wake")  # Scenario fields not read from the file's keys


def _check_scalar(path: str, tp, value):
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"'{path}' must be true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"'{path}' must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"'{path}' must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ScenarioError(f"'{path}' must be finite, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(f"'{path}' must be a string, got {value!r}")
        return value
    if tp is tuple:
        if not isinstance(value, (list, tuple)) or not value:
            raise ScenarioError(f"'{path}' must be a non-empty list, got {value!r}")
        return tuple(_check_scalar(f"{path}[{i}]", float, v) for i, v in enumerate(value))
    raise ScenarioError(f"'{path}': unsupported type {tp}")  # pragma: no cover


def _build(cls, data, prefix: str, source_text: str = ""):
    if not isinstance(data, dict):
        raise ScenarioError(f"'{prefix or 'ros__parameters'}' must be a mapping, got {data!r}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.name not in _DERIVED]
    unknown = sorted(set(data) - set(names))
    moved = [f"'{prefix}{k}' is now '{MOVED[prefix + k]}'" for k in unknown if prefix + k in MOVED]
    if moved:
        raise ScenarioError("scenario key moved: " + "; ".join(moved) + " (one value per tether)")
    if unknown:
        raise ScenarioError(
            "unknown scenario key " + ", ".join(f"'{prefix}{k}'" for k in unknown)
            + f" (known here: {', '.join(names)})")
    kwargs = {}
    for name in names:
        path = prefix + name
        if name not in data:
            raise ScenarioError(f"missing scenario key '{path}'")
        tp = hints[name]
        if dataclasses.is_dataclass(tp):
            kwargs[name] = _build(tp, data[name], path + ".")
        else:
            kwargs[name] = _check_scalar(path, tp, data[name])
    if cls is Scenario:
        kwargs["source_text"] = source_text
        aerostat = kwargs["aerostat"]
        if aerostat.model != "sphere":
            kwargs["streamlined"] = load_aerostat(aerostat.model)
            if aerostat.vortex_shedding != "none":
                raise ScenarioError(f"'aerostat.vortex_shedding' {aerostat.vortex_shedding} is a "
                                    f"model of the sphere's wake; the {aerostat.model} sheds none "
                                    "in this model: set it to none")
        elif aerostat.vortex_shedding == "wake_oscillator":
            kwargs["wake"] = load_aerostat("sphere_wake", Wake)
    obj = cls(**kwargs)
    _validate(obj, prefix)
    return obj


# Keys of earlier scenario files, and where they live now.
MOVED = {"geometry.winch_azimuths_deg": "tethers.winch_azimuth_deg",
         "geometry.winch_radius": "tethers.winch_radius",
         "geometry.winch_height": "tethers.winch_height"}


@dataclass(frozen=True)
class Range:
    """Allowed interval of one scenario value, and why (the schema's physical check)."""

    lo: float
    hi: float
    reason: str
    lo_open: bool = False  # True: lo itself is not allowed
    hi_open: bool = False

    def admits(self, v: float) -> bool:
        return ((v > self.lo if self.lo_open else v >= self.lo)
                and (v < self.hi if self.hi_open else v <= self.hi))

    def text(self) -> str:
        return (f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}")


_INF = math.inf
_CABLE = {
    "diameter": Range(0, 1.0, "a tether or leash is a cable, not a beam: 0 < d <= 1 m", lo_open=True),
    "youngs_modulus": Range(1e8, 1e12, "between soft polymers and steel (Table 3.2: 16.67 GPa)"),
    "density": Range(100, 20000, "solid materials lie between foams and tungsten (Table 3.2: 840)"),
    "normal_drag_coefficient": Range(0, 3, "cylinder drag in cross-flow is 0.3-1.2 (Table 3.2: 1.2)"),
    "added_mass_coefficient": Range(0, 3, "potential-flow cylinder: 1"),
    "damping_coefficient": Range(0, 1e7, "C_v of Eq. 4.3 (10 000 N s/m); far above it the RK4 step "
                                 "limit -2 C_v/m collapses"),
    "segments": Range(1, 200, "lumped masses per cable (Section 3.1.3: 10); more costs O(n) per step"),
}
_BODY = {
    "mass": Range(0, 1e6, "a body has mass", lo_open=True),
    "diameter": Range(0, 200, "a sphere of up to 200 m", lo_open=True),
    "drag_coefficient": Range(0, 3, "bluff-body drag coefficients are below 2"),
    "added_mass_coefficient": Range(0, 3, "potential-flow sphere: 0.5"),
}
RANGES: dict[str, Range] = {
    "seed": Range(0, 2 ** 63 - 1, "numpy seeds the gusts from a non-negative integer"),
    "duration": Range(0, 86400, "0 means the command's default; at most a day of gusts is "
                      "precomputed in memory"),
    "geometry.focal_radius": Range(0, 5000, "R of Section 3.1 (500 m); the aerostat must stay in "
                                   "the troposphere of ISO 2533", lo_open=True),
    "tethers.winch_radius": Range(0, 20000, "winch circle radius (1200 m)", lo_open=True),
    "tethers.winch_height": Range(-1000, 1000, "winches near the ground, far below the CP"),
    "tethers.winch_azimuth_deg": Range(-360, 360, "an azimuth in degrees"),
    "tethers.attachment": Range(-100, 100, "body-frame points on a payload platform [m]"),
    "pointing.zenith_deg": Range(0, 90, "zenith angle of the CP above the horizon", hi_open=True),
    "pointing.azimuth_deg": Range(-360, 360, "an azimuth in degrees"),
    "pointing.max_zenith_deg": Range(0, 90, "the CP must stay above the horizon", lo_open=True,
                                     hi_open=True),
    "pointing.slew_rate_deg_s": Range(0, 10, "10 deg/s is 87 m/s of CP speed at R = 500 m",
                                      lo_open=True),
    "pointing.slew_acceleration_deg_s2": Range(0, 10, "as the slew rate", lo_open=True),
    "pointing.setpoint_rate": Range(0, 1000, "path publication rate", lo_open=True),
    "atmosphere.sea_level_density": Range(0.5, 2.0, "Earth's sea-level air (ISO 2533: 1.225 kg/m^3)"),
    "atmosphere.sea_level_temperature": Range(180, 340, "Earth's sea-level temperatures (ISO 2533: "
                                              "288.15 K)"),
    "atmosphere.lapse_rate": Range(0, 0.0098, "the troposphere's lapse rate (ISO 2533: 0.0065 K/m); "
                                   "0 divides by zero in the density exponent g/(R L), above the dry "
                                   "adiabatic 0.0098 K/m the air is unstable", lo_open=True),
    "atmosphere.gravity": Range(9.7, 9.9, "Earth's surface gravity (9.78-9.83 m/s^2)"),
    "wind.speed": Range(0, 50, "U_g of Eq. 3.17 (10 m/s); an aerostat is not flown in storms"),
    "wind.gradient_height": Range(10, 2000, "z_g of Eq. 3.17 (500 m); 0 divides by zero",
                                  lo_open=False),
    "wind.exponent": Range(0, 1, "Eq. 3.17's power law (0.19): wind grows with height, 0.1-0.4 "
                           "over real terrain"),
    "wind.direction_deg": Range(-360, 360, "a wind angle in degrees"),
    "wind.turbulence.exceedance_probability": Range(1e-6, 0.2, "the range of MIL-HDBK-1797 "
                                                    "Fig. 266"),
    "wind.turbulence.intensity_scale": Range(0, 10, "multiplies the MIL-HDBK-1797 intensities",
                                             lo_open=True),
    "wind.turbulence.lateral_intensity_scale": Range(0, 10, "multiplies the lateral (v) "
                                                     "intensity; 0: no lateral gusts"),
    "wind.turbulence.sample_rate": Range(1, 200, "gust series rate; Nyquist must exceed the 1 Hz "
                                         "band that matters"),
    "wind.turbulence.coherence_decay": Range(0, 100, "IEC 61400-1: 12", lo_open=True),
    "wind.turbulence.coherence_length": Range(0, 1e5, "IEC 61400-1: 340.2 m", lo_open=True),
    **{f"tether.{k}": r for k, r in _CABLE.items()},
    **{f"leash.{k}": r for k, r in _CABLE.items()},
    "leash.length": Range(0, 2000, "Table 3.2: 100 m", lo_open=True),
    **{f"aerostat.{k}": r for k, r in _BODY.items()},
    **{f"payload.{k}": r for k, r in _BODY.items()},
    "payload.inertia": Range(0, 1e8, "principal moments of inertia [kg m^2]", lo_open=True),
    "payload.leash_attachment": Range(-100, 100, "a body-frame point on a payload platform [m]"),
    "events.cut_tether": Range(0, 24, "a tether number, 0 for none"),
    "events.cut_time": Range(0, 86400, "within a run [s]"),
    "aerostat.buoyancy": Range(0, 1e7, "lift of the helium (Table 3.1: 40 870 N)", lo_open=True),
    "aerostat.buoyancy_reference_altitude": Range(0, 11000, "inside ISO 2533's troposphere"),
    "integrator.time_step": Range(0, 1, "0 = from the RK4 stability limit; a fixed step is checked "
                                  "against that limit at start"),
    "integrator.stability_safety": Range(0, 1, "a fraction of the RK4 limit", lo_open=True),
    "integrator.remesh_min_ratio": Range(0, 1, "below 1", lo_open=True, hi_open=True),
    "integrator.remesh_max_ratio": Range(1, 100, "above 1", lo_open=True),
    "winch.max_rate": Range(0, 50, "reel speed of a winch (5 m/s)", lo_open=True),
    "winch.max_acceleration": Range(0, 1000, "reel acceleration (50 m/s^2)", lo_open=True),
    "winch.min_length": Range(0, 1e5, "total unstretched length", lo_open=True),
    "winch.max_length": Range(0, 1e5, "total unstretched length", lo_open=True),
    "winch.command_timeout": Range(0, 3600, "silence before a winch holds", lo_open=True),
    "controller.period": Range(1e-4, 1, "controller sampling period (10 ms)"),
    "controller.kd": Range(0, 1e4, "Eq. 4.6 gains are >= 0: a negative gain is positive feedback"),
    "controller.kp": Range(0, 1e4, "Eq. 4.6 gains are >= 0: a negative gain is positive feedback"),
    "controller.ki": Range(0, 1e4, "Eq. 4.6 gains are >= 0: a negative gain is positive feedback"),
    "controller.start_delay": Range(0, 1e5, "seconds before the gains ramp (Section 4.3.3)"),
    "controller.gain_ramp_time": Range(0, 1e5, "seconds of the gain ramp (Section 4.3.3)"),
    "statics.force_tolerance": Range(0, 1e4, "epsilon_f of Eq. 3.13 (1.5 N)", lo_open=True),
    "statics.relaxed_force_tolerance": Range(0, 1e4, "Eq. 3.13's relaxed tolerance (5 N)",
                                             lo_open=True),
    "statics.relax_after_iterations": Range(1, 1e5, "iterations before relaxing"),
    "statics.position_tolerance": Range(0, 10, "epsilon_p of Eq. 3.8 (1 mm)", lo_open=True),
    "statics.alpha": Range(0, 1, "Eq. 3.11's step fraction", lo_open=True),
    "statics.max_iterations": Range(1, 1e5, "Fitzsimmons iterations"),
    "statics.refine_force_tolerance": Range(0, 1e3, "largest net node force after refining",
                                            lo_open=True),
    "statics.no_wind_objective": Range(1, 5, "Table 4.2's objectives 1-4 and Section 4.2.8's 5"),
    "statics.max_strain": Range(0, 0.1, "the cable model is linear elastic (Eq. 3.1, 4.3)",
                                lo_open=True),
    "recording.rate": Range(0, 1000, "state topics [Hz]; at most one sample per control period",
                            lo_open=True),
    "recording.marker_rate": Range(0, 1000, "markers [Hz]", lo_open=True),
}
CHOICES: dict[str, tuple] = {
    "atmosphere.model": ("isa", "constant"),
    "integrator.method": ("rk4",),
    "controller.law": ("pid", "scheduled"),
    "controller.target": ("cp", "attachments"),
    "payload.body": ("point", "rigid"),
    "aerostat.model": ("sphere", "tcom71m"),
    "aerostat.vortex_shedding": ("none", "wake_oscillator"),
    "statics.aerostat_pitch": ("moment_balance", "eq5.10"),
    "statics.block_solver": ("newton", "optimize"),
    "events.cut_end": ("winch", "top"),
}


def _validate(obj, prefix):
    """Every value of a block against RANGES and CHOICES, then the checks across values."""
    for f in dataclasses.fields(obj):
        path = prefix + f.name
        v = getattr(obj, f.name)
        if path in CHOICES and v not in CHOICES[path]:
            raise ScenarioError(f"'{path}' must be one of {', '.join(map(repr, CHOICES[path]))}, "
                                f"got {v!r}")
        r = RANGES.get(path)
        if r is not None and not isinstance(v, bool) and isinstance(v, (int, float)) and not r.admits(v):
            raise ScenarioError(f"'{path}' = {v:g} is outside {r.text()}: {r.reason}")
        if r is not None and isinstance(v, tuple):
            for i, x in enumerate(v):
                if not r.admits(x):
                    raise ScenarioError(f"'{path}[{i}]' = {x:g} is outside {r.text()}: {r.reason}")
    if isinstance(obj, Tethers):
        _check_tethers(obj, prefix)
    elif isinstance(obj, Pointing):
        if obj.zenith_deg > obj.max_zenith_deg:
            raise ScenarioError(f"'{prefix}zenith_deg': zenith angle {obj.zenith_deg} deg is outside "
                                f"the workspace [0, {obj.max_zenith_deg}] deg "
                                f"('{prefix}max_zenith_deg')")
    elif isinstance(obj, Winch):
        if obj.max_length <= obj.min_length:
            raise ScenarioError(f"'{prefix}max_length' ({obj.max_length}) must exceed "
                                f"'{prefix}min_length' ({obj.min_length})")
    elif isinstance(obj, Statics):
        if obj.relaxed_force_tolerance < obj.force_tolerance:
            raise ScenarioError(f"'{prefix}relaxed_force_tolerance' must be >= "
                                f"'{prefix}force_tolerance'")
    elif isinstance(obj, Payload):
        if len(obj.inertia) != 3:
            raise ScenarioError(f"'{prefix}inertia' needs the 3 principal moments, got "
                                f"{len(obj.inertia)} numbers")
        if len(obj.leash_attachment) != 3:
            raise ScenarioError(f"'{prefix}leash_attachment' needs 3 numbers (x, y, z), got "
                                f"{len(obj.leash_attachment)}")
    elif isinstance(obj, Scenario):
        _check_across(obj)


def _check_tethers(g: Tethers, prefix: str) -> None:
    """One value per tether in every list; the winches must surround the reflector: no two at
    one azimuth, no gap of 180 deg or more (otherwise the tethers cannot pull the CP back toward
    the open side, and the 3 x 3 balance of Eq. 3.3 is singular)."""
    path = prefix + "winch_azimuth_deg"
    n = len(g.winch_azimuth_deg)
    if not 3 <= n <= 24:
        raise ScenarioError(f"'{path}' needs 3 to 24 winches, got {n}")
    for name, per in (("winch_radius", 1), ("winch_height", 1), ("attachment", 3)):
        if len(getattr(g, name)) != per * n:
            raise ScenarioError(
                f"'{prefix}{name}' gives {len(getattr(g, name))} numbers; the scenario has {n} "
                f"tethers ('{path}'), so it needs {per * n}" + (" (x, y, z per tether)" if per == 3 else ""))
    az = sorted(a % 360.0 for a in g.winch_azimuth_deg)
    gaps = [b - a for a, b in zip(az, az[1:])] + [az[0] + 360.0 - az[-1]]
    if min(gaps) < 1.0:
        raise ScenarioError(f"'{path}': two winches stand at the same azimuth "
                            f"({list(g.winch_azimuth_deg)}); they must be at least 1 deg apart")
    if max(gaps) >= 180.0:
        raise ScenarioError(f"'{path}': the winches leave a gap of {max(gaps):g} deg "
                            f"({list(g.winch_azimuth_deg)}); they must surround the reflector "
                            "(every gap below 180 deg) to hold the CP")


def _check_across(s: Scenario) -> None:
    """Checks between blocks that need no equilibrium (those that do are in Simulation)."""
    if s.payload.body == "point" and (any(s.tethers.attachment) or any(s.payload.leash_attachment)):
        raise ScenarioError("'tethers.attachment', 'payload.leash_attachment': a point payload has "
                            "every tether and the leash at its centre (all zeros); set "
                            "'payload.body: rigid' for offsets")
    if s.statics.block_solver == "newton" and s.n_tethers != 3:
        raise ScenarioError(f"'statics.block_solver' newton solves the determinate 3-tether system; "
                            f"this scenario has {s.n_tethers} tethers: use optimize (Section 4.2.5)")
    if s.events.cut_tether > s.n_tethers:
        raise ScenarioError(f"'events.cut_tether' = {s.events.cut_tether}: the scenario has "
                            f"tethers 1..{s.n_tethers} (0 for no cut)")
    top = s.geometry.focal_radius + s.leash.length + s.aerostat.diameter
    if s.atmosphere.model == "isa" and top >= 11000.0:
        raise ScenarioError(f"the aerostat would fly at {top:.0f} m, above ISO 2533's troposphere "
                            "(11 000 m): lower 'geometry.focal_radius' or 'leash.length'")
    if min(s.tethers.winch_radius) <= 0.2 * s.geometry.focal_radius:
        raise ScenarioError("'tethers.winch_radius' must exceed 0.2 x 'geometry.focal_radius': "
                            "near-vertical tethers cannot hold the CP sideways")
    if s.recording.rate * s.controller.period > 1.0 + 1e-9:
        raise ScenarioError(f"'recording.rate' ({s.recording.rate} Hz) exceeds the control rate "
                            f"1/'controller.period' ({1 / s.controller.period:g} Hz): the state is "
                            "sampled once per period")
    if s.recording.marker_rate * s.controller.period > 1.0 + 1e-9:
        raise ScenarioError(f"'recording.marker_rate' ({s.recording.marker_rate} Hz) exceeds the "
                            f"control rate ({1 / s.controller.period:g} Hz)")
    if s.integrator.time_step > s.controller.period:
        raise ScenarioError(f"'integrator.time_step' ({s.integrator.time_step} s) exceeds "
                            f"'controller.period' ({s.controller.period} s): a control period "
                            "holds whole steps")


def load_aerostat(model: str, cls=None):
    """An aerostat's data file, config/aerostats/<model>.yaml, as ``cls`` (default: a streamlined
    aerostat's data; every key required)."""
    path = config_dir() / "aerostats" / f"{model}.yaml"
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=_UniqueKeyLoader)  # noqa: S506
    except OSError as exc:
        raise ScenarioError(f"'aerostat.model' {model}: cannot read {path}: "
                            f"{exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: not valid YAML: {exc}") from None
    try:
        return _build(cls or Streamlined, data, "")
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def config_dir() -> Path:
    """The scenario folder: the source tree's config/, else the installed share/lar_sim/config."""
    here = Path(__file__).resolve().parent.parent / "config"
    if here.is_dir():
        return here
    try:  # installed by colcon / ament
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory("lar_sim")) / "config"
    except Exception:  # pragma: no cover - depends on the install
        return here


def resolve_path(name: str | os.PathLike) -> Path:
    """A scenario given as a path, or as a bare name of a file in config/ ('triple_sphere')."""
    p = Path(name)
    if p.is_file():
        return p
    for cand in (config_dir() / p, config_dir() / (str(p) + ".yaml")):
        if cand.is_file():
            return cand
    raise ScenarioError(f"scenario file not found: '{name}' (looked in the working directory "
                        f"and in {config_dir()})")


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice in one mapping (plain YAML keeps the last)."""

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise yaml.constructor.ConstructorError(
                    None, None, f"unhashable key {key!r}", key_node.start_mark) from None
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key '{key}' is given twice (lines {seen[key] + 1} and "
                    f"{key_node.start_mark.line + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)


def parameters_from_yaml(text: str, where: str = "<string>", node_name: str | None = None) -> dict:
    """The ``ros__parameters`` mapping of a ROS 2 parameter file (``/**`` merged with node's)."""
    try:
        doc = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ScenarioError(f"{where}: not valid YAML: {problem}{at}") from None
    if not isinstance(doc, dict):
        raise ScenarioError(f"{where}: a ROS 2 parameter file must be a mapping of node names")
    params: dict = {}
    for key in ("/**", node_name, f"/{node_name}" if node_name else None):
        if key and key in doc:
            block = doc[key]
            if not isinstance(block, dict) or "ros__parameters" not in block:
                raise ScenarioError(f"{where}: '{key}' must hold a 'ros__parameters' mapping")
            params.update(block["ros__parameters"] or {})
    if not params:
        raise ScenarioError(f"{where}: no '/**: ros__parameters:' block found")
    return params


# Parameters in the same file that belong to a node, not to the physics (ignored here).
NODE_ONLY_KEYS = ("clock", "node")


def load(name: str | os.PathLike) -> Scenario:
    path = resolve_path(name)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario '{path}': {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"scenario '{path}' is not a text (UTF-8) file: a scenario is a ROS 2 "
                            "parameter file in YAML") from None
    return loads(text, where=str(path))


def loads(text: str, where: str = "<string>") -> Scenario:
    params = parameters_from_yaml(text, where)
    params = {k: v for k, v in params.items() if k not in NODE_ONLY_KEYS}
    try:
        return _build(Scenario, params, "", text)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
