"""A short text summary of a log: where it is and the CP errors and tensions it holds."""

from __future__ import annotations

import math

from .mcap_log import read_messages


def log_extremes(path) -> dict:
    n = 0
    e_in = e_out = 0.0
    tmin, tmax = math.inf, 0.0
    t_end = 0.0
    for topic, _, t_ns, m in read_messages(path, topics=["/lar/cp_error", "/lar/winches/state"]):
        n += 1
        t_end = max(t_end, t_ns * 1e-9)
        if topic == "/lar/cp_error":
            v = m.vector
            e_in = max(e_in, math.hypot(v.x, v.y))
            e_out = max(e_out, abs(v.z))
        else:
            if m.effort:
                tmin = min(tmin, min(m.effort))
                tmax = max(tmax, max(m.effort))
    return {"messages_read": n, "max_error_in_focal_plane": e_in,
            "max_error_out_of_focal_plane": e_out, "tension_min": tmin, "tension_max": tmax,
            "end_time": t_end}


def summarize(path) -> str:
    x = log_extremes(path)
    return (f"log: {path}\n"
            f"  up to t = {x['end_time']:.2f} s: max CP error in the focal plane "
            f"{1e3 * x['max_error_in_focal_plane']:.3f} mm, out of it "
            f"{1e3 * x['max_error_out_of_focal_plane']:.3f} mm; winch tension "
            f"{x['tension_min']:.0f} .. {x['tension_max']:.0f} N")
