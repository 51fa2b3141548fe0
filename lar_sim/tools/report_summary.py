"""A short text summary of a log: where it is and the CP errors and tensions it holds.

A log with neither /lar/cp_error nor /lar/winches/state is said to hold none (a run stopped
before its first sample); one with them of another type is refused as not a lar_sim log.
"""

from __future__ import annotations

import math

from lar_sim.errors import LogError
from lar_sim.io import messages as msgs
from lar_sim.io.mcap_log import read_messages

TYPES = dict([msgs.CP_ERROR, msgs.WINCH_STATE])


def log_extremes(path) -> dict:
    n = n_err = 0
    e_in = e_out = 0.0
    tmin, tmax = math.inf, -math.inf
    t_end = 0.0
    for topic, type_name, t_ns, m in read_messages(path, topics=list(TYPES)):
        if type_name != TYPES[topic]:
            raise LogError(f"'{path}': {topic} has type {type_name}, not {TYPES[topic]}: "
                           "not a lar_sim log")
        n += 1
        t_end = max(t_end, t_ns * 1e-9)
        if topic == msgs.CP_ERROR[0]:
            n_err += 1
            v = m.vector
            e_in = max(e_in, math.hypot(v.x, v.y))
            e_out = max(e_out, abs(v.z))
        elif m.effort:
            tmin = min(tmin, min(m.effort))
            tmax = max(tmax, max(m.effort))
    return {"messages_read": n, "cp_error_messages": n_err, "max_error_in_focal_plane": e_in,
            "max_error_out_of_focal_plane": e_out, "tension_min": tmin, "tension_max": tmax,
            "end_time": t_end}


def summarize(path) -> str:
    x = log_extremes(path)
    if x["messages_read"] == 0:
        return f"log: {path}\n  no {' or '.join(TYPES)} messages in it"
    err = (f"max CP error in the focal plane {1e3 * x['max_error_in_focal_plane']:.3f} mm, out of "
           f"it {1e3 * x['max_error_out_of_focal_plane']:.3f} mm" if x["cp_error_messages"]
           else f"no {msgs.CP_ERROR[0]} messages")
    tens = (f"winch tension {x['tension_min']:.0f} .. {x['tension_max']:.0f} N"
            if x["tension_min"] <= x["tension_max"] else "no winch tensions")
    return f"log: {path}\n  up to t = {x['end_time']:.2f} s: {err}; {tens}"
