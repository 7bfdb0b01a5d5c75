"""Message definitions for the types the project records and replays, in rosbag2's form.

rosbag2 stores each channel's schema as ``ros2msg`` text: the root type's ``.msg`` file as
installed (comments and constants kept), then every type it depends on, once each, depth-first
pre-order with each type's own dependencies visited in sorted order, each one introduced by a
line of 80 ``=`` and ``MSG: pkg/Type``. It also stores the type's RIHS01 hash as the channel's
``topic_type_hash``.

``msg_schemas/`` holds that text and the hashes for every type we use, produced from the
installed ``.msg`` and ``.json`` files by ``python -m bridge_modal.io.schemas`` (a test checks
that the committed files equal what this produces). With them, bags can be written and read
where ROS is not installed.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

from bridge_modal.errors import BridgeModalError

#: Every message type the project records or replays.
TYPES = (
    "diagnostic_msgs/msg/DiagnosticArray",
    "rosgraph_msgs/msg/Clock",
    "sensor_msgs/msg/Imu",
    "sensor_msgs/msg/JointState",
    "sensor_msgs/msg/Temperature",
    "std_msgs/msg/Float64MultiArray",
)

_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
               "int32", "uint32", "int64", "uint64", "string", "wstring"}
_DELIMITER = "=" * 80
_HASHES_FILE = "type_hashes.json"


def _share_dirs() -> list[Path]:
    """Where installed ROS packages keep ``share/<pkg>``: the ament prefixes, then this
    interpreter's prefix (the PyPI wheels install there and set no AMENT_PREFIX_PATH)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [Path(p) / "share" for p in prefixes] + [Path(sys.prefix) / "share"]


def _installed_file(type_name: str, suffix: str) -> Path:
    pkg, _, name = type_name.split("/")
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise BridgeModalError(f"message type {type_name!r}: no installed {name}{suffix} found "
                           f"under {', '.join(str(s) for s in _share_dirs())}")


def _dependencies(pkg: str, text: str) -> list[str]:
    """Complex field types of one ``.msg`` text, as ``pkg/msg/Type``, sorted, without repeats."""
    deps = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        base = re.sub(r"(\[.*\]|<=\d+)$", "", line.split()[0])
        base = re.sub(r"<=\d+$", "", base)
        if base in _PRIMITIVES:
            continue
        if "/" not in base:
            base = f"{pkg}/{base}"
        dep_pkg, dep_name = base.split("/")[0], base.split("/")[-1]
        deps.add(f"{dep_pkg}/msg/{dep_name}")
    return sorted(deps)


def concatenated_definition(type_name: str) -> str:
    """The rosbag2 ``ros2msg`` schema text of ``type_name`` from the installed ``.msg`` files."""
    seen: set[str] = set()

    def expand(name: str) -> str:
        text = _installed_file(name, ".msg").read_text()
        out = text
        for dep in _dependencies(name.split("/")[0], text):
            if dep not in seen:
                seen.add(dep)
                short = dep.replace("/msg/", "/")
                out += f"\n{_DELIMITER}\nMSG: {short}\n" + expand(dep)
        return out

    return expand(type_name)


def installed_type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` from the installed ``.json`` description."""
    data = json.loads(_installed_file(type_name, ".json").read_text())
    for entry in data["type_hashes"]:
        if entry["type_name"] == type_name:
            return entry["hash_string"]
    raise BridgeModalError(f"message type {type_name!r}: no hash in its installed description")


def generate(out_dir: Path) -> list[Path]:
    """Write the schema text and hashes of :data:`TYPES` under ``out_dir``; returns the files."""
    written = []
    hashes = {}
    for t in TYPES:
        path = out_dir / f"{t}.msg"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(concatenated_definition(t))
        written.append(path)
        hashes[t] = installed_type_hash(t)
    index = out_dir / _HASHES_FILE
    index.write_text(json.dumps(hashes, indent=2, sort_keys=True) + "\n")
    written.append(index)
    return written


def schema_dir() -> Path:
    """The committed ``msg_schemas/`` directory (source tree, or ``share/bridge_modal`` of an
    install)."""
    candidates = [Path(__file__).resolve().parents[2] / "msg_schemas",
                  Path(sys.prefix) / "share" / "bridge_modal" / "msg_schemas"]
    candidates += [s / "bridge_modal" / "msg_schemas" for s in _share_dirs()]
    for c in candidates:
        if (c / _HASHES_FILE).is_file():
            return c
    raise BridgeModalError("msg_schemas: not found next to the package nor in share/bridge_modal")


@lru_cache(maxsize=None)
def schema_text(type_name: str) -> str:
    """The committed ``ros2msg`` schema text of ``type_name`` (one of :data:`TYPES`)."""
    if type_name not in TYPES:
        raise BridgeModalError(f"message type: {type_name!r} is not one the project records")
    return (schema_dir() / f"{type_name}.msg").read_text()


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The committed RIHS01 hash of ``type_name`` (one of :data:`TYPES`)."""
    if type_name not in TYPES:
        raise BridgeModalError(f"message type: {type_name!r} is not one the project records")
    return json.loads((schema_dir() / _HASHES_FILE).read_text())[type_name]


def main(argv: list[str] | None = None) -> int:
    """``python -m bridge_modal.io.schemas [--out DIR]``: regenerate ``msg_schemas/``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).resolve().parents[2] / "msg_schemas")
    args = parser.parse_args(argv)
    for path in generate(args.out):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
