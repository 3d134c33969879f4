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

Pre-declared topics (``--type TOPIC=MSGTYPE``, repeatable): subscribed at start, before any
publisher exists, so a graph started after the recorder loses nothing at its start (the
navigation's initialisation window is the first seconds of ``imu/data_raw``). They are reliable
and volatile (the contract's publisher QoS), transient-local with ``--latched TOPIC``; a
pre-declared topic is recorded whatever the selection says. Its channel (with the publishers'
offered QoS) is written when the first message arrives. While nothing has arrived yet, a
subscription whose QoS does not fit the publishers that appeared (a best-effort publisher, or
only transient-local ones) is re-created to fit them.

Self-description (MCAP metadata records, written as soon as known, repeated in split files):

- ``--metadata NAME=FILE.yaml`` stores a YAML file as record ``NAME``: the flattened keys
  (``a.b.c`` -> value as YAML) plus the whole text under ``_yaml`` and the file name under
  ``_file``.
- ``node_parameters:<node>`` per node of the graph: at start and whenever a new node appears, the
  recorder asks it for its parameters through the standard ``rcl_interfaces``
  ``ListParameters``/``GetParameters`` services, asynchronously (the executor never blocks; a
  node that does not answer within ``--param-timeout`` s is asked again later, at most three
  times). Keys are the parameter names, values YAML (``300.0``, ``sim``, ``[0.0, 0.0]``), plus
  ``_node``. ``--no-node-parameters`` turns this off.
- ``board_calibration``: the text of the latched ``imu/board_calibration`` (std_msgs/String,
  published by ``daq_node``) when that topic is recorded, flattened like ``--metadata`` with the
  text under ``_yaml`` and the topic under ``_topic`` (``board_calibration:<topic>`` for a topic
  other than ``/imu/board_calibration``).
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
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ins_bag.errors import BagError, BagWriteError
from ins_bag.qos import INFINITE_NS, OfferedQos
from ins_bag.rosmsg import message_class
from ins_bag.schema import message_definition, normalize_type
from ins_bag.writer import COMPRESSIONS, BagWriter
from ins_common.errors import ConfigError, InsError

__all__ = ["RecordOptions", "RecorderNode", "add_arguments", "load_metadata_file",
           "metadata_from_yaml_text", "run"]

_DEFAULT_EXCLUDED = ("/rosout", "/parameter_events")
BOARD_CALIBRATION_TOPIC = "/imu/board_calibration"
_PARAM_ATTEMPTS = 3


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
    types: dict[str, str] = field(default_factory=dict)  # pre-declared topic -> pkg/msg/Type
    latched: list[str] = field(default_factory=list)
    node_parameters: bool = True
    param_timeout_s: float = 5.0

    def selects(self, topic: str) -> bool:
        """Whether ``topic`` (absolute name) is to be recorded."""
        if topic in self.types:
            return True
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


def metadata_from_yaml_text(text: str) -> dict[str, str]:
    """A YAML text as a metadata map: flattened keys plus the text under ``_yaml``.

    Text that is not YAML (or not a mapping) is kept under ``_yaml`` only."""
    out: dict[str, str] = {}
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        data = None
    if isinstance(data, dict):
        _flatten("", data, out)
    out["_yaml"] = text
    return out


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


@dataclass
class _ParamQuery:
    """The state of asking one node for its parameters."""

    node: str
    attempts: int = 0
    started: float = 0.0
    requested: bool = False
    done: bool = False
    list_client: Any = None
    get_client: Any = None


def _sub_qos(depth: int, reliable: bool, latched: bool) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class RecorderNode(Node):
    """Discovers and records topics into a :class:`BagWriter` (owned by the caller)."""

    def __init__(self, opts: RecordOptions, writer: BagWriter, **kwargs: Any) -> None:
        super().__init__("ins_recorder", **kwargs)
        self.opts = opts
        self.writer = writer
        self.error: InsError | None = None
        self.done = False
        self._subs: dict[str, Any] = {}
        self._sub_kind: dict[str, tuple[str, bool, bool]] = {}  # msgtype, reliable, latched
        self._received: dict[str, int] = {}
        self._skipped: set[str] = set()
        self._params: dict[str, _ParamQuery] = {}
        self._calibrations: dict[str, str] = {}
        self._t_start = time.monotonic()
        for topic, msgtype in opts.types.items():
            try:
                message_definition(msgtype)  # fail at start, not at the first message
                self._create_sub(topic, msgtype, reliable=True,
                                 latched=topic in opts.latched)
            except BagError as exc:
                raise ConfigError(f"--type {topic}={msgtype}: {exc}") from None
        self._discover()
        self.create_timer(opts.discovery_period_s, self._discover)
        self.create_timer(0.1, self._tick)

    @property
    def recorded_topics(self) -> list[str]:
        return sorted(self._subs)

    @property
    def parameter_nodes(self) -> list[str]:
        """Nodes whose parameters were stored."""
        return sorted(n for n, q in self._params.items() if q.done)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._skipped or not self.opts.selects(topic):
                continue
            if topic in self._subs:
                self._reconcile(topic, types)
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
        if self.opts.node_parameters:
            self._query_parameters()

    def _subscribe(self, topic: str, msgtype: str, pubs: Sequence[Any]) -> None:
        offered = [offered_from_profile(p.qos_profile) for p in pubs]
        reliable = all(q.reliability == "reliable" for q in offered)
        latched = all(q.durability == "transient_local" for q in offered)
        self.writer.add_channel(topic, msgtype, offered)
        self._create_sub(topic, msgtype, reliable, latched)

    def _create_sub(self, topic: str, msgtype: str, reliable: bool, latched: bool) -> None:
        cls = message_class(msgtype)
        qos = _sub_qos(self.opts.queue_depth, reliable, latched)
        old = self._subs.pop(topic, None)
        if old is not None:
            self.destroy_subscription(old)
        callback: Any = self._callback_for(topic)  # (bytes, MessageInfo): rclpy passes both
        self._subs[topic] = self.create_subscription(cls, topic, callback, qos, raw=True)
        self._sub_kind[topic] = (normalize_type(msgtype), reliable, latched)
        self._received.setdefault(topic, 0)
        what = ("reliable" if reliable else "best effort") + (", transient local" if latched
                                                              else "")
        self.get_logger().info(f"recording {topic} [{msgtype}] ({what})")

    def _reconcile(self, topic: str, types: Sequence[str]) -> None:
        """A pre-declared topic meets its publishers: check the type, fit the QoS."""
        msgtype, reliable, latched = self._sub_kind[topic]
        if any(normalize_type(t) != msgtype for t in types):
            if topic not in self._skipped:
                self.get_logger().warning(
                    f"{topic}: publishers of type {types}, recording {msgtype} only")
                self._skipped.add(topic)
            return
        if self._received.get(topic, 0) or self.writer.has_channel(topic):
            return
        pubs = self.get_publishers_info_by_topic(topic)
        if not pubs:
            return
        offered = [offered_from_profile(p.qos_profile) for p in pubs]
        want_reliable = all(q.reliability == "reliable" for q in offered)
        want_latched = all(q.durability == "transient_local" for q in offered)
        if (want_reliable, want_latched) != (reliable, latched):
            self._create_sub(topic, msgtype, want_reliable, want_latched)

    def _ensure_channel(self, topic: str) -> None:
        """Declare a pre-declared topic's channel with the offered QoS of its publishers."""
        offered = [offered_from_profile(p.qos_profile)
                   for p in self.get_publishers_info_by_topic(topic)]
        self.writer.add_channel(topic, self._sub_kind[topic][0], offered)

    def _callback_for(self, topic: str) -> Callable[[bytes, Any], None]:
        write = self.writer.write
        has_channel = self.writer.has_channel
        calibration = (topic == BOARD_CALIBRATION_TOPIC
                       or topic.endswith(BOARD_CALIBRATION_TOPIC))
        received = self._received

        def callback(data: bytes, info: Any) -> None:
            if self.done:
                return
            t = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
            try:
                if not has_channel(topic):
                    self._ensure_channel(topic)
                write(topic, data, t or time.time_ns())
                received[topic] += 1
                if calibration:
                    self._store_calibration(topic, data)
            except BagWriteError as exc:
                self.error = exc
                self.done = True

        return callback

    def _store_calibration(self, topic: str, data: bytes) -> None:
        from rclpy.serialization import deserialize_message
        from std_msgs.msg import String

        if self._sub_kind[topic][0] != "std_msgs/msg/String":
            return
        text = deserialize_message(data, String).data
        if self._calibrations.get(topic) == text:
            return
        self._calibrations[topic] = text
        name = ("board_calibration" if topic == BOARD_CALIBRATION_TOPIC
                else f"board_calibration:{topic}")
        self.writer.add_metadata(name, {**metadata_from_yaml_text(text), "_topic": topic})
        self.get_logger().info(f"stored {topic} as metadata {name!r}")

    # -- node parameters (asynchronous service calls; the executor never blocks) ------------

    def _query_parameters(self) -> None:
        now = time.monotonic()
        me = self.get_fully_qualified_name()
        for name, ns in self.get_node_names_and_namespaces():
            full = (ns.rstrip("/") + "/" + name) if ns != "/" else "/" + name
            if full == me:
                continue
            q = self._params.get(full)
            if q is None:
                q = self._params[full] = _ParamQuery(full)
            if q.done or q.attempts >= _PARAM_ATTEMPTS:
                continue
            if q.list_client is None:
                q.list_client = self.create_client(ListParameters, f"{full}/list_parameters")
                q.get_client = self.create_client(GetParameters, f"{full}/get_parameters")
                q.started, q.requested = now, False
            if now - q.started >= self.opts.param_timeout_s:
                # no services or no answer in time: count an attempt, start over next tick
                q.attempts += 1
                self._drop_clients(q)
                if q.attempts >= _PARAM_ATTEMPTS:
                    self.get_logger().info(f"{full}: no parameters (services do not answer)")
                continue
            if not q.requested and q.list_client.service_is_ready() and \
                    q.get_client.service_is_ready():
                q.requested = True
                future = q.list_client.call_async(ListParameters.Request())
                future.add_done_callback(lambda f, q=q: self._on_list(q, f))

    def _on_list(self, q: _ParamQuery, future: Any) -> None:
        if q.done or q.get_client is None:
            return
        result = future.result()
        if result is None:
            return
        names = sorted(result.result.names)
        req = GetParameters.Request(names=names)
        nxt = q.get_client.call_async(req)
        nxt.add_done_callback(lambda f, q=q, names=names: self._on_get(q, names, f))

    def _on_get(self, q: _ParamQuery, names: list[str], future: Any) -> None:
        if q.done:
            return
        result = future.result()
        if result is None or len(result.values) != len(names):
            return
        data: dict[str, str] = {"_node": q.node}
        for name, value in zip(names, result.values, strict=True):
            try:
                py = parameter_value_to_python(value)
            except Exception:  # a NOT_SET parameter
                py = None
            text = yaml.safe_dump(py, default_flow_style=True).strip()
            data[name] = text.removesuffix("...").strip()
        q.done = True
        self._drop_clients(q)
        try:
            self.writer.add_metadata(f"node_parameters:{q.node}", data)
        except BagWriteError as exc:
            self.error = exc
            self.done = True
            return
        self.get_logger().info(f"stored {len(names)} parameters of {q.node}")

    def _drop_clients(self, q: _ParamQuery) -> None:
        for c in (q.list_client, q.get_client):
            if c is not None:
                self.destroy_client(c)
        q.list_client = q.get_client = None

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
    parser.add_argument("--type", action="append", default=[], metavar="TOPIC=MSGTYPE",
                        dest="types",
                        help="subscribe TOPIC at start, before any publisher exists "
                             "(e.g. /imu/data_raw=sensor_msgs/msg/Imu; repeatable)")
    parser.add_argument("--latched", action="append", default=[], metavar="TOPIC",
                        help="a --type topic whose publishers are transient-local (repeatable)")
    parser.add_argument("--no-node-parameters", action="store_true",
                        help="do not store the parameters of the graph's nodes as metadata")
    parser.add_argument("--param-timeout", type=float, default=5.0, metavar="S",
                        help="wait this long for a node's parameter services (default 5)")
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
    if args.param_timeout <= 0:
        raise ConfigError(f"--param-timeout must be > 0, got {args.param_timeout}")
    types: dict[str, str] = {}
    for spec in args.types:
        topic, sep, msgtype = spec.partition("=")
        if not sep or not topic or not msgtype:
            raise ConfigError(f"--type expects TOPIC=MSGTYPE, got {spec!r}")
        try:
            types[absolute(topic.strip())] = normalize_type(msgtype.strip())
        except BagError as exc:
            raise ConfigError(f"--type {spec}: {exc}") from None
    latched = [absolute(t) for t in args.latched]
    unknown = sorted(set(latched) - set(types))
    if unknown:
        raise ConfigError(f"--latched {', '.join(unknown)}: also give --type TOPIC=MSGTYPE")
    return RecordOptions(
        output=args.output,
        topics=[absolute(t) for t in args.topics],
        all_topics=args.all or (not args.topics and args.regex is None),
        regex=args.regex, exclude=args.exclude,
        exclude_topics=[absolute(t) for t in args.exclude_topics],
        include_hidden=args.include_hidden, queue_depth=args.queue_depth,
        discovery_period_s=args.discovery_period, max_duration_s=args.max_duration,
        types=types, latched=latched, node_parameters=not args.no_node_parameters,
        param_timeout_s=args.param_timeout,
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
