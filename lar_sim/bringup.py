"""``lar-sim bringup``: the node graph without ros2 launch (launch is not on PyPI).

Starts the recorder (if --out), the statics server, one winch controller per tether and the
simulator, as launch/lar_sim.launch.py does; forwards SIGINT/SIGTERM; when the simulator stops
after --duration simulated seconds it shuts the rest down cleanly (SIGINT, then SIGKILL after a
grace period), the recorder last so that it finalizes the log.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from . import scenario as scenario_mod
from .errors import LarSimError

GRACE = 10.0


def node_command(module: str, params_file: Path, *params: str) -> list[str]:
    cmd = [sys.executable, "-m", module, "--ros-args", "--params-file", str(params_file)]
    for p in params:
        cmd += ["-p", p]
    return cmd


def plan(scenario_path: Path, n_tethers: int, clock: str, duration: float, out, law: str = "",
         real_time_factor: float = 1.0, controllers: bool = True) -> list[tuple[str, list[str]]]:
    procs = []
    if out is not None:
        procs.append(("recorder", node_command("lar_sim.nodes.recorder", scenario_path,
                                               f"output:={out}", "time_source:=sim")))
    procs.append(("statics_server", node_command("lar_sim.nodes.statics_server", scenario_path,
                                                 "use_sim_time:=true")))
    mode = "reactive" if clock == "lockstep" else "timer"
    if controllers:
        for i in range(n_tethers):
            extra = [f"law:={law}"] if law else []
            procs.append((f"winch_controller_{i + 1}", node_command(
                "lar_control.node", scenario_path, f"tether:={i + 1}", f"mode:={mode}",
                "use_sim_time:=true", *extra)))
    procs.append(("simulator", node_command(
        "lar_sim.nodes.simulator", scenario_path, f"clock:={clock}", f"stop_time:={float(duration)}",
        f"real_time_factor:={float(real_time_factor)}",
        f"wait_for_recorder:={'true' if out is not None else 'false'}",
        f"controllers:={'true' if controllers else 'false'}")))
    return procs


def stop_all(children: list[tuple[str, subprocess.Popen]]) -> None:
    """SIGINT every child (the recorder last), then SIGKILL what is still running."""
    order = [c for c in children if c[0] != "recorder"] + [c for c in children if c[0] == "recorder"]
    for name, p in order:
        if p.poll() is None:
            if name == "recorder":
                time.sleep(1.0)  # let the last messages arrive
            p.send_signal(signal.SIGINT)
            try:
                p.wait(GRACE)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def bringup(scenario: str, duration: float | None, out, clock: str, law: str = "",
            real_time_factor: float = 1.0, quiet: bool = False) -> int:
    path = scenario_mod.resolve_path(scenario).resolve()
    scn = scenario_mod.load(path)
    duration = scn.duration if duration is None else duration
    if not duration > 0:
        raise LarSimError(f"--duration must be > 0, got {duration}")
    if clock not in ("realtime", "fast", "lockstep"):
        raise LarSimError(f"--clock must be realtime, fast or lockstep, got {clock!r}")
    if out is not None:
        out = Path(out).resolve()
        if not out.parent.is_dir():
            raise LarSimError(f"--out '{out}': folder '{out.parent}' does not exist")
    children: list[tuple[str, subprocess.Popen]] = []
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    stopping = {"flag": False}

    def forward(signum, frame):
        stopping["flag"] = True

    old = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        for name, cmd in plan(path, scn.n_tethers, clock, duration, out, law, real_time_factor):
            stdout = subprocess.DEVNULL if quiet else None
            children.append((name, subprocess.Popen(cmd, env=env, stdout=stdout,
                                                    stderr=subprocess.STDOUT if quiet else None)))
        sim = children[-1][1]
        t0 = time.perf_counter()
        while not stopping["flag"]:
            if sim.poll() is not None:
                break
            dead = [n for n, p in children if p.poll() is not None and n != "simulator"]
            if dead and any(n in ("recorder", "statics_server") for n in dead):
                print(f"lar-sim bringup: {', '.join(dead)} exited early", file=sys.stderr)
                break
            time.sleep(0.1)
        wall = time.perf_counter() - t0
        rc = sim.poll()
    finally:
        stop_all(children)
        for s, h in old.items():
            signal.signal(s, h)
    if not quiet:
        print(f"lar-sim bringup: {scn.name}, clock {clock}, {duration:g} s simulated in {wall:.1f} s wall")
    if out is not None and out.exists() and not quiet:
        from .report_summary import summarize
        print(summarize(out))
    return 0 if rc == 0 and not stopping["flag"] else (rc or 130)
