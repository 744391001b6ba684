"""rosbag2 bags in MCAP storage: what `ros2 bag record -s mcap -o PATH` writes, and reading them back.

A bag is a directory PATH holding `<name>_0.mcap` and `metadata.yaml` (rosbag2_bagfile_information, version 9, the
Jazzy layout). In the MCAP file (profile `ros2`): one schema per message type, named `pkg/msg/Type`, encoding
`ros2msg`, whose data is the message definition as rosbag2 stores it (the type's .msg text, then each type it
depends on after a line of 80 `=` and `MSG: pkg/Type`); one channel per topic, message encoding `cdr`, with the
publisher's QoS in `offered_qos_profiles`; messages in ROS 2 CDR: the bytes received (`recording_callback`
subscribes raw, as rosbag2 does), log time = receipt time [ns since the epoch]. (rclpy 7.1.6's serialize_message
appends 8 bytes of garbage to some messages, e.g. a JointState with empty position and velocity: readers that
check the length, rosbags among them, reject those; received bytes are exact.)

`BagWriter` is thread-safe (the callbacks of several executors write into one bag); `read_bag` yields the messages
back as rclpy messages, in log-time order.
"""
from __future__ import annotations

import importlib
import os
import re
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

SEPARATOR = "=" * 80
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
              "int64", "uint64", "string", "wstring"}
METADATA_VERSION = 9          # rosbag2 in Jazzy
_INFINITE = {"sec": 2147483647, "nsec": 4294967295}     # rmw's "infinite" duration, as rosbag2 writes it


class BagError(RuntimeError):
    """A bag that cannot be written or read; str() says why."""


# ------------------------------------------------------------------------------------------------ definitions
def _share_directories(package: str) -> list[Path]:
    """Where the package's interface files may be: the ament index (a Jazzy install, a colcon workspace), then the
    prefix of this interpreter (the PyPI wheels install them under <venv>/share)."""
    out = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            out.append(Path(get_package_share_directory(package)))
        except (PackageNotFoundError, OSError):         # OSError: AMENT_PREFIX_PATH unset
            pass
    except ImportError:
        pass
    out.append(Path(sys.prefix) / "share" / package)
    return out


def _msg_file(type_name: str) -> Path:
    package, _, name = split_type(type_name)
    for share in _share_directories(package):
        path = share / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    raise BagError(f"no message definition for {type_name}: {package}/msg/{name}.msg not found "
                   f"(looked in {', '.join(str(s) for s in _share_directories(package))})")


def split_type(type_name: str) -> tuple[str, str, str]:
    """('nav_msgs', 'msg', 'Odometry') of 'nav_msgs/msg/Odometry' or 'nav_msgs/Odometry'."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[1], parts[2]
    raise BagError(f"not a message type name: {type_name!r} (expected pkg/msg/Type)")


def _field_types(text: str, package: str) -> list[str]:
    """The non-primitive field types of a .msg text, as pkg/Type, in order of appearance (constants skipped)."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split()
        if len(words) < 2 or "=" in words[1] or (len(words) > 2 and words[2].startswith("=")):
            continue                    # a constant (TYPE NAME=VALUE) has no type of its own to define
        base = re.sub(r"\[.*\]$", "", words[0])
        base = re.sub(r"<=\d+$", "", base)
        if base in PRIMITIVES:
            continue
        if base == "Header":
            out.append("std_msgs/Header")
        elif "/" in base:
            pkg, _, name = split_type(base)
            out.append(f"{pkg}/{name}")
        else:
            out.append(f"{package}/{base}")
    return out


def message_definition(type_name: str) -> str:
    """The definition rosbag2 stores for a type: its .msg text, then every type it depends on (depth first, each
    once) after `SEPARATOR` and `MSG: pkg/Type`."""
    package, _, name = split_type(type_name)
    top = _msg_file(type_name).read_text()
    parts = [top.rstrip("\n")]
    seen = {f"{package}/{name}"}
    pending = list(reversed(_field_types(top, package)))
    while pending:
        dependency = pending.pop()
        if dependency in seen:
            continue
        seen.add(dependency)
        text = _msg_file(dependency).read_text()
        parts.append(f"{SEPARATOR}\nMSG: {dependency}\n{text.rstrip(chr(10))}")
        pending.extend(reversed(_field_types(text, dependency.split("/")[0])))
    return "\n".join(parts) + "\n"


