"""What the nodes share: scenario from ROS parameters, QoS profiles, message classes."""

from __future__ import annotations

import importlib
import signal
import sys

import yaml
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .. import scenario as scenario_mod

# Parameters that every rclpy node has, or that belong to a node rather than to the physics.
_ROS_BUILTIN = ("use_sim_time", "start_type_description_service")

STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Streams where only the newest sample matters to the node acting on it (length commands at the
# simulator, the tether-top state at a controller): a consumer that falls behind (a loaded
# machine) takes the newest value instead of working through a backlog of stale ones. rclpy takes
# one message per subscription per wait, so a deep queue there grows without bound once the
# producer outpaces it, and a new publisher's message waits behind up to `depth` old ones.
LATEST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def steady_clock():
    """A wall clock for timers that must run before (or without) /clock, e.g. discovery."""
    from rclpy.clock import Clock, ClockType

    return Clock(clock_type=ClockType.STEADY_TIME)


def message_class(type_name: str):
    """'geometry_msgs/msg/PoseStamped' -> the rclpy message class."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def node_parameters(node: Node, own: dict) -> tuple[dict, dict]:
    """Split the node's parameters into (scenario tree, the node's own values).

    ``own`` maps the node's own parameter names to defaults; they are declared if the
    parameter file did not set them."""
    for name, default in own.items():
        if not node.has_parameter(name):
            node.declare_parameter(name, default)
    tree: dict = {}
    mine = {}
    for name, param in node._parameters.items():  # noqa: SLF001 - the declared set
        if name in _ROS_BUILTIN:
            continue
        value = param.value
        if hasattr(value, "tolist"):
            value = value.tolist()
        elif not isinstance(value, (str, bytes, bool, int, float)) and value is not None:
            value = list(value)
        if name in own:
            mine[name] = value
            continue
        d = tree
        parts = name.split(".")
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = value
    return tree, mine


def scenario_from_node(node: Node, own: dict):
    tree, mine = node_parameters(node, own)
    if not tree:
        raise scenario_mod.ScenarioError(
            f"{node.get_name()}: no scenario parameters; start with "
            "--ros-args --params-file config/triple_sphere.yaml")
    text = yaml.safe_dump({"/**": {"ros__parameters": tree}}, sort_keys=False)
    return scenario_mod.loads(text, where=f"{node.get_name()} parameters"), mine


def install_signal_handlers(on_stop) -> None:
    """SIGINT/SIGTERM call ``on_stop`` once (to finalize files) before the node shuts down."""
    def handler(signum, frame):
        on_stop()
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def check_help(argv, prog: str, description: str) -> None:
    """``--help`` (and stray arguments) before rclpy starts: argparse on the non-ROS arguments."""
    import argparse

    from rclpy.utilities import remove_ros_args

    argparse.ArgumentParser(prog=prog, description=description).parse_args(remove_ros_args(argv)[1:])


def spin_main(argv, prog: str, description: str, make_node) -> int:
    """The plain node main: --help, init, spin until SIGINT, shut down; a bad parameter
    (any error while building the node) is reported by name with exit status 2."""
    import rclpy

    check_help(argv, prog, description)
    rclpy.init(args=argv)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - reported, not swallowed
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
