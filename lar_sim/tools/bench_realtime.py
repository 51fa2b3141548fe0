"""``lar-sim bench-realtime``: deadline misses of the real-time simulator over a long run.

Starts the bring-up graph with the real-time clock (simulator, reactive controllers,
statics server and, unless told not to, the recorder writing an MCAP log), listens to
/diagnostics for the simulator's real-time factor and deadline-miss count, and to
/lar/payload/pose for the publish rate, then stops every process and counts what the log holds.
A benchmark, not a test: the machine is shared, so the figures are what this run saw.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from lar_sim import scenario as scenario_mod
from lar_sim.tools.bringup import plan, stop_all


def bench_realtime(scenario: str = "triple_sphere", minutes: float = 10.0, record: bool = True,
                   out=None) -> dict:
    """The figures of one real-time run of ``minutes`` wall minutes; with ``record`` the
    recorder writes the log to ``out`` (default: a temporary file, removed afterwards)."""
    import tempfile

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped

    from lar_sim.nodes.common import own_executor

    path = scenario_mod.resolve_path(scenario).resolve()
    scn = scenario_mod.load(path)
    duration = minutes * 60.0
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(__file__).resolve().parent.parent) + os.pathsep + env.get("PYTHONPATH", "")
    tmp = None
    if record and out is None:
        tmp = tempfile.TemporaryDirectory(prefix="lar_bench_realtime_")
        out = Path(tmp.name) / "bench_realtime.mcap"
    elif record:
        from lar_sim.io.outputs import check_output_file

        out = check_output_file(out, what="--out")  # named here, not by the recorder's process
    children = []
    for name, cmd in plan(path, scn.n_tethers, "realtime", duration + 30.0,
                          out if record else None):
        children.append((name, subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                                                stderr=subprocess.DEVNULL)))
    rclpy.init()
    node = rclpy.create_node("lar_bench_realtime")
    last = {}
    poses = []
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: last.update(
        {v.key: v.value for s in m.status if s.name == "lar_sim/simulator" for v in s.values}), 10)
    node.create_subscription(PoseStamped, "/lar/payload/pose", lambda m: poses.append(time.monotonic()), 100)
    ex = own_executor(node)
    try:
        t_end = time.monotonic() + 60.0
        while "sim_time" not in last and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.1)
        start = dict(last)
        poses.clear()
        t0 = time.monotonic()
        next_print = t0
        while time.monotonic() - t0 < duration:
            ex.spin_once(timeout_sec=0.1)
            if time.monotonic() >= next_print:
                next_print += 30.0
                sys.stderr.write(f"\rbench-realtime {time.monotonic() - t0:6.0f}/{duration:.0f} s wall, "
                                 f"misses {last.get('deadline_misses', '?')}, rtf {last.get('real_time_factor', '?')}")
                sys.stderr.flush()
        sys.stderr.write("\n")
        wall = time.monotonic() - t0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop_all(children)
    misses = int(last.get("deadline_misses", 0)) - int(start.get("deadline_misses", 0) or 0)
    sim_t = float(last.get("sim_time", 0.0)) - float(start.get("sim_time", 0.0) or 0.0)
    res = {"wall_seconds": wall, "sim_seconds": sim_t, "deadline_misses": misses,
           "periods": int(round(sim_t / scn.controller.period)),
           "real_time_factor": sim_t / wall if wall > 0 else 0.0,
           "publish_rate_hz": (len(poses) - 1) / wall if len(poses) > 1 else 0.0,
           "recorded_messages": None, "recorded_sim_seconds": None}
    if record:
        from lar_sim.io.mcap_log import open_reader

        try:
            f, reader = open_reader(out)
            with f:
                st = reader.get_summary().statistics
            res["recorded_messages"] = int(st.message_count)
            res["recorded_sim_seconds"] = (st.message_end_time - st.message_start_time) * 1e-9
        except Exception as exc:  # what the run left is reported, not raised
            res["recorded_messages"] = f"the log could not be read ({exc})"
        if tmp is not None:
            tmp.cleanup()
        else:
            res["log"] = str(out)
    return res
