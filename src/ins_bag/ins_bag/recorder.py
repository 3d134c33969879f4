"""``ins record -o BAG.mcap [topics…]``: record topics to a rosbag2-compatible MCAP bag (rclpy).

The recorder subscribes with *raw* subscriptions (the CDR bytes as received, never re-serialised)
and hands them to :class:`ins_bag.writer.BagWriter`, which flushes at least every
``--flush-period`` seconds: a recorder killed with SIGKILL loses at most about that much, and
``ins recover`` turns the file into a clean one. SIGINT and SIGTERM close the file properly.

Topic selection (like ``ros2 bag record``): explicit topic names, ``--all`` (the default when no
topic and no ``--regex`` is given), ``--regex`` (Python ``re.search`` on the absolute name),
``--exclude`` (regex) and ``--exclude-topics``. Hidden topics and ``/rosout``,
``/parameter_events`` are left out of ``--all``/``--regex`` unless named explicitly or
``--include-hidden`` is given. The graph is polled every ``--discovery-period`` s, so topics that
appear later are picked up.

QoS: per topic the subscription is reliable if every publisher offers reliable (else best effort)
and transient-local if every publisher offers it, KEEP_LAST with ``--queue-depth`` (default
10000: 5 s of a 2 kHz IMU); the publishers' offered profiles are stored in the channel metadata.
``log_time`` is the middleware's receive time, ``publish_time`` the header stamp (by the writer).

``--metadata NAME=FILE.yaml`` stores a YAML file (board calibration, node parameters) as an MCAP
metadata record ``NAME``: the flattened keys (``a.b.c`` -> value as YAML) plus the whole text
under ``_yaml`` and the file name under ``_file``.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ins_bag.errors import BagError, BagWriteError
from ins_bag.qos import INFINITE_NS, OfferedQos
from ins_bag.rosmsg import message_class
from ins_bag.writer import COMPRESSIONS, BagWriter
from ins_common.errors import ConfigError, InsError

__all__ = ["RecordOptions", "RecorderNode", "add_arguments", "load_metadata_file", "run"]

_DEFAULT_EXCLUDED = ("/rosout", "/parameter_events")


@dataclass
class RecordOptions:
    output: str
    topics: list[str] = field(default_factory=list)
    all_topics: bool = False
    regex: str | None = None
    exclude: str | None = None
    exclude_topics: list[str] = field(default_factory=list)
    include_hidden: bool = False
    queue_depth: int = 10000
    discovery_period_s: float = 0.5
    max_duration_s: float = 0.0

    def selects(self, topic: str) -> bool:
        """Whether ``topic`` (absolute name) is to be recorded."""
        if topic in self.exclude_topics or (self.exclude and re.search(self.exclude, topic)):
            return False
        if topic in self.topics:
            return True
        hidden = any(part.startswith("_") for part in topic.split("/"))
        if not self.include_hidden and (hidden or topic in _DEFAULT_EXCLUDED):
            return False
        if self.regex is not None:
            return re.search(self.regex, topic) is not None
        return self.all_topics


def _duration_ns(d: Any) -> int:
    ns = int(getattr(d, "nanoseconds", 0))
    return INFINITE_NS if ns >= INFINITE_NS or ns < 0 else ns


def offered_from_profile(p: QoSProfile) -> OfferedQos:
    """An rclpy QoSProfile (a discovered publisher's) as stored in the bag."""
    def name(policy: Any) -> str:
        return str(policy.name).lower()

    return OfferedQos(
        history=name(p.history), depth=int(p.depth), reliability=name(p.reliability),
        durability=name(p.durability), deadline_ns=_duration_ns(p.deadline),
        lifespan_ns=_duration_ns(p.lifespan), liveliness=name(p.liveliness),
        liveliness_lease_duration_ns=_duration_ns(p.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(p.avoid_ros_namespace_conventions),
    )


def _flatten(prefix: str, value: Any, out: dict[str, str]) -> None:
    if isinstance(value, dict) and value:
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        text = yaml.safe_dump(value, default_flow_style=True).strip()
        out[prefix or "value"] = text.removesuffix("...").strip()


def load_metadata_file(spec: str) -> tuple[str, dict[str, str]]:
    """``NAME=FILE.yaml`` -> (NAME, metadata map); a bad spec or file is a ConfigError."""
    name, sep, file = spec.partition("=")
    if not sep or not name or not file:
        raise ConfigError(f"--metadata expects NAME=FILE.yaml, got {spec!r}")
    path = Path(file)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"--metadata {name}: cannot read {path}: {exc.strerror or exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"--metadata {name}: malformed YAML in {path}: "
                          f"{str(exc).splitlines()[0]}") from None
    out: dict[str, str] = {}
    _flatten("", data, out)
    out["_yaml"] = text
    out["_file"] = path.name
    return name, out


class RecorderNode(Node):
    """Discovers and records topics into a :class:`BagWriter` (owned by the caller)."""

    def __init__(self, opts: RecordOptions, writer: BagWriter, **kwargs: Any) -> None:
        super().__init__("ins_recorder", **kwargs)
        self.opts = opts
        self.writer = writer
        self.error: InsError | None = None
        self.done = False
        self._subs: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._t_start = time.monotonic()
        self._discover()
        self.create_timer(opts.discovery_period_s, self._discover)
        self.create_timer(0.1, self._tick)

    @property
    def recorded_topics(self) -> list[str]:
        return sorted(self._subs)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or not self.opts.selects(topic):
                continue
            if len(types) != 1:
                self.get_logger().warning(f"{topic} has several types {types}: not recorded")
                self._skipped.add(topic)
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            try:
                self._subscribe(topic, types[0], pubs)
            except BagError as exc:
                self.get_logger().warning(f"{topic}: not recorded: {exc}")
                self._skipped.add(topic)

    def _subscribe(self, topic: str, msgtype: str, pubs: Sequence[Any]) -> None:
        cls = message_class(msgtype)
        offered = [offered_from_profile(p.qos_profile) for p in pubs]
        reliable = all(q.reliability == "reliable" for q in offered)
        latched = all(q.durability == "transient_local" for q in offered)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self.opts.queue_depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        self.writer.add_channel(topic, msgtype, offered)
        callback: Any = self._callback_for(topic)  # (bytes, MessageInfo): rclpy passes both
        self._subs[topic] = self.create_subscription(cls, topic, callback, qos, raw=True)
        self.get_logger().info(f"recording {topic} [{msgtype}]")

    def _callback_for(self, topic: str) -> Callable[[bytes, Any], None]:
        write = self.writer.write

        def callback(data: bytes, info: Any) -> None:
            if self.done:
                return
            t = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
            try:
                write(topic, data, t or time.time_ns())
            except BagWriteError as exc:
                self.error = exc
                self.done = True

        return callback

    def _tick(self) -> None:
        try:
            self.writer.maybe_flush()
        except BagWriteError as exc:
            self.error = exc
            self.done = True
        limit = self.opts.max_duration_s
        if limit and time.monotonic() - self._t_start >= limit:
            self.done = True


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("topics", nargs="*", help="topics to record (absolute or relative to /)")
    parser.add_argument("-o", "--output", required=True, help="output file BAG.mcap")
    parser.add_argument("-a", "--all", action="store_true",
                        help="record all topics (default when no topic and no --regex is given)")
    parser.add_argument("-e", "--regex", help="record topics matching this regular expression")
    parser.add_argument("-x", "--exclude", help="do not record topics matching this regex")
    parser.add_argument("--exclude-topics", nargs="+", default=[], metavar="TOPIC",
                        help="do not record these topics")
    parser.add_argument("--include-hidden", action="store_true",
                        help="also record hidden topics, /rosout and /parameter_events")
    parser.add_argument("--compression", choices=sorted(COMPRESSIONS), default="zstd",
                        help="chunk compression (default: zstd)")
    parser.add_argument("--chunk-size", type=int, default=256 * 1024, metavar="BYTES",
                        help="chunk size before compression (default: 262144)")
    parser.add_argument("--flush-period", type=float, default=0.5, metavar="S",
                        help="flush at least this often; bounds the loss on a crash (default 0.5)")
    parser.add_argument("--no-fsync", action="store_true",
                        help="do not fsync at each flush (survives a crash, not a power loss)")
    parser.add_argument("--split-size", type=float, default=0.0, metavar="MB",
                        help="start a new file BAG_<n>.mcap after this many MB")
    parser.add_argument("--split-duration", type=float, default=0.0, metavar="S",
                        help="start a new file BAG_<n>.mcap after this many seconds")
    parser.add_argument("--queue-depth", type=int, default=10000,
                        help="subscription KEEP_LAST depth (default 10000)")
    parser.add_argument("--discovery-period", type=float, default=0.5, metavar="S",
                        help="how often to look for new topics (default 0.5)")
    parser.add_argument("--max-duration", type=float, default=0.0, metavar="S",
                        help="stop after this many seconds (default: until SIGINT/SIGTERM)")
    parser.add_argument("--metadata", action="append", default=[], metavar="NAME=FILE.yaml",
                        help="store a YAML file as MCAP metadata NAME (repeatable)")
    parser.add_argument("--overwrite", action="store_true", help="replace BAG.mcap if it exists")


def _options(args: argparse.Namespace) -> RecordOptions:
    def absolute(t: str) -> str:
        return t if t.startswith("/") else "/" + t

    for name, value in (("--regex", args.regex), ("--exclude", args.exclude)):
        if value is not None:
            try:
                re.compile(value)
            except re.error as exc:
                raise ConfigError(
                    f"{name} {value!r} is not a valid regular expression: {exc}") from None
    if args.queue_depth < 1:
        raise ConfigError(f"--queue-depth must be >= 1, got {args.queue_depth}")
    if args.discovery_period <= 0:
        raise ConfigError(f"--discovery-period must be > 0, got {args.discovery_period}")
    return RecordOptions(
        output=args.output,
        topics=[absolute(t) for t in args.topics],
        all_topics=args.all or (not args.topics and args.regex is None),
        regex=args.regex, exclude=args.exclude,
        exclude_topics=[absolute(t) for t in args.exclude_topics],
        include_hidden=args.include_hidden, queue_depth=args.queue_depth,
        discovery_period_s=args.discovery_period, max_duration_s=args.max_duration,
    )


def run(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.context import Context

    opts = _options(args)
    metadata = [load_metadata_file(s) for s in args.metadata]  # fail before creating the file
    if args.flush_period <= 0:
        raise ConfigError(f"--flush-period must be > 0, got {args.flush_period}")
    writer = BagWriter(
        opts.output, args.compression, chunk_size=args.chunk_size,
        flush_period_s=args.flush_period, fsync=not args.no_fsync,
        split_size_bytes=int(args.split_size * 1e6), split_duration_s=args.split_duration,
        overwrite=args.overwrite,
    )
    context = Context()
    node: RecorderNode | None = None
    try:
        for name, data in metadata:
            writer.add_metadata(name, data)
        rclpy.init(args=["ins_record"], context=context)
        node = RecorderNode(opts, writer, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        print(f"ins record: recording to {writer.path}", file=sys.stderr, flush=True)
        try:
            while not node.done and context.ok():
                executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            executor.shutdown(timeout_sec=1.0)
    finally:
        error = node.error if node is not None else None
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
        try:
            writer.close()
        except BagWriteError as exc:
            error = error or exc
    if error is not None:
        raise error
    counts = writer.topic_counts()
    print(f"ins record: wrote {', '.join(str(p) for p in writer.paths)}: "
          f"{writer.message_count} messages on {len(counts)} topics", file=sys.stderr)
    return 0
