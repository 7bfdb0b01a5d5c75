"""What a recording says about itself: its Imu sensors, their positions, the sample rate,
its length and (a twin bag's) damage — from the bags' summaries and ``bridge_modal`` metadata,
without reading the messages."""

from __future__ import annotations

import json
import os
from typing import Sequence

from bridge_modal.errors import BridgeModalError

IMU = "sensor_msgs/msg/Imu"


def sensor_name(topic: str) -> str | None:
    """The sensor of an Imu topic ``…/sensors/<name>/imu`` (None for another topic)."""
    parts = topic.strip("/").split("/")
    if len(parts) >= 3 and parts[-1] == "imu" and parts[-3] == "sensors":
        return parts[-2]
    return None


def recording_facts(paths: Sequence[str | os.PathLike]) -> dict:
    """What the first bag's summary and ``bridge_modal`` metadata say: ``sensors`` (Imu
    sensor names, sorted), ``positions_m`` (name → x, m, when recorded), ``sample_rate_hz``,
    ``duration_s`` (of all bags), ``damage`` (the twin's damage list) — each None when not
    known."""
    from mcap.reader import make_reader
    sensors: set[str] = set()
    start = end = None
    meta: dict[str, str] = {}
    for k, p in enumerate(paths):
        try:
            with open(p, "rb") as f:
                reader = make_reader(f)
                summary = reader.get_summary()
                if k == 0:
                    for rec in reader.iter_metadata():
                        if rec.name == "bridge_modal":
                            meta = dict(rec.metadata)
        except FileNotFoundError:
            raise BridgeModalError(f"bag: no such file {str(p)!r}") from None
        except Exception:  # noqa: BLE001 - no summary (a truncated bag): read it all below
            summary = None
        if summary is None:
            continue
        schemas = summary.schemas
        for ch in summary.channels.values():
            sc = schemas.get(ch.schema_id)
            name = sensor_name(ch.topic)
            if sc is not None and sc.name == IMU and name:
                sensors.add(name)
        st = summary.statistics
        if st is not None and st.message_count:
            start = st.message_start_time if start is None else min(start,
                                                                    st.message_start_time)
            end = st.message_end_time if end is None else max(end, st.message_end_time)

    def js(key):
        try:
            return json.loads(meta[key]) if key in meta else None
        except ValueError:
            return None
    rate = None
    try:
        rate = float(meta["sample_rate_hz"]) if "sample_rate_hz" in meta else None
    except ValueError:
        pass
    pos = js("sensors")
    return {"sensors": sorted(sensors) or None,
            "positions_m": pos if isinstance(pos, dict) else None,
            "sample_rate_hz": rate,
            "duration_s": None if start is None or end is None else (end - start) * 1e-9,
            "damage": js("damage") if isinstance(js("damage"), list) else None}
