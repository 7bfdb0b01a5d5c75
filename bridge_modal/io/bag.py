"""MCAP files the way rosbag2 (Jazzy) writes them, and reading them back without ROS.

A file has profile ``ros2``; each channel has a ``ros2msg`` schema (the concatenated definition
from ``msg_schemas/``), message encoding ``cdr``, and the metadata ``offered_qos_profiles`` (a
YAML list of QoS maps with string enums) and ``topic_type_hash`` (RIHS01). Messages are stored
at their exact CDR length; log time is the receive time in ns since the epoch. Files are chunked
(768 KiB, zstd) and end with a summary and statistics, so ``ros2 bag``, Foxglove, rosbags and
mcap_ros2 read them.

Serialization here is mcap_ros2's pure-Python CDR encoder driven by the committed schema text:
it writes the exact length (``rclpy.serialization.serialize_message`` may append padding after
an empty trailing sequence, which rosbags rejects) and it needs no ROS install.
"""

from __future__ import annotations

import heapq
import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Callable, Iterator

from mcap.exceptions import McapError
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.writer import CompressionType, Writer
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from bridge_modal.interface import (DIAGNOSTICS, IDENTIFIED, MEASURED, POSITIONS, PREDICTED,
                                    TEMPERATURE, VEHICLE_PARAMETERS)
from bridge_modal.errors import BridgeModalError
from bridge_modal.io.schemas import schema_text, type_hash

#: rosbag2's MCAP chunk size (bytes).
CHUNK_SIZE = 768 * 1024
LIBRARY = "bridge_modal"


@dataclass(frozen=True)
class QoS:
    """The QoS policies that decide whether a recorder and a publisher match.

    Attributes:
        reliability: "reliable" or "best_effort".
        durability: "volatile" or "transient_local".
        depth: history depth (keep last).
    """

    reliability: str = "reliable"
    durability: str = "volatile"
    depth: int = 10

    def to_yaml(self) -> str:
        """The ``offered_qos_profiles`` channel metadata: a YAML list with one profile."""
        zero = "\n    sec: 0\n    nsec: 0"
        return ("- history: keep_last\n"
                f"  depth: {self.depth}\n"
                f"  reliability: {self.reliability}\n"
                f"  durability: {self.durability}\n"
                f"  deadline:{zero}\n"
                f"  lifespan:{zero}\n"
                "  liveliness: automatic\n"
                f"  liveliness_lease_duration:{zero}\n"
                "  avoid_ros_namespace_conventions: false\n")

    @staticmethod
    def from_yaml(text: str) -> "QoS":
        """The first profile of an ``offered_qos_profiles`` string (defaults if absent)."""
        import yaml
        try:
            profiles = yaml.safe_load(text) if text else None
        except yaml.YAMLError:
            profiles = None
        if not profiles or not isinstance(profiles, list) or not isinstance(profiles[0], dict):
            return QoS()
        p = profiles[0]
        # Humble-era bags store the policies as rmw enum integers.
        rel, dur = p.get("reliability", "reliable"), p.get("durability", "volatile")
        reliability = {1: "reliable", 2: "best_effort"}.get(rel, rel) if isinstance(rel, int) \
            else rel
        durability = {1: "transient_local", 2: "volatile"}.get(dur, dur) if isinstance(dur, int) \
            else dur
        return QoS(str(reliability), str(durability), int(p.get("depth") or 10))


#: The project's topics, their types and the QoS their publishers offer.
PARAMETERS_QOS = QoS(durability="transient_local", depth=100)
TOPICS = {
    POSITIONS: ("sensor_msgs/msg/JointState", QoS()),
    VEHICLE_PARAMETERS: ("diagnostic_msgs/msg/DiagnosticArray", PARAMETERS_QOS),
    MEASURED: ("std_msgs/msg/Float64MultiArray", QoS()),
    PREDICTED: ("std_msgs/msg/Float64MultiArray", QoS()),
    IDENTIFIED: ("diagnostic_msgs/msg/DiagnosticArray", QoS()),
    # Best effort: a recorder hears sensor-data and reliable publishers alike.
    TEMPERATURE: ("sensor_msgs/msg/Temperature", QoS("best_effort")),
    DIAGNOSTICS: ("diagnostic_msgs/msg/DiagnosticArray", QoS()),
}


