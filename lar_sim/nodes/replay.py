"""Replay: republish an MCAP log with its original timing scaled by a rate, /clock included.

``ros2 run lar_sim replay run.mcap [--rate R] [--topics T ...]``

Each channel is republished with its recorded QoS durability (latched topics stay latched), the
CDR bytes exactly as logged, in log-time order; message i goes out at wall time
(log_time_i - log_time_0) / R after the start. The log's own /clock messages drive sim time.
"""

from __future__ import annotations

import argparse
import sys
import time

import yaml

from ..errors import LarSimError
from ..mcap_log import open_reader


def load(path, topics=None):
    f, reader = open_reader(path)
    with f:
        summary = reader.get_summary()
        channels = {}
        for ch in summary.channels.values():
            if topics and ch.topic not in topics:
                continue
            schema = summary.schemas[ch.schema_id]
            latched = False
            try:
                prof = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "") or "[]") or []
                latched = any(int(p.get("durability", 2)) == 1 for p in prof)
            except (yaml.YAMLError, ValueError, AttributeError, TypeError):
                pass
            channels[ch.id] = (ch.topic, schema.name, latched)
        msgs = [(m.log_time, ch.id, m.data) for _, ch, m in reader.iter_messages(
            topics=[c[0] for c in channels.values()]) if ch.id in channels]
    return channels, msgs


def main(argv=None):
    argv = sys.argv if argv is None else argv
    from rclpy.utilities import remove_ros_args

    ap = argparse.ArgumentParser(prog="replay", description=__doc__.split("\n\n")[0])
    ap.add_argument("log", help="MCAP log written by lar_sim (or rosbag2)")
    ap.add_argument("--rate", type=float, default=1.0, help="time scale (4 = four times faster)")
    ap.add_argument("--topics", nargs="*", help="only these topics")
    ap.add_argument("--wait", type=float, default=2.0, metavar="S",
                    help="wait up to S seconds for every topic to have a subscriber before starting")
    args = ap.parse_args(remove_ros_args(argv)[1:])
    if not args.rate > 0:
        print(f"replay: error: --rate must be > 0, got {args.rate}", file=sys.stderr)
        return 2
    try:
        channels, msgs = load(args.log, set(args.topics) if args.topics else None)
    except LarSimError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return 2
    import rclpy
    from rclpy.node import Node

    from .common import LATCHED_QOS, STATE_QOS, message_class

    rclpy.init(args=argv)
    node = Node("replay")
    pubs = {cid: node.create_publisher(message_class(tn), topic, LATCHED_QOS if latched else STATE_QOS)
            for cid, (topic, tn, latched) in channels.items()}
    # Let subscribers (a recorder, say) discover and match every publisher before the first
    # message, or give up after --wait seconds.
    deadline = time.monotonic() + max(args.wait, 0.0)
    while time.monotonic() < deadline and not all(p.get_subscription_count() > 0 for p in pubs.values()):
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.2)
    node.get_logger().info(f"replaying {len(msgs)} messages at {args.rate}x")
    try:
        if msgs:
            t0_log = msgs[0][0]
            t0 = time.perf_counter()
            for log_time, cid, data in msgs:
                due = t0 + (log_time - t0_log) * 1e-9 / args.rate
                delay = due - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                pubs[cid].publish(bytes(data))
            node.get_logger().info(f"replayed {len(msgs)} messages in "
                                   f"{time.perf_counter() - t0:.3f} s")
        time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
