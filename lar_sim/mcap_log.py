"""rosbag2-compatible MCAP logs: writing, reading and recovering.

What rosbag2 (Jazzy) writes and needs: profile ``ros2``; per channel message encoding ``cdr``
and a ``ros2msg`` schema named ``pkg/msg/Type``; channel metadata ``offered_qos_profiles`` (so
latched topics stay latched on playback) and ``topic_type_hash``; a complete summary (chunk and
message indexes, repeated schemas and channels, statistics); integer-nanosecond times > 0.
The scenario YAML and the seed go in a ``lar_sim`` metadata record.

Crash safety: the writer is chunked, so a killed process loses only its open chunk;
``recover()`` rewrites every complete chunk of a truncated file into a valid log.
"""

from __future__ import annotations

import os
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import CompressionType, Writer

from . import rosmsg
from .errors import LogError

# rosbag2's YAML for a QoS profile (rclcpp enums as integers: history 1 keep_last,
# reliability 1 reliable, durability 1 transient_local / 2 volatile, liveliness 1 automatic).
_INFINITE = "\n    sec: 2147483647\n    nsec: 4294967295"


def qos_yaml(latched: bool, depth: int = 10) -> str:
    return ("- history: 1\n"
            f"  depth: {depth}\n"
            "  reliability: 1\n"
            f"  durability: {1 if latched else 2}\n"
            f"  deadline:{_INFINITE}\n"
            f"  lifespan:{_INFINITE}\n"
            "  liveliness: 1\n"
            f"  liveliness_lease_duration:{_INFINITE}\n"
            "  avoid_ros_namespace_conventions: false\n")


class LogWriter:
    """Writes ROS 2 messages (dicts encoded here, or CDR bytes as received) into an MCAP."""

    def __init__(self, path: str | os.PathLike, chunk_size: int = 64 * 1024):
        self.path = Path(path)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="lar_sim")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self.count = 0
        self.closed = False

    def add_topic(self, name: str, type_name: str, latched: bool = False) -> int:
        if name in self._channels:
            return self._channels[name][0]
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg",
                data=rosmsg.schema_text(type_name).encode())
        cid = self._writer.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": qos_yaml(latched), "topic_type_hash": ""})
        self._channels[name] = (cid, type_name)
        return cid

    def write(self, topic: str, t_ns: int, msg, publish_ns: int | None = None) -> None:
        cid, type_name = self._channels[topic]
        data = msg if isinstance(msg, (bytes, bytearray, memoryview)) else rosmsg.encode(type_name, msg)
        t_ns = max(int(t_ns), 1)  # rosbag2 needs times > 0
        self._writer.add_message(channel_id=cid, log_time=t_ns, data=bytes(data),
                                 publish_time=max(int(publish_ns or t_ns), 1), sequence=0)
        self.count += 1

    def add_metadata(self, name: str, data: dict) -> None:
        self._writer.add_metadata(name, {k: str(v) for k, v in data.items()})

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._writer.finish()
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


RECOVER_HINT = ("the log has no summary (the writer was killed?); recover its complete chunks "
                "with `lar-sim recover {path} --out FIXED.mcap`")


def open_reader(path: str | os.PathLike):
    p = Path(path)
    if not p.is_file():
        raise LogError(f"log not found: '{p}'")
    f = open(p, "rb")
    try:
        reader = make_reader(f)
        reader.get_summary()
        if reader.get_summary() is None:
            raise LogError(RECOVER_HINT.format(path=p))
    except (McapError, ValueError, EOFError, OSError) as exc:
        f.close()
        raise LogError(f"'{p}' is not a readable MCAP log ({exc}); "
                       + RECOVER_HINT.format(path=p)) from None
    return f, reader


def read_messages(path, topics=None):
    """Yield (topic, type_name, log_time_ns, decoded message) in log-time order."""
    f, reader = open_reader(path)
    with f:
        try:
            for schema, channel, message in reader.iter_messages(topics=topics):
                yield channel.topic, schema.name, message.log_time, rosmsg.decoder(schema.name)(message.data)
        except McapError as exc:
            raise LogError(f"'{path}' is corrupt: {exc}") from None


def read_metadata(path) -> dict:
    f, reader = open_reader(path)
    with f:
        return {m.name: dict(m.metadata) for m in reader.iter_metadata()}


def recover(src, dst) -> int:
    """Copy every complete message of a truncated or corrupt MCAP into a new valid file."""
    src, dst = Path(src), Path(dst)
    if not src.is_file():
        raise LogError(f"log not found: '{src}'")
    count = 0
    schemas, channels, metadata = {}, {}, []
    msgs = []
    with open(src, "rb") as f:
        reader = NonSeekingReader(f)
        try:
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                if schema is not None:
                    schemas[schema.id] = schema
                channels[channel.id] = (channel, schema)
                msgs.append((channel.id, message))
        except Exception:  # the cut: everything before it is kept
            pass
        f.seek(0)
        try:
            from mcap.records import Metadata
            from mcap.stream_reader import StreamReader
            for rec in StreamReader(f, skip_magic=False).records:
                if isinstance(rec, Metadata):
                    metadata.append(rec)
        except Exception:
            pass
    with open(dst, "wb") as out:
        w = Writer(out, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="lar_sim recover")
        sid_map, cid_map = {}, {}
        for cid, (channel, schema) in channels.items():
            if schema.id not in sid_map:
                sid_map[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            cid_map[cid] = w.register_channel(channel.topic, channel.message_encoding,
                                              sid_map[schema.id], dict(channel.metadata))
        for cid, m in sorted(msgs, key=lambda x: x[1].log_time):
            w.add_message(cid_map[cid], m.log_time, m.data, m.publish_time, m.sequence)
            count += 1
        for md in metadata:
            w.add_metadata(md.name, dict(md.metadata))
        w.finish()
    return count
