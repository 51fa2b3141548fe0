"""A Foxglove WebSocket server that carries ROS 2 messages as they are on the wire.

Each topic becomes a channel with message encoding ``cdr`` and a ``ros2msg`` schema named
``pkg/msg/Type`` whose text is the installed .msg definitions (:func:`rosmsg.schema_text`), the
same pair the MCAP log uses: Foxglove decodes a live message exactly as it decodes the recorded
one, and the layout in docs/foxglove_layout.json serves both. The bytes are forwarded untouched
(no decode, no re-encode), so the viewer costs the graph one copy per message.

Uses the ``foxglove-sdk`` package (extra ``view``); ROS-free, so the node that feeds it stays a
thin subscription loop.
"""

from __future__ import annotations

import socket

from lar_sim.errors import UsageError
from lar_sim.io import rosmsg

DEFAULT_PORT = 8765
DEFAULT_HOST = "127.0.0.1"
INSTALL_HINT = "pip install -e '.[view]'"


def check_available() -> None:
    """UsageError unless the foxglove-sdk package can be imported."""
    try:
        import foxglove  # noqa: F401
    except ImportError:
        raise UsageError(f"the live view needs the foxglove-sdk package: {INSTALL_HINT}") from None


def check_port(port, host: str = DEFAULT_HOST) -> int:
    """The port as an int when it is 1..65535 and free on ``host``; UsageError naming it otherwise
    (0, an ephemeral port, is allowed: the server reports the one it took)."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise UsageError(f"the view port must be an integer 0..65535, got {port!r}")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as exc:
            raise UsageError(f"the view port {port} on {host} is not free ({exc.strerror}): "
                             "choose another with --view-port") from None
    return port


class LiveView:
    """The server and one channel per topic; ``add_topic`` then ``forward`` per message.

    ``topics`` ((name, type) pairs) are made channels before the server starts, so a client
    gets them in the advertisement it receives on connecting. A channel added while a client is
    connected is advertised to it at once, and foxglove-sdk 0.30.3 may then answer that
    client's immediate subscription with "Unknown channel ID" and send it nothing on that
    channel (seen here on 2 of 21 channels of a graph's start). Channels that exist before the
    client connects have never shown this."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = DEFAULT_HOST, name: str = "lar_sim",
                 topics=()):
        check_available()
        import foxglove

        self._fx = foxglove
        self.context = foxglove.Context()
        self.channels: dict = {}
        for topic, type_name in topics:
            self.add_topic(topic, type_name)
        try:
            self.server = foxglove.start_server(name=name, host=host, port=port,
                                                context=self.context,
                                                capabilities=[foxglove.Capability.Time])
        except Exception as exc:  # the SDK raises its own error type for a taken port
            raise UsageError(f"cannot serve the live view on {host}:{port}: {exc}") from None
        self.host = host
        self.count = 0

    @property
    def port(self) -> int:
        return self.server.port

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def add_topic(self, topic: str, type_name: str) -> None:
        """A channel for ``topic`` (nothing when it has one)."""
        if topic in self.channels:
            return
        schema = self._fx.Schema(name=type_name, encoding="ros2msg",
                                 data=rosmsg.schema_text(type_name).encode())
        self.channels[topic] = self._fx.Channel(topic, schema=schema, message_encoding="cdr",
                                                context=self.context)

    def forward(self, topic: str, data: bytes, log_ns: int) -> None:
        """Send one serialized message (as published, CDR with its encapsulation header) to
        every client subscribed to ``topic``, stamped ``log_ns``."""
        self.channels[topic].log(bytes(data), log_time=log_ns)
        self.count += 1

    def time(self, ns: int) -> None:
        """The graph's current time, for the clients' time display."""
        self.server.broadcast_time(ns)

    def close(self) -> None:
        for ch in self.channels.values():
            ch.close()
        self.server.stop()
