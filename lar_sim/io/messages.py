"""The topic contract: which ROS 2 messages describe a simulation state, as plain dicts.

Both the headless run (straight into MCAP) and the ROS nodes (through rclpy) take their
messages from here, so every log is read the same way. Frame ``world`` is the thesis' inertial
frame (Section 2.1); SI units throughout.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from lar_sim.physics.rotations import matrix_from_quat

from lar_sim.simulation.repointing import Repointing
from lar_sim.simulation.slew import SlewPath

FRAME = "world"

CLOCK = ("/clock", "rosgraph_msgs/msg/Clock")
PAYLOAD_POSE = ("/lar/payload/pose", "geometry_msgs/msg/PoseStamped")
AEROSTAT_POSE = ("/lar/aerostat/pose", "geometry_msgs/msg/PoseStamped")
PAYLOAD_TWIST = ("/lar/payload/twist", "geometry_msgs/msg/TwistStamped")
AEROSTAT_TWIST = ("/lar/aerostat/twist", "geometry_msgs/msg/TwistStamped")
WINCH_STATE = ("/lar/winches/state", "sensor_msgs/msg/JointState")
WINCH_POWER = ("/lar/winches/power", "std_msgs/msg/Float64MultiArray")
WIND_PAYLOAD = ("/lar/wind/payload", "geometry_msgs/msg/Vector3Stamped")
WIND_AEROSTAT = ("/lar/wind/aerostat", "geometry_msgs/msg/Vector3Stamped")
CP_ERROR = ("/lar/cp_error", "geometry_msgs/msg/Vector3Stamped")
CP_SETPOINT = ("/lar/cp_setpoint", "geometry_msgs/msg/PoseStamped")
MARKERS = ("/lar/markers", "visualization_msgs/msg/MarkerArray")
DIAGNOSTICS = ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
FLOAT64 = "std_msgs/msg/Float64"
ODOMETRY = "nav_msgs/msg/Odometry"


def top_state_topic(i: int) -> tuple[str, str]:
    """What winch controller i reads every control period: its tether's top node (the CP of the
    triple-tether system), position and velocity in ``world`` (Odometry's twist is in the
    child frame, whose axes are those of ``world``)."""
    return (f"/lar/tether_{i + 1}/top_state", ODOMETRY)


def length_cmd_topic(i: int) -> tuple[str, str]:
    return (f"/lar/tether_{i + 1}/length_cmd", FLOAT64)


def tether_names(n: int) -> list[str]:
    return [f"tether_{i + 1}" for i in range(n)]


def to_ns(t: float) -> int:
    return int(round(t * 1e9))


def stamp(t: float) -> dict:
    ns = to_ns(t)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def header(t: float, frame: str = FRAME) -> dict:
    return {"stamp": stamp(t), "frame_id": frame}


def vec(v) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def pose_stamped(t: float, p, frame: str = FRAME, q=(1.0, 0.0, 0.0, 0.0)) -> dict:
    """geometry_msgs/PoseStamped; ``q`` the attitude as a scalar-first quaternion (w, x, y, z)."""
    return {"header": header(t, frame),
            "pose": {"position": vec(p), "orientation": {"x": float(q[1]), "y": float(q[2]),
                                                         "z": float(q[3]), "w": float(q[0])}}}


def twist_stamped(t: float, v, w=(0.0, 0.0, 0.0)) -> dict:
    """geometry_msgs/TwistStamped: velocity and angular velocity, both in the world frame."""
    return {"header": header(t), "twist": {"linear": vec(v), "angular": vec(w)}}


def vector3_stamped(t: float, v) -> dict:
    return {"header": header(t), "vector": vec(v)}


_ZERO36 = [0.0] * 36


def odometry(t: float, p, v, child_frame: str) -> dict:
    """nav_msgs/Odometry with identity orientation (a point), covariances zero (exact state)."""
    return {"header": header(t), "child_frame_id": child_frame,
            "pose": {"pose": pose_stamped(t, p)["pose"], "covariance": _ZERO36},
            "twist": {"twist": twist_stamped(t, v)["twist"], "covariance": _ZERO36}}


def float64(x: float) -> dict:
    return {"data": float(x)}


_COLORS = {"tether": (0.9, 0.6, 0.1, 1.0), "leash": (0.3, 0.7, 1.0, 1.0),
           "aerostat": (0.85, 0.85, 0.9, 0.6), "payload": (1.0, 0.2, 0.2, 1.0)}


def _rgba(c) -> dict:
    return {"r": float(c[0]), "g": float(c[1]), "b": float(c[2]), "a": float(c[3])}


def _marker(t, ns, mid, mtype, scale, color, points=None, position=(0, 0, 0), colors=None,
            q=(1.0, 0.0, 0.0, 0.0)):
    return {"header": header(t), "ns": ns, "id": mid, "type": mtype, "action": 0,
            "pose": {"position": vec(position),
                     "orientation": {"x": float(q[1]), "y": float(q[2]), "z": float(q[3]),
                                     "w": float(q[0])}},
            "scale": vec(scale), "color": _rgba(color),
            "lifetime": {"sec": 0, "nanosec": 0}, "frame_locked": False,
            "points": [vec(p) for p in (points if points is not None else [])],
            "colors": [_rgba(c) for c in (colors if colors is not None else [])]}


def tension_colour(fraction: float) -> tuple:
    """Green (no load) through yellow to red (the allowed tension, ``statics.max_strain``);
    grey where the cable is slack or cut."""
    if fraction <= 0.0:
        return (0.5, 0.5, 0.5, 1.0)
    f = min(1.0, fraction)
    return (min(1.0, 2 * f), min(1.0, 2 * (1 - f)), 0.0, 1.0)


def markers(t: float, meas, model) -> dict:
    """/lar/markers (frame ``world``, RViz/Foxglove): each tether and the leash as a line strip
    through its nodes, each vertex coloured by the tension of the segment below it against the
    allowed one (``statics.max_strain`` x EA); the aerostat and the payload as spheres to scale
    (a streamlined aerostat as its hull's ellipsoid, turned with it, the leash ending on its
    attachment); the desired CP as a small white sphere; the winches as cubes (red when failed)."""
    scn = model.scenario
    P = meas.node_positions
    hull = (scn.aerostat.diameter,) * 3
    centre = P[model.leash_nodes[-1]]
    if scn.streamlined is not None:
        d = scn.streamlined
        R = matrix_from_quat(meas.aerostat_attitude)
        hull = (d.length, d.length / 3.3, d.length / 3.3)  # fineness ratio 3.3 (Table 5.1)
        P = P.copy()
        P[model.aerostat] = centre + R @ np.array(d.leash_attachment)
        centre = centre + R @ np.array([d.nose_x - d.length / 2, 0.0, d.axis_z])
    limit = scn.statics.max_strain * np.where(model.seg_cable >= 0, scn.tether.axial_stiffness,
                                              scn.leash.axial_stiffness)
    frac = meas.segment_tensions / limit

    def strip(ns, mid, nodes, segs):
        cols = [tension_colour(frac[segs[0]])] + [tension_colour(frac[k]) for k in segs]
        return _marker(t, ns, mid, 4, (1.0, 0, 0), _COLORS["tether" if ns == "tethers" else "leash"],
                       P[nodes], colors=cols)

    ms = [strip("tethers", i, model.tether_nodes[i], model.tether_segments[i])
          for i in range(model.n_tethers)]
    ms.append(strip("leash", 0, model.leash_nodes, model.leash_segments))
    ms.append(_marker(t, "aerostat", 0, 2, hull, _COLORS["aerostat"], position=centre,
                      q=meas.aerostat_attitude))
    ms.append(_marker(t, "payload", 0, 2, (scn.payload.diameter,) * 3, _COLORS["payload"],
                      position=P[model.leash_nodes[0]]))
    ms.append(_marker(t, "setpoint", 0, 2, (2.0, 2.0, 2.0), (1.0, 1.0, 1.0, 0.8),
                      position=meas.cp_desired))
    ms.append(_marker(t, "winches", 0, 6, (15.0, 15.0, 15.0), (0.3, 0.3, 0.3, 1.0), model.winches,
                      colors=[(0.9, 0.1, 0.1, 1.0) if f else (0.3, 0.3, 0.3, 1.0)
                              for f in meas.failed]))
    return {"markers": ms}


OK, WARN, ERROR = 0, 1, 2


def diagnostic_array(t: float, statuses: list[tuple[int, str, str, dict]]) -> dict:
    return {"header": header(t, ""), "status": [
        {"level": level, "name": name, "message": message, "hardware_id": "lar_sim",
         "values": [{"key": k, "value": str(v)} for k, v in values.items()]}
        for level, name, message, values in statuses]}


@dataclass(frozen=True)
class Topic:
    name: str
    type: str
    latched: bool = False  # transient-local durability


def state_topics(n_tethers: int) -> list[Topic]:
    """Every topic the simulator publishes (and the headless run records)."""
    base = [CLOCK, PAYLOAD_POSE, AEROSTAT_POSE, PAYLOAD_TWIST, AEROSTAT_TWIST, WINCH_STATE,
            WINCH_POWER, WIND_PAYLOAD, WIND_AEROSTAT, CP_ERROR, MARKERS, DIAGNOSTICS]
    base += [top_state_topic(i) for i in range(n_tethers)]
    return [Topic(n, t) for n, t in base]


def control_topics(n_tethers: int) -> list[Topic]:
    return ([Topic(*CP_SETPOINT, latched=True), Topic(*EQUILIBRIUM, latched=True),
             Topic(*REPOINTING, latched=True)]
            + [Topic(*length_cmd_topic(i)) for i in range(n_tethers)])


EQUILIBRIUM = ("/lar/statics/equilibrium", "sensor_msgs/msg/JointState")
REPOINTING = ("/lar/pointing/path", "std_msgs/msg/Float64MultiArray")


def repointing_message(rep) -> dict:
    """std_msgs/Float64MultiArray holding a whole re-pointing (``simulation.repointing``), one
    labelled dimension per field in data order (size = its number of values): t0 [s, sim time],
    rate_deg_s, accel_deg_s2, start, end (the path's CPs, x y z), start_cp (the previous
    equilibrium's CP), start_lengths, end_lengths (unstretched length of each tether)."""
    p = rep.path
    fields = [("t0", [p.t0]), ("rate_deg_s", [p.rate_deg_s]), ("accel_deg_s2", [p.accel_deg_s2]),
              ("start", p.start), ("end", p.end), ("start_cp", rep.start_cp),
              ("start_lengths", rep.start_lengths), ("end_lengths", rep.end_lengths)]
    return {"layout": {"dim": [{"label": k, "size": len(v), "stride": len(v)} for k, v in fields],
                       "data_offset": 0},
            "data": [float(x) for _, v in fields for x in v]}


def repointing_from_message(msg):
    """The re-pointing a ``repointing_message`` holds (rclpy or decoded-log message); ValueError
    when a field is missing or a value is not finite."""
    data = np.asarray(msg.data, dtype=float)
    fields, k = {}, int(msg.layout.data_offset)
    for d in msg.layout.dim:
        fields[d.label] = data[k:k + d.size]
        k += d.size
    need = ("t0", "rate_deg_s", "accel_deg_s2", "start", "end", "start_cp", "start_lengths",
            "end_lengths")
    missing = [f for f in need if f not in fields]
    if missing or k > len(data) or not np.all(np.isfinite(data)):
        raise ValueError(f"not a re-pointing: missing {missing}" if missing
                         else "not a re-pointing: short or non-finite data")
    path = SlewPath(fields["start"].copy(), fields["end"].copy(), float(fields["t0"][0]),
                    float(fields["rate_deg_s"][0]), float(fields["accel_deg_s2"][0]))
    return Repointing(path, fields["start_cp"].copy(), fields["start_lengths"].copy(),
                      fields["end_lengths"].copy())


def equilibrium_message(t: float, model, eq) -> dict:
    """JointState: tether_i (position = unstretched length, effort = winch tension), then
    cp_x, cp_y, cp_z (position = the CP the equilibrium holds)."""
    n = model.n_tethers
    L = eq.tether_lengths(model)
    return {"header": header(t), "name": tether_names(n) + ["cp_x", "cp_y", "cp_z"],
            "position": [float(x) for x in L] + [float(c) for c in eq.desired_cp],
            "velocity": [], "effort": [float(x) for x in eq.winch_tensions] + [0.0, 0.0, 0.0]}


def stamp_to_time(st: dict) -> float:
    """The float time a node reads back from a header stamp (controllers use this, headless too)."""
    return st["sec"] + st["nanosec"] * 1e-9


def control_rate_messages(meas) -> list[tuple[str, str, dict]]:
    """Published every control period: the clock and what the winch controllers read."""
    t = meas.t
    return ([(*CLOCK, {"clock": stamp(t)})]
            + [(*top_state_topic(i), odometry(t, p, v, f"tether_{i + 1}_top"))
               for i, (p, v) in enumerate(zip(meas.top_positions, meas.top_velocities))])


FAILED_SUFFIX = "/failed"


def winch_names(names: list[str], failed) -> list[str]:
    """The JointState names of /lar/winches/state: a failed winch (its tether cut) is named
    ``tether_i/failed`` from then on, so the state itself says which winches work."""
    return [n + FAILED_SUFFIX if f else n for n, f in zip(names, failed)]


# what state_messages returns, in its order
STATE_RECORDED = (PAYLOAD_POSE, AEROSTAT_POSE, PAYLOAD_TWIST, AEROSTAT_TWIST, WINCH_STATE,
                  WINCH_POWER, WIND_PAYLOAD, WIND_AEROSTAT, CP_ERROR)


def state_messages(meas, names: list[str]) -> list[tuple[str, str, dict]]:
    """(topic, type, message) at the recording rate (markers and diagnostics apart)."""
    t = meas.t
    out = [
        (*PAYLOAD_POSE, pose_stamped(t, meas.payload_position, q=meas.payload_attitude)),
        (*AEROSTAT_POSE, pose_stamped(t, meas.aerostat_position, q=meas.aerostat_attitude)),
        (*PAYLOAD_TWIST, twist_stamped(t, meas.payload_velocity)),
        (*AEROSTAT_TWIST, twist_stamped(t, meas.aerostat_velocity, meas.aerostat_angular_velocity)),
        (*WINCH_STATE, {"header": header(t), "name": winch_names(names, meas.failed),
                        "position": [float(x) for x in meas.lengths],
                        "velocity": [float(x) for x in meas.reel_rates],
                        "effort": [float(x) for x in meas.winch_tensions]}),
        (*WINCH_POWER, {"layout": {"dim": [{"label": "tether", "size": len(names), "stride": 1}],
                                   "data_offset": 0},
                        "data": [float(x) for x in meas.winch_power]}),
        (*WIND_PAYLOAD, vector3_stamped(t, meas.wind_payload)),
        (*WIND_AEROSTAT, vector3_stamped(t, meas.wind_aerostat)),
        (*CP_ERROR, vector3_stamped(t, meas.cp_error)),
    ]
    return out


# -- a compiled span's messages as columns (``io.cdr.BulkLayout``): the same messages as the
# builders above give one by one, each numeric leaf a column with one value per message

_XYZ = ("x", "y", "z")
_STAMP = (("header", "stamp", "sec"), ("header", "stamp", "nanosec"))


def stamp_columns(times) -> list[np.ndarray]:
    """``stamp`` of each time: seconds and nanoseconds of the time rounded to a nanosecond."""
    ns = np.rint(np.asarray(times, dtype=float) * 1e9).astype(np.int64)
    return [ns // 1_000_000_000, ns % 1_000_000_000]


def _vector_paths(*prefix) -> list[tuple]:
    return [(*prefix, a) for a in _XYZ]


def _pose_leaves(P, Q) -> tuple[list, list]:
    """PoseStamped's position and orientation (Q scalar-first, the message x y z w)."""
    paths = _vector_paths("pose", "position") + [("pose", "orientation", a) for a in "xyzw"]
    return paths, [P[:, 0], P[:, 1], P[:, 2], Q[:, 1], Q[:, 2], Q[:, 3], Q[:, 0]]


def control_rate_columns(times, tops, vels) -> list[tuple[str, str, dict, list, list]]:
    """``control_rate_messages`` of every period of a span (times, top positions and velocities
    per period and tether) as (topic, type, template message, leaf paths, columns)."""
    first = control_rate_messages(SimpleNamespace(t=float(times[0]), top_positions=tops[0],
                                                  top_velocities=vels[0]))
    st = stamp_columns(times)
    out = [(*first[0][:2], first[0][2], [("clock", "sec"), ("clock", "nanosec")], st)]
    paths = [*_STAMP, *_vector_paths("pose", "pose", "position"),
             *_vector_paths("twist", "twist", "linear")]
    for i, (topic, type_name, m) in enumerate(first[1:]):
        cols = st + [tops[:, i, c] for c in range(3)] + [vels[:, i, c] for c in range(3)]
        out.append((topic, type_name, m, paths, cols))
    return out


def state_columns(times, fields: dict, names: list[str]) -> list[tuple[str, str, dict, list, list]]:
    """``state_messages`` at each of ``times`` (``fields``: name -> one row per time, as the
    compiled loop's record rows; every row with the same failed winches) as (topic, type,
    template message, leaf paths, columns), in ``STATE_RECORDED``'s order."""
    n = len(names)
    meas = SimpleNamespace(t=float(times[0]), **{k: v[0] for k, v in fields.items()})
    meas.failed = np.asarray(meas.failed) > 0.5
    first = state_messages(meas, names)
    st = stamp_columns(times)
    f = fields
    idx = list(range(n))
    leaves = [
        _pose_leaves(f["payload_position"], f["payload_attitude"]),
        _pose_leaves(f["aerostat_position"], f["aerostat_attitude"]),
        (_vector_paths("twist", "linear"), [f["payload_velocity"][:, c] for c in range(3)]),
        (_vector_paths("twist", "linear") + _vector_paths("twist", "angular"),
         [f["aerostat_velocity"][:, c] for c in range(3)]
         + [f["aerostat_angular_velocity"][:, c] for c in range(3)]),
        ([(k, i) for k in ("position", "velocity", "effort") for i in idx],
         [f[k][:, i] for k in ("lengths", "reel_rates", "winch_tensions") for i in idx]),
        ([("data", i) for i in idx], [f["winch_power"][:, i] for i in idx]),
        (_vector_paths("vector"), [f["wind_payload"][:, c] for c in range(3)]),
        (_vector_paths("vector"), [f["wind_aerostat"][:, c] for c in range(3)]),
        (_vector_paths("vector"), [f["cp_error"][:, c] for c in range(3)]),
    ]
    out = []
    for (topic, type_name, m), (paths, cols) in zip(first, leaves):
        stamped = "header" in m
        out.append((topic, type_name, m, [*_STAMP, *paths] if stamped else paths,
                    st + cols if stamped else cols))
    return out
