"""The ROS 2 node graph over real processes (issue 3): lockstep equality, re-pointing, swapping
controllers, replay, faults, real time. Each run has its own ROS_DOMAIN_ID on localhost."""

from __future__ import annotations

import collections
import math
import signal
import sys
import time

import numpy as np
import pytest

from rosproc import TURBULENT, Procs, env, isolate_domain, scenario_file, wait_for

isolate_domain()
rclpy = pytest.importorskip("rclpy")

from lar_sim import mcap_log  # noqa: E402
from lar_sim import scenario as scenario_mod  # noqa: E402
from lar_sim.run import simulate  # noqa: E402


@pytest.fixture
def procs():
    p = Procs()
    yield p
    p.stop_all()


@pytest.fixture(scope="module")
def probe():
    rclpy.init()
    from rclpy.node import Node
    node = Node("lar_test_probe")
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def spin_for(node, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)


def series(path, topic):
    out = {}
    for _, _, _, m in mcap_log.read_messages(path, topics=[topic]):
        st = m.header.stamp
        out[st.sec * 1_000_000_000 + st.nanosec] = m
    return out


def bringup(procs, scenario, duration, out, *extra, clock="lockstep", log=None):
    cmd = [sys.executable, "-m", "lar_sim.cli", "bringup", str(scenario), "--duration", str(duration),
           "--clock", clock, *extra]
    if out is not None:
        cmd += ["--out", str(out)]
    return procs.start(cmd, log)


def test_lockstep_bringup_equals_headless(procs, tmp_path):
    """120 s closed loop in turbulence: the bring-up's logged CP error equals the headless run of
    the same scenario and seed to 1e-9 m, stamp by stamp."""
    scn_path = scenario_file(tmp_path, **TURBULENT)
    log = tmp_path / "bringup.mcap"
    p = bringup(procs, scn_path, 120, log, log=tmp_path / "bringup.log")
    assert p.wait(900) == 0, (tmp_path / "bringup.log").read_text()[-3000:]
    head = tmp_path / "headless.mcap"
    scn = scenario_mod.load(scn_path)
    simulate(scn, 120.0, control=True, out=head, progress=False)
    a, b = series(head, "/lar/cp_error"), series(log, "/lar/cp_error")
    assert len(a) == 120 * 50 + 1 and set(a) == set(b)
    diff = max(max(abs(a[k].vector.x - b[k].vector.x), abs(a[k].vector.y - b[k].vector.y),
                   abs(a[k].vector.z - b[k].vector.z)) for k in a)
    assert diff <= 1e-9
    # The controllers did act: lengths moved by centimetres at least.
    ws = series(log, "/lar/winches/state")
    first, last = ws[min(ws)], ws[max(ws)]
    assert max(abs(x - y) for x, y in zip(first.position, last.position)) > 0.01
    meta = mcap_log.read_metadata(log)["lar_sim"]
    assert meta["seed"] == "1" and "ros__parameters" in meta["scenario_yaml"]
