"""ROS 2 message definitions and CDR encoding without rclpy.

The .msg files come from the installed ROS 2 interface packages (the PyPI wheels or an apt
install put them in <prefix>/share/<pkg>/msg/). The schema text follows what rosbag2 writes:
the root definition verbatim, then each dependency depth-first once, each after a line of 80
'=' and 'MSG: pkg/Type'. Encoding uses a layout precomputed per type (``io.cdr``), byte-identical
to mcap_ros2's dynamic CDR serializer, which decodes and is the reference.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
import re
import sys
from pathlib import Path

from lar_sim.errors import LarSimError

_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
}


def _search_roots() -> list[Path]:
    roots = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    roots += [Path(sys.prefix), Path("/opt/ros/jazzy")]
    return roots


@functools.lru_cache(maxsize=None)
def msg_file(pkg: str, name: str) -> str:
    for root in _search_roots():
        p = root / "share" / pkg / "msg" / f"{name}.msg"
        if p.is_file():
            return p.read_text()
    raise LarSimError(
        f"ROS 2 message definition {pkg}/msg/{name} not found under "
        f"{', '.join(str(r / 'share') for r in _search_roots())}; install the ROS 2 wheels "
        f"(pip install -r requirements-ros.txt) or source a ROS 2 install")


def _dependencies(pkg: str, text: str) -> list[tuple[str, str]]:
    deps = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or "=" in tokens[1]:
            continue  # constants
        base = re.sub(r"\[.*\]$", "", tokens[0])
        base = re.sub(r"<=\d+$", "", base)
        if base in _PRIMITIVES or base.startswith(("string<", "wstring<")):
            continue
        if "/" in base:
            parts = base.split("/")
            deps.append((parts[0], parts[-1]))
        elif base == "Header":
            deps.append(("std_msgs", "Header"))
        else:
            deps.append((pkg, base))
    return deps


def _split(type_name: str) -> tuple[str, str]:
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] != "msg" or not parts[0] or not parts[2]:
        raise LarSimError(f"'{type_name}' is not a ROS 2 message type name (pkg/msg/Type)")
    return parts[0], parts[2]


@functools.lru_cache(maxsize=None)
def schema_text(type_name: str) -> str:
    """rosbag2-style ros2msg schema text for 'pkg/msg/Type'."""
    pkg, name = _split(type_name)
    root = msg_file(pkg, name)
    parts = [root.rstrip("\n") + "\n"]
    seen = set()

    def visit(p, n, text):
        for dp, dn in _dependencies(p, text):
            if (dp, dn) in seen:
                continue
            seen.add((dp, dn))
            dtext = msg_file(dp, dn)
            parts.append("\n" + "=" * 80 + f"\nMSG: {dp}/{dn}\n" + dtext.rstrip("\n") + "\n")
            visit(dp, dn, dtext)

    visit(pkg, name, root)
    return "".join(parts)


@functools.lru_cache(maxsize=None)
def reference_encoder(type_name: str):
    """mcap_ros2's dynamic CDR serializer of 'pkg/msg/Type' (walks the definition per message)."""
    from mcap_ros2._dynamic import serialize_dynamic

    return serialize_dynamic(type_name, schema_text(type_name))[type_name]


@functools.lru_cache(maxsize=None)
def encoder(type_name: str):
    """The CDR encoder of 'pkg/msg/Type': the precomputed layout of ``io.cdr`` (the same bytes
    as the reference, which it falls back to for what it does not handle)."""
    from lar_sim.io.cdr import FastEncoder

    return FastEncoder(type_name, schema_text(type_name), reference_encoder(type_name))


@functools.lru_cache(maxsize=None)
def decoder(type_name: str, definition: str = ""):
    """CDR decoder for 'pkg/msg/Type' from ``definition`` (the ros2msg text a log carries, which
    is what its bytes were written against) or, when that is empty, the installed .msg files.
    LarSimError when neither defines the type or the definition does not parse."""
    from mcap_ros2._dynamic import generate_dynamic

    text = definition if definition.strip() else schema_text(type_name)
    try:
        with contextlib.redirect_stderr(io.StringIO()):  # the parser also prints what it raises
            return generate_dynamic(type_name, text)[type_name]
    except Exception as exc:
        raise LarSimError(f"the definition of {type_name} does not parse ({exc})") from None


def encode(type_name: str, msg) -> bytes:
    return encoder(type_name)(msg)
