"""Three independent readers of MCAP bags, for tests: rosbags (AnyReader), mcap_ros2, and
rclpy.serialization over the raw records of the mcap library. Each returns, per topic, the list
of decoded messages as plain Python values, so the three can be compared with each other and
with what was published."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def plain(msg: Any) -> Any:
    """A decoded message of any reader as nested dicts/lists/floats/ints/strs."""
    if isinstance(msg, bytes) and len(msg) == 1:               # rclpy's `byte`/`char`
        return msg[0]
    if isinstance(msg, (str, bytes, bool, int, float)) or msg is None:
        return msg
    if isinstance(msg, np.generic):
        return msg.item()
    if isinstance(msg, (list, tuple, np.ndarray)) or type(msg).__name__ == "array":
        return [plain(x) for x in msg]
    if isinstance(msg, dict):
        return {k: plain(v) for k, v in msg.items()}
    if hasattr(msg, "get_fields_and_field_types"):           # rclpy message
        return {k: plain(getattr(msg, k)) for k in msg.get_fields_and_field_types()}
    if hasattr(msg, "__dataclass_fields__"):                   # rosbags message
        return {k: plain(getattr(msg, k)) for k in msg.__dataclass_fields__
                if k != "__msgtype__" and not k.isupper()}     # constants are not fields
    if hasattr(msg, "__slots__"):                              # mcap_ros2 dynamic message
        return {k: plain(getattr(msg, k)) for k in msg.__slots__}
    raise TypeError(f"cannot make {type(msg)} plain")


def with_rosbags(path: Path) -> dict[str, list]:
    from rosbags.highlevel import AnyReader
    out: dict[str, list] = {}
    with AnyReader([Path(path)]) as reader:
        for conn, _t, raw in reader.messages():
            out.setdefault(conn.topic, []).append(plain(reader.deserialize(raw, conn.msgtype)))
    return out


def with_mcap_ros2(path: Path) -> dict[str, list]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, channel, _m, decoded in reader.iter_decoded_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append(plain(decoded))
    return out


def with_rclpy(path: Path) -> dict[str, list]:
    from mcap.reader import make_reader
    import importlib

    from rclpy.serialization import deserialize_message
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages(log_time_order=True):
            pkg, _, name = schema.name.split("/")
            cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
            out.setdefault(channel.topic, []).append(plain(deserialize_message(msg.data, cls)))
    return out


def all_readers(path: Path) -> dict[str, dict[str, list]]:
    """{reader name: {topic: [messages]}} from each reader."""
    return {"rosbags": with_rosbags(path), "mcap_ros2": with_mcap_ros2(path),
            "rclpy": with_rclpy(path)}
