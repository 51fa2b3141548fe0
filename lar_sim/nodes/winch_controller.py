"""Winch-controller node, one process per tether.

``ros2 run lar_sim winch_controller --ros-args --params-file config/triple_sphere.yaml -p tether:=2``

Subscribes ``/lar/cp_setpoint`` (PoseStamped: desired payload pose), ``/lar/tether_<i>/top_state``
(Odometry: the tether's actual top node, position and velocity) and ``/lar/statics/equilibrium`` (JointState:
position = unstretched lengths of the equilibrium for the setpoint); publishes
``/lar/tether_<i>/length_cmd`` (Float64: commanded total unstretched length).

The law is the scenario's ``controller.law`` (``pid``: Eq. 4.6; ``scheduled``: per-winch gains
scaled with tether length), overridable with ``-p law:=scheduled``. With ``mode:=reactive``
(what lockstep uses) it answers each new top position exactly once; with ``mode:=timer`` it
commands at its own ``controller.period`` from the latest top position.

On a new pointing the statics server publishes the new equilibrium and a smooth setpoint path;
the base length of Eq. 4.6 (l_u10) then follows the equilibrium lengths in proportion to the
setpoint's progress along that path (feed-forward), the PID acting on the remaining error.
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node

from lar_control.feedforward import FeedForward
from lar_control.pid import GainSchedule, SetpointTrack, make_controller
from lar_sim.io import messages as msgs
from lar_sim.nodes.common import (
    LATCHED_QOS,
    LATEST_QOS,
    STATE_QOS,
    check_parameter,
    message_class,
    scenario_from_node,
    spin_main,
    steady_clock,
)
from lar_sim.physics.geometry import winch_positions

OWN = {"tether": 1, "law": "", "mode": "timer"}


class WinchControllerNode(Node):
    def __init__(self):
        super().__init__("winch_controller", automatically_declare_parameters_from_overrides=True)
        self.scn, own = scenario_from_node(self, OWN)
        self.index = check_parameter("tether", own["tether"], integer=True, low=1,
                                     high=self.scn.n_tethers) - 1
        self.law = check_parameter("law", own["law"] or self.scn.controller.law,
                                   choices=("pid", "scheduled"))
        self.mode = check_parameter("mode", own["mode"], choices=("timer", "reactive"))
        self.winches = winch_positions(self.scn.tethers)
        self.gains = GainSchedule.from_scenario(self.scn.controller)
        self.period = self.scn.controller.period
        self.ctrl = None
        self.setpoint = None  # the desired CP at the measurement being answered
        self.track = SetpointTrack(self.scn.controller.setpoint_horizon)
        self.feed = FeedForward(self.winches[self.index])
        self.last = None  # (stamp ns, time, top position, top velocity)
        self.answered = -1
        self.last_cmd = None
        self.Float64 = message_class(msgs.FLOAT64)
        self.pub = self.create_publisher(self.Float64, msgs.length_cmd_topic(self.index)[0],
                                         STATE_QOS)
        self.create_subscription(message_class(msgs.CP_SETPOINT[1]), msgs.CP_SETPOINT[0],
                                 self.on_setpoint, LATCHED_QOS)
        self.create_subscription(message_class("sensor_msgs/msg/JointState"),
                                 "/lar/statics/equilibrium", self.on_equilibrium, LATCHED_QOS)
        self.create_subscription(message_class(msgs.ODOMETRY), msgs.top_state_topic(self.index)[0],
                                 self.on_top, LATEST_QOS)
        if self.mode == "timer":
            self.create_timer(self.period, self.on_timer)
        else:
            self.create_timer(0.05, self.answer, clock=steady_clock())  # retry until ready

    def on_equilibrium(self, msg):
        """The newest equilibrium: this tether's length and the CP it was solved for (entries
        cp_x, cp_y, cp_z after the tethers)."""
        names = list(msg.name)
        try:
            L = float(msg.position[names.index(f"tether_{self.index + 1}")])
            cp = np.array([msg.position[names.index(k)] for k in ("cp_x", "cp_y", "cp_z")])
        except ValueError:
            self.get_logger().warn("equilibrium message without this tether or its CP")
            return
        self.feed.add(cp, L)
        if self.ctrl is None and self.setpoint is not None:
            self._make()

    def on_setpoint(self, msg):
        if not self.track.add_pose_stamped(msg):
            return
        self.setpoint = self.track.latest
        if self.ctrl is None and self.feed.equilibrium is not None:
            self._make()

    def _make(self):
        w = self.scn.winch
        self.ctrl = make_controller(self.law, self.winches, self.index, self.feed.equilibrium[1],
                                    self.gains, self.period, self.setpoint,
                                    (w.min_length, w.max_length))

    def on_top(self, msg):
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        st = msg.header.stamp
        self.last = (st.sec * 1_000_000_000 + st.nanosec,
                     msgs.stamp_to_time({"sec": st.sec, "nanosec": st.nanosec}),
                     np.array([p.x, p.y, p.z]), np.array([v.x, v.y, v.z]))
        if self.mode == "reactive":
            self.answer()

    def compute(self):
        _, t, top, velocity = self.last
        self.setpoint = self.track.at(t)
        self.ctrl.initial_length = self.feed.base_length(self.setpoint)
        return self.ctrl.update(t, top, self.setpoint, velocity)

    def send(self, value):
        m = self.Float64()
        m.data = float(value)
        self.pub.publish(m)

    def answer(self):
        """Reactive: one command per new top position, once ready and heard."""
        if self.ctrl is None or self.last is None or self.last[0] == self.answered:
            return
        if self.pub.get_subscription_count() == 0:
            return
        self.answered = self.last[0]
        self.last_cmd = self.compute()
        self.send(self.last_cmd)

    def on_timer(self):
        if self.ctrl is None or self.last is None:
            return
        self.send(self.compute())


def main(argv=None):
    return spin_main(sys.argv if argv is None else argv, "winch_controller",
                     "lar_sim winch controller (one per tether): subscribes /lar/cp_setpoint, "
                     "/lar/tether_<i>/top_state, /lar/statics/equilibrium; publishes "
                     "/lar/tether_<i>/length_cmd. Parameters: the scenario file, tether:=N, "
                     "law:=pid|scheduled, mode:=timer|reactive.", WinchControllerNode)


if __name__ == "__main__":
    sys.exit(main())