class BagWriter:
    """Writes a rosbag2-compatible MCAP file.

    Use :meth:`add_topic` once per topic, then :meth:`write` (a message object or dict, encoded
    here) or :meth:`write_cdr` (bytes already in CDR, e.g. from a raw subscription), and
    :meth:`close` (writes the summary). :meth:`flush` closes the open chunk and pushes it to the
    file, so a killed process loses only what came after the last flush.
    """

    def __init__(self, path: str | os.PathLike, *, metadata: dict[str, dict[str, str]] | None
                 = None, compression: CompressionType = CompressionType.ZSTD,
                 overwrite: bool = True, what: str = "record_path"):
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BridgeModalError(f"{what}: cannot write {str(path)!r}: "
                                   f"{exc.strerror}") from None
        try:
            # overwrite=False: an existing file (yesterday's recording) is never replaced.
            self._file: BinaryIO = open(path, "wb" if overwrite else "xb")
        except FileExistsError:
            raise BridgeModalError(f"{what}: {str(path)!r} exists; choose a new name (it is "
                                   "never overwritten)") from None
        except OSError as exc:
            raise BridgeModalError(f"{what}: cannot write {str(path)!r}: "
                                   f"{exc.strerror}") from None
        self.path = path
        self._writer = Writer(self._file, chunk_size=CHUNK_SIZE, compression=compression)
        self._writer.start(profile="ros2", library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._encoders: dict[str, Any] = {}
        self._sequence: dict[str, int] = {}
        self.message_count = 0
        for name, data in (metadata or {}).items():
            self._writer.add_metadata(name, data)
        self._closed = False

    def add_topic(self, topic: str, type_name: str, qos: QoS = QoS()) -> None:
        """Declare ``topic`` (fully qualified name) of ``type_name`` offered with ``qos``."""
        if topic in self._channels:
            return
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                type_name, "ros2msg", schema_text(type_name).encode())
        cid = self._writer.register_channel(
            topic, "cdr", self._schemas[type_name],
            metadata={"offered_qos_profiles": qos.to_yaml(),
                      "topic_type_hash": type_hash(type_name)})
        self._channels[topic] = (cid, type_name)
        self._sequence[topic] = 0

    def write_cdr(self, topic: str, data: bytes, log_time_ns: int,
                  publish_time_ns: int | None = None) -> None:
        """Append one serialized message of a declared topic; times in ns since the epoch."""
        cid, _ = self._channels[topic]
        seq = self._sequence[topic] = self._sequence[topic] + 1
        self._writer.add_message(cid, log_time=int(log_time_ns), data=bytes(data),
                                 publish_time=int(log_time_ns if publish_time_ns is None
                                                  else publish_time_ns), sequence=seq)
        self.message_count += 1

    def encode(self, type_name: str, message: Any) -> bytes:
        """CDR bytes (exact length) of a message object or nested dict of ``type_name``."""
        enc = self._encoders.get(type_name)
        if enc is None:
            enc = self._encoders[type_name] = serialize_dynamic(type_name,
                                                                schema_text(type_name))[type_name]
        return enc(message)

    def write(self, topic: str, message: Any, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Encode and append one message of a declared topic."""
        self.write_cdr(topic, self.encode(self._channels[topic][1], message), log_time_ns,
                       publish_time_ns)

    def flush(self) -> None:
        """Close the open chunk and push everything written so far to the file."""
        if not self._closed:
            self._writer.flush()

    def close(self) -> None:
        """Write the summary, statistics and footer and close the file."""
        if not self._closed:
            self._closed = True
            try:
                self._writer.finish()
            finally:
                self._file.close()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class BagMessage:
    """One message read from a bag.

    Attributes:
        topic: fully qualified topic name.
        type_name: ``pkg/msg/Type``.
        log_time_ns: receive (log) time, ns since the epoch.
        publish_time_ns: publish time, ns since the epoch.
        data: the CDR bytes.
        message: the decoded message (attribute access, like a ROS message).
        qos: the QoS the topic's publisher offered.
    """

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    message: Any
    qos: QoS


_STAMP = struct.Struct("<iI")
_DOUBLE = struct.Struct("<d")


def imu_sample(data: bytes) -> tuple[int, float] | None:
    """(header.stamp in ns since the epoch, linear_acceleration.z in m/s²) of a
    ``sensor_msgs/msg/Imu`` in little-endian CDR, read from the bytes (None if the bytes are
    not that: too short, or big-endian).

    CDR: a 4-byte encapsulation header (0x00 0x01: little endian), then header.stamp (int32
    sec, uint32 nanosec), …; the message ends with linear_acceleration (3 doubles) and its
    covariance (9 doubles), so z is 80 bytes from the end whatever the frame_id's length."""
    if len(data) < 92 or data[1] != 1:
        return None
    sec, nsec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec, _DOUBLE.unpack_from(data, len(data) - 80)[0]


_RECORD = struct.Struct("<BQ")          # opcode, length
_MESSAGE = struct.Struct("<HIQQ")       # channel id, sequence, log time, publish time
_OP_MESSAGE = 0x05


def _chunk_bytes(chunk: Chunk) -> bytes:
    """The records of ``chunk``, decompressed and CRC-checked (the CRC when it was written)."""
    if chunk.compression == "zstd":
        import zstandard
        data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame
        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = bytes(chunk.data)
    else:
        raise McapError(f"unsupported chunk compression {chunk.compression!r}")
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise McapError(f"chunk CRC mismatch (expected {chunk.uncompressed_crc}, got "
                        f"{zlib.crc32(data)})")
    return data


def _chunk_messages(data: bytes) -> list[tuple[int, int, int, bytes]]:
    """(log time, channel id, publish time, data) of each Message record in a chunk's
    records, in log-time order (stable: a chunk written in order is left as it is).

    mcap's own reader builds a record object per message through its generic stream (15–25 µs
    a message); this reads the two fixed headers with struct and slices the data (a few µs),
    which is most of what reading an hour of accelerometers costs."""
    out = []
    pos, n = 0, len(data)
    unpack_record, unpack_message = _RECORD.unpack_from, _MESSAGE.unpack_from
    while pos < n:
        op, length = unpack_record(data, pos)
        body = pos + 9
        pos = body + length
        if pos > n:
            raise McapError(f"record at byte {body - 9} of a chunk runs past its end")
        if op == _OP_MESSAGE:
            channel, _seq, log_time, publish_time = unpack_message(data, body)
            out.append((log_time, channel, publish_time, data[body + 22:pos]))
    if any(out[i][0] > out[i + 1][0] for i in range(len(out) - 1)):
        out.sort(key=lambda m: m[0])
    return out


def _indexed(f: BinaryIO, damaged: list[str] | None):
    """(schema, channel, log time, publish time, data) of every message of an indexed MCAP
    file, in log-time order (ties: file order), read chunk by chunk through its chunk index;
    None when the file has no chunk index to go by (the caller reads the stream instead).
    ``damaged`` None: a damaged chunk is an error; else it is skipped and described there."""
    try:
        summary = make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 - no usable summary: the caller reads the stream instead
        return None
    if summary is None or not summary.chunk_indexes:
        return None
    chunks = sorted(summary.chunk_indexes, key=lambda c: (c.message_start_time,
                                                          c.chunk_start_offset))

    def messages():
        # Chunks may overlap in time: a chunk is opened once the next message due is not
        # earlier than its start, and messages come out of one heap (as mcap's reader does).
        # Chunks that do not overlap — how rosbag2 and our writer lay them — skip the heap.
        pending: list = []
        k = 0
        while k < len(chunks) or pending:
            while k < len(chunks) and (not pending or chunks[k].message_start_time <=
                                       pending[0][0]):
                ci = chunks[k]
                k += 1
                try:
                    f.seek(ci.chunk_start_offset + 1 + 8)
                    msgs = _chunk_messages(_chunk_bytes(Chunk.read(ReadDataStream(f))))
                except Exception as exc:  # noqa: BLE001 - whatever the damage raises
                    if damaged is None:
                        raise
                    damaged.append(f"chunk at byte {ci.chunk_start_offset} (log time "
                                   f"{ci.message_start_time * 1e-9:.3f}–"
                                   f"{ci.message_end_time * 1e-9:.3f} s) skipped: "
                                   f"{type(exc).__name__}: {exc}")
                    continue
                alone = not pending and (k == len(chunks) or msgs and
                                         chunks[k].message_start_time > msgs[-1][0])
                if alone:
                    for log_time, ch, publish_time, data in msgs:
                        channel = summary.channels.get(ch)
                        if channel is not None:
                            yield (summary.schemas.get(channel.schema_id), channel, log_time,
                                   publish_time, data)
                    continue
                for i, m in enumerate(msgs):
                    if m[1] in summary.channels:
                        heapq.heappush(pending, (m[0], ci.chunk_start_offset, i, m))
            if pending:
                log_time, ch, publish_time, data = heapq.heappop(pending)[3]
                channel = summary.channels[ch]
                yield summary.schemas.get(channel.schema_id), channel, log_time, \
                    publish_time, data
    return messages()


def read_bag(path: str | os.PathLike, *,
             decode: bool | Callable[[str, str], bool] = True,
             damaged: list[str] | None = None) -> Iterator[BagMessage]:
    """Every message of an MCAP file in log-time order (raises BridgeModalError if the file is
    not a readable MCAP; use :func:`recover` on a truncated one).

    ``decode``: whether to decode messages (``message``; None when not), or a predicate of
    (topic, type name) saying which channels to decode — e.g. all but the Imu streams, whose
    raw bytes :func:`imu_sample` reads twenty times faster.

    ``damaged``: read what can be read. A chunk of an indexed file that is corrupted is
    skipped, and a line describing it is appended to this list; the messages of every other
    chunk come as usual. (Without it, the first damaged chunk is an error.)"""
    decoders: dict[int, Any] = {}
    qos: dict[int, QoS] = {}
    try:
        with open(path, "rb") as f:
            stream = _indexed(f, damaged)
            if stream is None:
                f.seek(0)
                stream = ((schema, channel, m.log_time, m.publish_time, m.data) for
                          schema, channel, m in make_reader(f).iter_messages(
                              log_time_order=True))
            for schema, channel, log_time, publish_time, data in stream:
                if schema is None or schema.encoding != "ros2msg":
                    continue
                if channel.id not in decoders:
                    wanted = decode(channel.topic, schema.name) if callable(decode) else decode
                    decoders[channel.id] = generate_dynamic(
                        schema.name, schema.data.decode())[schema.name] if wanted else None
                    qos[channel.id] = QoS.from_yaml(channel.metadata.get(
                        "offered_qos_profiles", ""))
                dec = decoders[channel.id]
                yield BagMessage(channel.topic, schema.name, log_time, publish_time, data,
                                 dec(data) if dec else None, qos[channel.id])
    except FileNotFoundError:
        raise BridgeModalError(f"bag: no such file {str(path)!r}") from None
    except BridgeModalError:
        raise
    except (McapError, EOFError, ValueError, KeyError, OverflowError, OSError) as exc:
        raise BridgeModalError(f"bag: {str(path)!r} is not a readable MCAP file ({exc}); "
                               "if it was cut short, try `bridge-modal recover`") from None
    except Exception as exc:  # noqa: BLE001 - a corrupted chunk raises the decompressor's
        # own error type (zstandard.ZstdError, lz4's): one line, naming the file, all the same
        raise BridgeModalError(f"bag: {str(path)!r} has a corrupted record "
                               f"({type(exc).__name__}: {exc})") from None


def recover(src: str | os.PathLike, dst: str | os.PathLike) -> int:
    """Copy every complete record of a (possibly truncated) MCAP file into a valid, indexed
    file; returns the number of messages kept. ``dst`` must not exist (the input, or any other
    file, is never written over); it is written under a temporary name and renamed when
    complete, and its folder is created if missing."""
    src, dst = Path(src), Path(dst)
    if not src.exists():
        raise BridgeModalError(f"recover: no such file {str(src)!r}")
    if dst.exists() or dst.is_symlink():
        same = dst.exists() and os.path.samefile(src, dst)
        raise BridgeModalError(f"recover: {str(dst)!r} " + (
            "is the input itself; write the recovered file under a new name" if same else
            "exists; choose a new name (it is never overwritten)"))
    try:
        dst.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BridgeModalError(f"recover: cannot create {str(dst.parent)!r}: "
                               f"{exc.strerror}") from None
    tmp = dst.with_name(f".{dst.name}.partial-{os.getpid()}")
    kept = 0
    try:
        with open(src, "rb") as f, open(tmp, "xb") as out:
            writer = Writer(out, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}
            started = False
            try:
                for record in StreamReader(f, validate_crcs=True).records:
                    if not started:
                        profile = getattr(record, "profile", "ros2")
                        writer.start(profile=profile, library=LIBRARY)
                        started = True
                    if isinstance(record, Schema):
                        schema_ids[record.id] = writer.register_schema(
                            record.name, record.encoding, record.data)
                    elif isinstance(record, Channel):
                        channel_ids[record.id] = writer.register_channel(
                            record.topic, record.message_encoding,
                            schema_ids.get(record.schema_id, 0), record.metadata)
                    elif isinstance(record, Message) and record.channel_id in channel_ids:
                        writer.add_message(channel_ids[record.channel_id], record.log_time,
                                           record.data, record.publish_time, record.sequence)
                        kept += 1
            except Exception:  # noqa: BLE001 - whatever the cut-off tail raises (short read,
                pass           # bad length, failed decompression or CRC): the rest is kept
            if not started:
                raise BridgeModalError(f"recover: {str(src)!r} has no MCAP header")
            writer.finish()
        os.link(tmp, dst)                   # fails rather than replace a file made meanwhile
    except OSError as exc:
        raise BridgeModalError(f"recover: cannot write {str(dst)!r}: {exc.strerror}") from None
    finally:
        tmp.unlink(missing_ok=True)
    return kept
