"""Statics server node: equilibria for pointing requests, and the setpoint path to them.

``ros2 run lar_sim statics_server --ros-args --params-file config/triple_sphere.yaml``

- service ``/lar/statics/compute`` (nav_msgs/srv/GetPlan): request.goal = desired payload pose
  in ``world`` (frame_id 'world', or '' for world; any other frame is refused: there is no
  transform tree to bring it into world); request.tolerance = CP force tolerance of Eq. 3.13 [N] (0: the scenario's);
  response.plan = the equilibrium shape, one PoseStamped per body and node, frame_id naming it:
  ``payload``, ``aerostat``, ``tether_<i>/node_<k>`` (k = 0 at the winch .. n at the CP) and
  ``leash/node_<k>`` (0 at the payload .. at the aerostat): 2 + n_t (n_ts + 1) + n_ls + 1
  poses, 38 for the triple tether; the payload's and the aerostat's orientations are their
  equilibrium attitudes (identity for a point body). An empty plan, and a logged reason, when
  none exists.
- every solve publishes ``/lar/statics/equilibrium`` (JointState, transient-local): names
  tether_1..n with position = unstretched length and effort = winch tension, then cp_x, cp_y,
  cp_z with position = the CP the equilibrium was solved for.
- topic ``/lar/pointing_request`` (PoseStamped): solve, publish the equilibrium, then announce
  the re-pointing once, whole, on ``/lar/pointing/path`` (std_msgs/Float64MultiArray,
  transient-local, labelled fields: ``io.messages.repointing_message``): a great circle from
  the present setpoint to the new CP with a trapezoidal rate profile
  (``pointing.slew_rate_deg_s``, ``pointing.slew_acceleration_deg_s2``) from t0, and the two
  equilibria of the feed-forward. t0 is the request's header stamp when that is still ahead
  of the node's clock (a scheduled re-pointing: in lockstep every controller has it before
  t0, so the run is the headless one), else the next tick. The controllers and the simulator
  evaluate that path at each measurement's time (``simulation.repointing``); samples of it on
  ``/lar/cp_setpoint`` (transient-local, every sample kept for late readers up to 1000,
  ``pointing.setpoint_rate``) are for the log and
  viewers only. A request outside the workspace, off the focal sphere, non-finite or in
  another frame than world is rejected with its reason on the log and /diagnostics; the
  previous path stays.
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node

from lar_sim import statics
from lar_sim.errors import LarSimError
from lar_sim.io import messages as msgs
from lar_sim.io import rosmsg
from lar_sim.nodes.common import (
    LATCHED_QOS,
    SETPOINT_QOS,
    STATE_QOS,
    message_class,
    scenario_from_node,
    spin_main,
)
from lar_sim.physics.model import build
from lar_sim.simulation import repointing
from lar_sim.simulation.repointing import Repointing, Schedule

OWN: dict = {}
FRAMES = ("world", "")  # '' = world


def check_frame(header) -> None:
    """LarSimError unless the pose is in world ('' taken as world)."""
    if header.frame_id not in FRAMES:
        raise LarSimError(f"frame_id {header.frame_id!r} is not accepted: give the pose in "
                          "'world' (or '' for world)")


def plan_poses(t: float, model, eq) -> list[dict]:
    P = model.extended(eq.positions)
    out = [msgs.pose_stamped(t, eq.positions[b], name, q=eq.attitude_of(model, b))
           for b, name in ((model.payload, "payload"), (model.aerostat, "aerostat"))]
    for i in range(model.n_tethers):
        for k, idx in enumerate(model.tether_nodes[i]):
            out.append(msgs.pose_stamped(t, P[idx], f"tether_{i + 1}/node_{k}"))
    for k, idx in enumerate(model.leash_nodes):
        out.append(msgs.pose_stamped(t, P[idx], f"leash/node_{k}"))
    return out


class StaticsServerNode(Node):
    def __init__(self):
        super().__init__("statics_server", automatically_declare_parameters_from_overrides=True)
        self.scn, own = scenario_from_node(self, OWN)
        self.model = build(self.scn)
        self.eq_pub = self.create_publisher(message_class("sensor_msgs/msg/JointState"),
                                            "/lar/statics/equilibrium", LATCHED_QOS)
        self.sp_pub = self.create_publisher(message_class(msgs.CP_SETPOINT[1]),
                                            msgs.CP_SETPOINT[0], SETPOINT_QOS)
        self.path_pub = self.create_publisher(message_class(msgs.REPOINTING[1]),
                                              msgs.REPOINTING[0], LATCHED_QOS)
        self.diag_pub = self.create_publisher(message_class(msgs.DIAGNOSTICS[1]),
                                              msgs.DIAGNOSTICS[0], STATE_QOS)
        GetPlan = message_class("nav_msgs/srv/GetPlan")
        self.create_service(GetPlan, "/lar/statics/compute", self.on_compute)
        self.create_subscription(message_class(msgs.CP_SETPOINT[1]), "/lar/pointing_request",
                                 self.on_pointing, STATE_QOS)
        eq = statics.equilibrium(self.model)
        first = Repointing.hold(eq.desired_cp, eq.tether_lengths(self.model))
        self.schedule = Schedule(first)  # what has been announced
        self.sampled = first  # the newest re-pointing whose samples are all published
        self.publish_equilibrium(eq)
        self.publish_setpoint(eq.desired_cp)
        self.publish_path(first)
        self.pending = None  # (equilibrium, requested t0) announced at the next timer tick
        self.slew = (self.scn.pointing.slew_rate_deg_s, self.scn.pointing.slew_acceleration_deg_s2)
        self.create_timer(1.0 / self.scn.pointing.setpoint_rate, self.on_timer)
        self.get_logger().info(f"initial pointing solved: residual {eq.residual_force:.2e} N")

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def publish_equilibrium(self, eq):
        self.eq_pub.publish(rosmsg.encode("sensor_msgs/msg/JointState",
                                          msgs.equilibrium_message(self.now_s(), self.model, eq)))

    def publish_setpoint(self, cp):
        self.sp_pub.publish(rosmsg.encode(msgs.CP_SETPOINT[1], msgs.pose_stamped(self.now_s(), cp)))

    def publish_path(self, rep: Repointing):
        self.path_pub.publish(rosmsg.encode(msgs.REPOINTING[1], msgs.repointing_message(rep)))

    def reject(self, reason: str):
        self.get_logger().error(f"pointing rejected: {reason}")
        self.diag_pub.publish(rosmsg.encode(msgs.DIAGNOSTICS[1], msgs.diagnostic_array(
            self.now_s(), [(msgs.ERROR, "lar_sim/statics_server", f"pointing rejected: {reason}", {})])))

    def solve(self, pos, tolerance: float = 0.0):
        """The refined equilibrium for a CP, or raise LarSimError with the reason."""
        return repointing.solve(self.model, [pos.x, pos.y, pos.z], tolerance)

    def on_compute(self, request, response):
        try:
            check_frame(request.goal.header)
            model, eq = self.solve(request.goal.pose.position, request.tolerance)
        except LarSimError as exc:
            self.reject(str(exc))
            response.plan.header.frame_id = "world"
            return response
        self.publish_equilibrium(eq)
        t = self.now_s()
        Pose = message_class("geometry_msgs/msg/PoseStamped")
        from rclpy.serialization import deserialize_message
        response.plan.header.frame_id = "world"
        response.plan.poses = [deserialize_message(rosmsg.encode("geometry_msgs/msg/PoseStamped", d), Pose)
                               for d in plan_poses(t, model, eq)]
        return response

    def on_pointing(self, msg):
        try:
            check_frame(msg.header)
        except LarSimError as exc:
            self.reject(str(exc))
            return
        p = msg.pose.position
        goal = (self.pending[0].desired_cp if self.pending is not None
                else self.schedule.items[-1].path.end)
        if np.all(np.isfinite([p.x, p.y, p.z])) and np.linalg.norm(np.array([p.x, p.y, p.z]) - goal) < 1e-3:
            return  # already going there (a repeated request)
        try:
            _, eq = self.solve(msg.pose.position)
        except LarSimError as exc:
            self.reject(str(exc))
            return
        self.publish_equilibrium(eq)
        # Announced at the next tick: after a solve the node's clock is stale (the /clock
        # messages that came meanwhile are still queued).
        self.pending = (eq, msgs.stamp_to_time({"sec": msg.header.stamp.sec,
                                                "nanosec": msg.header.stamp.nanosec}))

    def announce(self, t: float):
        eq, requested = self.pending
        self.pending = None
        if 0 < requested < t:
            self.get_logger().warn(f"re-pointing requested for t = {requested:.3f} s, solved "
                                   f"at {t:.3f} s: it starts now")
        rep = self.schedule.items[-1].then(max(t, requested), eq.desired_cp,
                                           eq.tether_lengths(self.model), *self.slew)
        self.schedule.add(rep)
        self.publish_path(rep)
        p = rep.path
        self.get_logger().info(f"re-pointing by {p.angle_deg:.2f} deg over {p.duration:.1f} s "
                               f"from t = {p.t0:.3f} s")

    def on_timer(self):
        t = self.now_s()  # read once: /clock may advance while this callback runs
        if self.pending is not None:
            self.announce(t)
        rep = self.schedule.at(t)
        if rep is self.sampled or t < rep.path.t0:
            return
        self.publish_setpoint(rep.path.at(t))
        if rep.path.fraction(t) >= 1.0:
            self.sampled = rep


def main(argv=None):
    return spin_main(sys.argv if argv is None else argv, "statics_server",
                     "lar_sim statics server: service /lar/statics/compute (nav_msgs/srv/GetPlan), "
                     "topic /lar/pointing_request -> /lar/statics/equilibrium and /lar/cp_setpoint. "
                     "Parameters: the scenario file.", StaticsServerNode)


if __name__ == "__main__":
    sys.exit(main())
