"""A winch controller of your own: a template to copy (docs/write_a_controller.md).

One process per tether. It reads the statics server's equilibrium (/lar/statics/equilibrium:
each tether's unstretched length and the CP it holds) and its tether's top state
(/lar/tether_<i>/top_state), and answers every state with a length command
(/lar/tether_<i>/length_cmd): here a PD law on the winch-to-CP distance (Eq. 4.6 without its
integral term). Run it in place of the shipped law:

    lar-sim bringup triple_sphere_gusts --controller examples.my_controller
"""

import math

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64


class MyController(Node):
    def __init__(self):
        super().__init__("my_controller", automatically_declare_parameters_from_overrides=True)
        def p(name):  # a value of the scenario file, which every node gets as its parameters
            return self.get_parameter(name).value
        self.i = p("tether") - 1  # bring-up starts one process per tether: tether:=1..n
        az, r = math.radians(p("tethers.winch_azimuth_deg")[self.i]), p("tethers.winch_radius")[self.i]
        self.winch = np.array([r * math.cos(az), r * math.sin(az), p("tethers.winch_height")[self.i]])
        self.kp, self.kd = p("controller.kp"), p("controller.kd")
        self.pub = None  # made once the equilibrium is known: a lockstep simulator waits for it
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(JointState, "/lar/statics/equilibrium", self.on_equilibrium, latched)
        self.create_subscription(Odometry, f"/lar/tether_{self.i + 1}/top_state", self.on_state, 1)

    def on_equilibrium(self, msg):
        self.base = msg.position[self.i]  # the unstretched length that holds the CP in steady wind
        self.cp = np.array(msg.position[-3:])  # that CP (a new pointing: a new equilibrium)
        if self.pub is None:
            self.pub = self.create_publisher(Float64, f"/lar/tether_{self.i + 1}/length_cmd", 1)

    def on_state(self, msg):
        if self.pub is None:
            return
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        d = np.array([p.x, p.y, p.z]) - self.winch
        L = float(np.linalg.norm(d))
        error = float(np.linalg.norm(self.cp - self.winch)) - L  # < 0: too far out, reel in
        rate = -float(d @ [v.x, v.y, v.z]) / L  # d(error)/dt
        self.pub.publish(Float64(data=self.base + self.kp * error + self.kd * rate))


def main(args=None):
    rclpy.init(args=args)
    node = MyController()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
