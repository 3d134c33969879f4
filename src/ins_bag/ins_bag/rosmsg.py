"""rclpy message objects <-> bags (imports rclpy; the pure parts are reader.py/writer.py).

For ``ins replay`` and tests::

    from ins_bag.rosmsg import write_message, read_messages
    write_message(bag_writer, "/ins/odom", odom_msg, log_time_ns=t_ns)
    for topic, msg, log_time_ns in read_messages(BagReader("in.mcap"), ["/imu/data_raw"]):
        ...

Note (DESIGN.md §1): ``serialize_message`` can add trailing bytes for messages that end in an
empty 64-bit array; bytes recorded from raw subscriptions are exact.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable, Iterator
from typing import Any

from rclpy.serialization import deserialize_message, serialize_message

from ins_bag.errors import SchemaNotFoundError
from ins_bag.qos import OfferedQos
from ins_bag.reader import BagReader
from ins_bag.schema import normalize_type
from ins_bag.writer import BagWriter

__all__ = ["message_class", "read_messages", "type_name_of", "write_message"]


def type_name_of(msg_or_class: Any) -> str:
    """``pkg/msg/Type`` of an rclpy message (instance or class)."""
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    pkg = cls.__module__.split(".")[0]
    return f"{pkg}/msg/{cls.__name__}"


def message_class(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type`` (imports ``pkg.msg``)."""
    pkg, ns, name = normalize_type(type_name).split("/")
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise SchemaNotFoundError(
            f"message type {type_name} is not installed (cannot import {pkg}.{ns}.{name})"
        ) from None


def write_message(
    writer: BagWriter,
    topic: str,
    msg: Any,
    log_time_ns: int,
    publish_time_ns: int | None = None,
    qos: Iterable[OfferedQos] = (OfferedQos(),),
) -> None:
    """Serialise ``msg`` and write it (declaring the topic on first use)."""
    if not writer.has_channel(topic):
        writer.add_channel(topic, type_name_of(msg), list(qos))
    writer.write(topic, serialize_message(msg), log_time_ns, publish_time_ns)


def read_messages(
    reader: BagReader, topics: Iterable[str] | None = None
) -> Iterator[tuple[str, Any, int]]:
    """(topic, deserialised message, log_time_ns) for the selected topics."""
    classes: dict[str, Any] = {}
    for m in reader.messages(topics):
        cls = classes.get(m.msgtype)
        if cls is None:
            cls = classes[m.msgtype] = message_class(m.msgtype)
        yield m.topic, deserialize_message(m.data, cls), m.log_time_ns
