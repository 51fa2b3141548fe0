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

from .errors import ScenarioError


@dataclass(frozen=True)
class Geometry:
    focal_radius: float  # R [m], Section 3.1
    winch_radius: float  # distance of each winch from the reflector centre [m]
    winch_azimuths_deg: tuple  # azimuth of each winch from +X [deg]
    winch_height: float  # Z of the winches [m]


@dataclass(frozen=True)
class Pointing:
    zenith_deg: float
    azimuth_deg: float
    max_zenith_deg: float  # edge of the workspace
    slew_rate_deg_s: float  # angular rate of the setpoint path between pointings [deg/s]
    slew_acceleration_deg_s2: float  # its angular acceleration [deg/s^2]
    setpoint_rate: float  # [Hz, sim time] how often the statics server publishes the path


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
class Aerostat(Sphere):
    buoyancy: float  # [N] at buoyancy_reference_altitude
    buoyancy_reference_altitude: float  # [m]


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
    period: float  # [s]
    kd: float  # [s]
    kp: float  # [-]
    ki: float  # [1/s]
    start_delay: float  # [s]
    gain_ramp_time: float  # [s]
    setpoint_horizon: float  # [s] longest linear extrapolation of the stamped setpoints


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
    pointing: Pointing
    atmosphere: Atmosphere
    wind: Wind
    tether: Cable
    leash: Leash
    aerostat: Aerostat
    payload: Sphere
    integrator: Integrator
    winch: Winch
    controller: Controller
    statics: Statics
    recording: Recording
    source_text: str = field(default="", compare=False, repr=False)

    @property
    def n_tethers(self) -> int:
        return len(self.geometry.winch_azimuths_deg)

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
        if f.name == "source_text":
            continue
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            v = to_dict(v)
        elif isinstance(v, tuple):
            v = list(v)
        out[f.name] = v
    return out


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
    names = [f.name for f in dataclasses.fields(cls) if f.name != "source_text"]
    unknown = sorted(set(data) - set(names))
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
    obj = cls(**kwargs)
    _validate(obj, prefix)
    return obj


def _positive(obj, prefix, *names, allow_zero=False):
    for n in names:
        v = getattr(obj, n)
        if v < 0 or (v == 0 and not allow_zero):
            raise ScenarioError(f"'{prefix}{n}' must be {'>= 0' if allow_zero else '> 0'}, got {v}")


def _validate(obj, prefix):
    if isinstance(obj, Cable):
        _positive(obj, prefix, "diameter", "youngs_modulus", "density", "segments")
        _positive(obj, prefix, "normal_drag_coefficient", "added_mass_coefficient",
                  "damping_coefficient", allow_zero=True)
        if isinstance(obj, Leash):
            _positive(obj, prefix, "length")
    elif isinstance(obj, Sphere):
        _positive(obj, prefix, "mass", "diameter")
        _positive(obj, prefix, "drag_coefficient", "added_mass_coefficient", allow_zero=True)
    elif isinstance(obj, Geometry):
        _positive(obj, prefix, "focal_radius", "winch_radius")
        if len(obj.winch_azimuths_deg) < 3:
            raise ScenarioError(f"'{prefix}winch_azimuths_deg' needs at least 3 winches")
    elif isinstance(obj, Atmosphere):
        if obj.model not in ("isa", "constant"):
            raise ScenarioError(f"'{prefix}model' must be 'isa' or 'constant', got {obj.model!r}")
        _positive(obj, prefix, "sea_level_density", "sea_level_temperature", "gravity")
    elif isinstance(obj, Integrator):
        if obj.method != "rk4":
            raise ScenarioError(f"'{prefix}method' must be 'rk4', got {obj.method!r}")
        _positive(obj, prefix, "time_step", allow_zero=True)
        if not 0 < obj.stability_safety <= 1:
            raise ScenarioError(f"'{prefix}stability_safety' must be in (0, 1]")
        if not 0 < obj.remesh_min_ratio < 1 < obj.remesh_max_ratio:
            raise ScenarioError(f"'{prefix}remesh_min_ratio' and 'remesh_max_ratio' must satisfy "
                                f"0 < min < 1 < max, got {obj.remesh_min_ratio}, {obj.remesh_max_ratio}")
    elif isinstance(obj, Controller):
        if obj.law not in ("pid", "scheduled"):
            raise ScenarioError(f"'{prefix}law' must be 'pid' or 'scheduled', got {obj.law!r}")
        _positive(obj, prefix, "period", "setpoint_horizon")
        _positive(obj, prefix, "start_delay", "gain_ramp_time", allow_zero=True)
    elif isinstance(obj, Winch):
        _positive(obj, prefix, "max_rate", "max_acceleration", "min_length",
                  "max_length", "command_timeout")
        if obj.max_length <= obj.min_length:
            raise ScenarioError(f"'{prefix}max_length' must exceed '{prefix}min_length'")
    elif isinstance(obj, Statics):
        _positive(obj, prefix, "force_tolerance", "relaxed_force_tolerance",
                  "position_tolerance", "max_iterations", "refine_force_tolerance")
        if not 0 < obj.alpha <= 1:
            raise ScenarioError(f"'{prefix}alpha' must be in (0, 1]")
    elif isinstance(obj, Turbulence):
        _positive(obj, prefix, "intensity_scale", "sample_rate", "coherence_decay",
                  "coherence_length")
        if not 1e-6 <= obj.exceedance_probability <= 0.2:
            raise ScenarioError(f"'{prefix}exceedance_probability' must lie in [1e-6, 0.2] (the "
                                f"range of MIL-HDBK-1797 Fig. 266), got {obj.exceedance_probability}")
    elif isinstance(obj, Recording):
        _positive(obj, prefix, "rate", "marker_rate")
    elif isinstance(obj, Pointing):
        if not 0 < obj.max_zenith_deg < 90:
            raise ScenarioError(f"'{prefix}max_zenith_deg' must be in (0, 90)")
        _positive(obj, prefix, "slew_rate_deg_s", "slew_acceleration_deg_s2", "setpoint_rate")
    elif isinstance(obj, Scenario):
        _positive(obj, prefix, "duration", allow_zero=True)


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


def parameters_from_yaml(text: str, where: str = "<string>", node_name: str | None = None) -> dict:
    """The ``ros__parameters`` mapping of a ROS 2 parameter file (``/**`` merged with node's)."""
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{where}: not valid YAML: {exc}") from None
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
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario '{path}': {exc}") from None
    return loads(text, where=str(path))


def loads(text: str, where: str = "<string>") -> Scenario:
    params = parameters_from_yaml(text, where)
    params = {k: v for k, v in params.items() if k not in NODE_ONLY_KEYS}
    try:
        return _build(Scenario, params, "", text)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
