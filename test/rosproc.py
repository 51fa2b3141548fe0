"""Helpers for tests over real ROS 2 processes: an isolated domain, processes stopped by pid."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config" / "triple_sphere.yaml"


def isolate_domain() -> int:
    """Give this test run its own ROS_DOMAIN_ID (before rclpy.init) and stay on localhost:
    100..199 from the pid, or under pytest-xdist from the run's main process and the worker's
    number (workers gw0, gw1, ... of one run never share a domain)."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if worker.startswith("gw") and worker[2:].isdigit():
        dom = 100 + (os.getppid() % 25) * 4 + int(worker[2:]) % 4
    else:
        dom = 100 + os.getpid() % 100
    dom = int(os.environ.get("LAR_TEST_DOMAIN", 0)) or dom
    os.environ["ROS_DOMAIN_ID"] = str(dom)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return dom


def env() -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + os.pathsep + e.get("PYTHONPATH", "")
    return e


def scenario_file(tmp_path: Path, **replace) -> Path:
    """The default scenario with text replacements, written to tmp_path."""
    text = CONFIG.read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new, 1)
    p = tmp_path / "scenario.yaml"
    p.write_text(text)
    return p


# A bring-up's search for another simulator on its domain (3.5 s before starting, 3.5 s more in
# the simulator), skipped where the domain is this test run's alone and no refusal is tested.
NO_SEARCH = ("--discovery-wait", "0")

TURBULENT = {"        enabled: false           # off for the statics/dynamics match of Section 3.4":
             "        enabled: true"}


class Procs:
    """Start processes; stop every one of them by pid (SIGINT, then SIGKILL)."""

    def __init__(self):
        self.procs: list[subprocess.Popen] = []

    def node(self, module: str, params_file: Path | None, *params: str, log: Path | None = None):
        cmd = [sys.executable, "-m", module, "--ros-args"]
        if params_file is not None:
            cmd += ["--params-file", str(params_file)]
        for p in params:
            cmd += ["-p", p]
        return self.start(cmd, log)

    def start(self, cmd: list[str], log: Path | None = None) -> subprocess.Popen:
        out = open(log, "w") if log else subprocess.DEVNULL
        p = subprocess.Popen(cmd, env=env(), stdout=out, stderr=subprocess.STDOUT, cwd=ROOT,
                             start_new_session=True)
        self.procs.append(p)
        return p

    def stop(self, p: subprocess.Popen, sig=signal.SIGINT, timeout: float = 15.0) -> int:
        if p.poll() is None:
            try:
                os.kill(p.pid, sig)
            except ProcessLookupError:
                pass
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        return p.returncode

    def stop_all(self):
        for p in reversed(self.procs):
            self.stop(p)
            try:
                os.killpg(p.pid, signal.SIGKILL)  # children of bring-up, if any
            except (ProcessLookupError, PermissionError):
                pass


def wait_for(pred, timeout: float, step: float = 0.1, spin=None) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if spin is not None:
            spin(step)
        else:
            time.sleep(step)
        if pred():
            return True
    return False


def series(path, topic):
    """A logged topic's messages by header stamp [ns]."""
    from lar_sim.io import mcap_log
    out = {}
    for _, _, _, m in mcap_log.read_messages(path, topics=[topic]):
        st = m.header.stamp
        out[st.sec * 1_000_000_000 + st.nanosec] = m
    return out