def type_name_of(msg_class) -> str:
    """'nav_msgs/msg/Odometry' of an rclpy message class."""
    module = msg_class.__module__.split(".")
    return f"{module[0]}/msg/{msg_class.__name__}"


def message_class(type_name: str):
    package, kind, name = split_type(type_name)
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError) as exc:
        raise BagError(f"message type {type_name} is not importable here: {exc}") from None


# ------------------------------------------------------------------------------------------------ QoS
def qos_profile_dict(qos) -> dict:
    """An rclpy QoSProfile as rosbag2 stores one in offered_qos_profiles (version 9: a list of such dicts)."""
    def enum(value) -> str:
        return value.name.lower()
    return {"history": enum(qos.history), "depth": int(qos.depth), "reliability": enum(qos.reliability),
            "durability": enum(qos.durability), "deadline": dict(_INFINITE), "lifespan": dict(_INFINITE),
            "liveliness": "automatic", "liveliness_lease_duration": dict(_INFINITE),
            "avoid_ros_namespace_conventions": False}


# ------------------------------------------------------------------------------------------------ writer
@dataclass
class _Topic:
    name: str
    type_name: str
    channel: int
    qos: dict
    count: int = 0


@dataclass
class BagWriter:
    """A rosbag2 MCAP bag being written to `path` (a directory that must not exist yet, as with `ros2 bag record`).

    `add_topic(name, msg_class, qos)` before the first message of a topic; `write(name, msg)` from any thread;
    `close()` finishes the MCAP file and writes metadata.yaml (also on `with` exit)."""

    path: Path
    topics: dict = field(default_factory=dict)
    custom_data: dict = field(default_factory=dict)     # metadata.yaml's custom_data (strings), set before close

    def __post_init__(self):
        from mcap.writer import CompressionType, Writer
        self.path = Path(self.path)
        if self.path.exists():
            raise BagError(f"{self.path} exists: a bag is written to a new directory")
        self.path.mkdir(parents=True)
        self.file_name = f"{self.path.name}_0.mcap"
        self._stream = open(self.path / self.file_name, "wb")
        self._writer = Writer(self._stream, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="aerial_cap_planner (mcap python)")
        self._schemas: dict[str, int] = {}
        self._lock = threading.Lock()
        self._first_ns: int | None = None
        self._last_ns = 0
        self._closed = False

    def add_topic(self, name: str, msg_class, qos=None) -> None:
        """Register a topic of an rclpy message class (its schema once per type), with the QoS it is offered."""
        import yaml
        type_name = type_name_of(msg_class)
        name = name if name.startswith("/") else f"/{name}"
        with self._lock:
            if name in self.topics:
                if self.topics[name].type_name != type_name:
                    raise BagError(f"topic {name} recorded as {self.topics[name].type_name}, not {type_name}")
                return
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(
                    name=type_name, encoding="ros2msg", data=message_definition(type_name).encode())
            profile = qos_profile_dict(qos) if qos is not None else {}
            metadata = {"offered_qos_profiles": yaml.safe_dump([profile], sort_keys=False) if profile else ""}
            channel = self._writer.register_channel(topic=name, message_encoding="cdr",
                                                    schema_id=self._schemas[type_name], metadata=metadata)
            self.topics[name] = _Topic(name, type_name, channel, profile)

    def write(self, name: str, msg, log_time_ns: int | None = None) -> None:
        """One message (received CDR bytes, or an rclpy message to serialize) on a registered topic; log time now
        unless given [ns since the epoch]."""
        name = name if name.startswith("/") else f"/{name}"
        if isinstance(msg, (bytes, bytearray, memoryview)):
            data = bytes(msg)
        else:
            from rclpy.serialization import serialize_message
            data = serialize_message(msg)
        stamp = time.time_ns() if log_time_ns is None else int(log_time_ns)
        with self._lock:
            if self._closed:
                return                  # a callback racing the close: the bag is complete without it
            topic = self.topics.get(name)
            if topic is None:
                raise BagError(f"topic {name} was not added to the bag")
            self._writer.add_message(channel_id=topic.channel, log_time=stamp, publish_time=stamp, data=data,
                                     sequence=topic.count)
            topic.count += 1
            self._first_ns = stamp if self._first_ns is None else min(self._first_ns, stamp)
            self._last_ns = max(self._last_ns, stamp)

    def counts(self) -> dict:
        with self._lock:
            return {t.name: t.count for t in self.topics.values()}

    def close(self) -> Path:
        """Finish the MCAP file and write metadata.yaml; returns the bag's directory."""
        import yaml
        with self._lock:
            if self._closed:
                return self.path
            self._closed = True
            if self.custom_data:
                self._writer.add_metadata("aerial_cap_planner", {str(k): str(v) for k, v in self.custom_data.items()})
            self._writer.finish()
            self._stream.close()
            start = self._first_ns or 0
            duration = self._last_ns - start if self._first_ns is not None else 0
            total = sum(t.count for t in self.topics.values())
            info = {
                "version": METADATA_VERSION,
                "storage_identifier": "mcap",
                "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": start},
                "message_count": total,
                "topics_with_message_count": [
                    {"topic_metadata": {"name": t.name, "type": t.type_name, "serialization_format": "cdr",
                                        "offered_qos_profiles": [t.qos] if t.qos else [],
                                        "type_description_hash": ""},
                     "message_count": t.count} for t in self.topics.values()],
                "compression_format": "",
                "compression_mode": "",
                "relative_file_paths": [self.file_name],
                "files": [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": start},
                           "duration": {"nanoseconds": duration}, "message_count": total}],
                "custom_data": {str(k): str(v) for k, v in self.custom_data.items()},
                "ros_distro": os.environ.get("ROS_DISTRO", "jazzy"),
            }
            (self.path / "metadata.yaml").write_text(
                yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
        return self.path

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def recording_callback(bag: BagWriter | None, topic: str, msg_type, callback):
    """(callback, raw) for create_subscription(msg_type, topic, callback, qos, raw=raw): without a bag the callback
    itself; with one, a raw subscription whose bytes go to the bag as received and, deserialized, to `callback`
    (None: recorded only)."""
    if bag is None:
        return callback, False
    from rclpy.serialization import deserialize_message

    def received(data: bytes) -> None:
        bag.write(topic, data)
        if callback is not None:
            callback(deserialize_message(data, msg_type))
    return received, True


# ------------------------------------------------------------------------------------------------ reader
@dataclass(frozen=True)
class BagMessage:
    """One message of a bag: topic (with its leading slash), type name, log time [ns], the rclpy message, and its
    sequence number on the topic (the order it was written in)."""

    topic: str
    type_name: str
    log_time_ns: int
    message: object
    sequence: int


def bag_file(path: Path) -> Path:
    """The MCAP file of a bag directory (metadata.yaml's first file), or the path itself when it is an .mcap."""
    import yaml
    path = Path(path)
    if path.is_file():
        return path
    metadata = path / "metadata.yaml"
    if not metadata.is_file():
        raise BagError(f"{path}: not a rosbag2 bag (no metadata.yaml) nor an .mcap file")
    info = yaml.safe_load(metadata.read_text())["rosbag2_bagfile_information"]
    if info.get("storage_identifier") != "mcap":
        raise BagError(f"{path}: storage {info.get('storage_identifier')!r}, only mcap is read")
    return path / info["relative_file_paths"][0]


def bag_custom_data(path: Path) -> dict:
    """metadata.yaml's custom_data of a bag directory ({} for a bare .mcap file)."""
    import yaml
    path = Path(path)
    if path.is_file():
        return {}
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return dict(info.get("custom_data") or {})


def read_bag(path: Path, topics: set | None = None):
    """The bag's messages (deserialized by rclpy, the bytes' own serializer) in log-time order, optionally only
    those of `topics` (names with or without the leading slash)."""
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    wanted = None if topics is None else {t if t.startswith("/") else f"/{t}" for t in topics}
    classes = {}
    with open(bag_file(path), "rb") as stream:
        reader = make_reader(stream)
        for schema, channel, message in reader.iter_messages(topics=sorted(wanted) if wanted else None,
                                                             log_time_order=True):
            if channel.message_encoding != "cdr":
                raise BagError(f"{channel.topic}: message encoding {channel.message_encoding!r}, not cdr")
            if schema.name not in classes:
                classes[schema.name] = message_class(schema.name)
            yield BagMessage(channel.topic, schema.name, message.log_time,
                             deserialize_message(message.data, classes[schema.name]), message.sequence)
