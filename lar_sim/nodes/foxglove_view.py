"""Live-view node: the running graph's /lar topics, /clock and /diagnostics on a Foxglove
WebSocket server, so that Foxglove (web app or desktop) shows the run as it happens.

``ros2 run lar_sim foxglove_view --ros-args -p port:=8765`` (``lar-sim bringup --view`` starts it)

Subscribes raw to every topic as it appears (as the recorder does) and forwards the CDR bytes on
a channel with the topic's ``ros2msg`` schema (:class:`lar_sim.io.live_view.LiveView`), stamped
with the graph's /clock, so the live view and a recorded log of the same run look alike.
Parameters: ``port`` (0: any free one), ``host`` (127.0.0.1: this machine only; 0.0.0.0 to
serve the network), ``prefixes``, and optionally the scenario (``--params-file``, as bring-up
gives it), whose topics are then served from the start.
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from lar_sim.errors import UsageError
from lar_sim.io import messages as msgs
from lar_sim.io.live_view import DEFAULT_HOST, DEFAULT_PORT, LiveView, check_port
from lar_sim.nodes.common import (
    RawTopics,
    check_parameter,
    check_prefixes,
    clock_ns,
    scenario_from_node,
    spin_main,
    steady_clock,
)

OWN = {"port": DEFAULT_PORT, "host": DEFAULT_HOST,
       "prefixes": ["/lar", "/clock", "/diagnostics"]}


class FoxgloveViewNode(Node):
    def __init__(self):
        super().__init__("foxglove_view", automatically_declare_parameters_from_overrides=True)
        scn, own = scenario_from_node(self, OWN, required=False)
        port = int(check_parameter("port", own["port"], integer=True, low=0, high=65535))
        if not isinstance(own["host"], str) or not own["host"]:
            raise UsageError(f"parameter 'host' must be an address such as 127.0.0.1, got "
                             f"{own['host']!r}")
        prefixes = check_prefixes(own["prefixes"])
        known = []  # the scenario's topics: channels before any client connects (LiveView)
        if scn is not None:
            known = [(t.name, t.type) for t in msgs.state_topics(scn.n_tethers)
                     + msgs.control_topics(scn.n_tethers) if t.name.startswith(prefixes)]
        self.view = LiveView(check_port(port, own["host"]), own["host"], topics=known)
        self.clock_ns = 0  # before the first /clock: the start of the run
        self.topics = RawTopics(self, prefixes,
                                lambda topic, type_name, latched: self.view.add_topic(
                                    topic, type_name), self.on_message)
        self.create_timer(0.1, self.topics.discover, clock=steady_clock())
        self.topics.discover()
        self.get_logger().info(f"live view on {self.view.url} (Foxglove: Open connection, "
                               f"Foxglove WebSocket; layout docs/foxglove_layout.json)")

    def on_message(self, topic: str, data: bytes):
        if topic == "/clock":
            self.clock_ns = clock_ns(data) or self.clock_ns
            self.view.time(self.clock_ns)
        self.view.forward(topic, data, self.clock_ns)

    def destroy_node(self):
        self.view.close()
        return super().destroy_node()


def main(argv=None):
    argv = sys.argv if argv is None else argv
    return spin_main(argv, "foxglove_view", "lar_sim live view: the /lar topics, /clock and "
                     "/diagnostics on a Foxglove WebSocket server. Parameters: port:=8765 (0: any "
                     "free), host:=127.0.0.1, prefixes:=[...].", FoxgloveViewNode)


if __name__ == "__main__":
    sys.exit(main())
