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
import contextlib
import re
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ins_bag.errors import BagError, BagWriteError
from ins_bag.gaps import StampGaps, header_stamps_ns
from ins_bag.qos import INFINITE_NS, OfferedQos
from ins_bag.rosmsg import message_class
from ins_bag.schema import has_header, message_definition, normalize_type
from ins_bag.writer import COMPRESSIONS, BagWriter
from ins_common.errors import ConfigError, InsError
from ins_common.ros.take import take_waiting_with_info

__all__ = ["RecordOptions", "RecorderNode", "add_arguments", "load_metadata_file",
           "metadata_from_yaml_text", "record_options", "run"]

_DEFAULT_EXCLUDED = ("/rosout", "/parameter_events")
BOARD_CALIBRATION_TOPIC = "/imu/board_calibration"
_PARAM_ATTEMPTS = 3
#: How long a node's parameter services must have been ready before the recorder asks, s.
_PARAM_SETTLE_S = 1.0
#: Messages taken from one subscription per wake-up before the others get their turn.
_DRAIN_MAX = 5000
#: Pending messages that are written at once (else every 0.1 s tick).
_BATCH = 2000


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
    diagnostics_period_s: float = 1.0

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
    ready_since: float | None = None  # when both services were first seen ready


def _sub_qos(depth: int, reliable: bool, latched: bool) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


@dataclass
class _TopicStats:
    """What arrived on one topic, and what did not."""

    received: int = 0
    lost: int = 0  # DDS message-lost events (total_count_change summed)
    gaps: int = 0  # messages missing between publication sequence numbers (one publisher)
    last_seq: int | None = None
    single_publisher: bool = False
    stamps: StampGaps | None = None  # periodic stamped topics: missing for any reason

    @property
    def missing(self) -> int:
        """Messages lost: a sample the writer dropped before this reader had it is both a
        DDS lost event and a sequence gap (counted once); a KEEP_LAST reader overwritten
        before its samples were taken is a gap only; with several publishers only events
        count."""
        return max(self.lost, self.gaps)


class RecorderNode(Node):
    """Discovers and records topics into a :class:`BagWriter` (owned by the caller).

    Receiving: each subscription's callback takes the message the executor handed it and then
    every further message already queued for that subscription (a take loop, up to
    ``_DRAIN_MAX``), so one wake-up of the executor moves a whole burst instead of one
    message. Messages are queued in memory and written with :meth:`BagWriter.write_many` in
    batches of ``_BATCH`` (or every 0.1 s).

    Accounting: per topic the messages received, the DDS message-lost events
    (``SubscriptionEventCallbacks(message_lost=...)``; Fast DDS reports samples it knows it
    dropped) and the gaps in the publishers' sequence numbers (counted while a topic has a
    single publisher — sequence numbers are per publisher, and a KEEP_LAST reader overwritten
    before it took its samples shows up here, not as an event). They go to ``/diagnostics``
    every second, into the final line and into the bag's ``ins_recorder`` metadata record.
    Besides, for stamped periodic topics with one publisher, the messages missing by their
    header stamps (:class:`ins_bag.gaps.StampGaps`: never published or lost upstream, e.g. a
    node that skipped samples) are reported beside them (``stamp_gaps:<topic>``).
    """

    def __init__(self, opts: RecordOptions, writer: BagWriter, **kwargs: Any) -> None:
        super().__init__("ins_recorder", **kwargs)
        self.opts = opts
        self.writer = writer
        self.error: InsError | None = None
        self.done = False
        self._subs: dict[str, Any] = {}
        self._sub_kind: dict[str, tuple[str, bool, bool]] = {}  # msgtype, reliable, latched
        self._received: dict[str, int] = {}
        self.stats: dict[str, _TopicStats] = {}
        self._pending_topics: list[str] = []
        self._pending_data: list[bytes] = []
        self._pending_times: list[int] = []
        self._diag: Any = None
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
        if opts.diagnostics_period_s > 0:
            from ins_common.ros.diagnostics import DiagnosticsPublisher

            self._diag = DiagnosticsPublisher(self, hardware_id=f"bag:{writer.path.name}",
                                              part="recording")
            self.create_timer(opts.diagnostics_period_s, self._publish_diagnostics)

    @property
    def recorded_topics(self) -> list[str]:
        return sorted(self._subs)

    @property
    def parameter_nodes(self) -> list[str]:
        """Nodes whose parameters were stored."""
        return sorted(n for n, q in self._params.items() if q.done)

    def _discover(self) -> None:
        for topic, st in self.stats.items():
            single = self.count_publishers(topic) == 1
            if single != st.single_publisher:
                st.single_publisher, st.last_seq = single, None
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
        st = self.stats.setdefault(topic, _TopicStats())
        st.last_seq = None
        st.single_publisher = self.count_publishers(topic) == 1  # gaps tracked from the start
        if st.stamps is None:
            with contextlib.suppress(Exception):
                st.stamps = StampGaps() if has_header(normalize_type(msgtype)) else None

        def on_lost(info: Any, st: _TopicStats = st) -> None:
            st.lost += int(info.total_count_change)

        events = SubscriptionEventCallbacks(message_lost=on_lost)
        self._subs[topic] = self.create_subscription(cls, topic, callback, qos, raw=True,
                                                     event_callbacks=events)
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
        has_channel = self.writer.has_channel
        calibration = (topic == BOARD_CALIBRATION_TOPIC
                       or topic.endswith(BOARD_CALIBRATION_TOPIC))

        def callback(data: bytes, info: Any) -> None:
            if self.done:
                return
            try:
                if not has_channel(topic):
                    self._ensure_channel(topic)
                last = self._take(topic, data, info)
                if calibration:
                    self._store_calibration(topic, last)
                if len(self._pending_data) >= _BATCH:
                    self.write_pending()
            except BagWriteError as exc:
                self.error = exc
                self.done = True

        return callback

    def _take(self, topic: str, data: bytes | None, info: Any) -> bytes:
        """Queue ``data`` and every message already waiting on ``topic``; returns the last."""
        sub = self._subs.get(topic)
        st = self.stats[topic]
        topics, datas, times = self._pending_topics, self._pending_data, self._pending_times
        last = b""
        n = 0
        track = st.single_publisher
        while True:
            if data is None:
                if sub is None or n >= _DRAIN_MAX:
                    break
                try:
                    got = take_waiting_with_info(sub)
                except InvalidHandle:  # destroyed (a re-created subscription, shutdown)
                    break
                if got is None:
                    break
                data, info = got
            t = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
            if track:
                seq = info.get("publication_sequence_number")
                if seq is not None:
                    if st.last_seq is not None and seq > st.last_seq + 1:
                        st.gaps += seq - st.last_seq - 1
                    st.last_seq = seq
            topics.append(topic)
            datas.append(data)
            times.append(t or time.time_ns())
            last = data
            data = None
            n += 1
        st.received += n
        self._received[topic] = st.received
        if n and track and st.stamps is not None:
            st.stamps.update(header_stamps_ns(datas[-n:]))
        return last

    def drain(self) -> None:
        """Take every message still queued on any subscription and write everything pending."""
        for topic in list(self._subs):
            before = len(self._pending_data)
            self._take(topic, None, None)
            if len(self._pending_data) > before and not self.writer.has_channel(topic):
                self._ensure_channel(topic)
        self.write_pending()

    def write_pending(self) -> None:
        """Write the queued messages as one batch."""
        if not self._pending_data:
            return
        topics, datas, times = self._pending_topics, self._pending_data, self._pending_times
        self._pending_topics, self._pending_data, self._pending_times = [], [], []
        self.writer.write_many(topics, datas, times)

    @property
    def lost_total(self) -> int:
        return sum(s.missing for s in self.stats.values())

    def loss_summary(self) -> dict[str, str]:
        """Per topic received / DDS lost / sequence gaps (the bag's ``ins_recorder`` record)."""
        out: dict[str, str] = {
            "messages_received": str(sum(s.received for s in self.stats.values())),
            "messages_lost": str(self.lost_total),
        }
        for topic, st in sorted(self.stats.items()):
            out[f"received:{topic}"] = str(st.received)
            out[f"lost_dds:{topic}"] = str(st.lost)
            out[f"sequence_gaps:{topic}"] = str(st.gaps)
            if st.stamps is not None and st.stamps.period_ns > 0:
                out[f"stamp_gaps:{topic}"] = str(st.stamps.missing)
        return out

    def stamp_gaps(self) -> dict[str, int]:
        """Per periodic stamped topic, messages missing by their header stamps (any cause)."""
        return {t: st.stamps.missing for t, st in sorted(self.stats.items())
                if st.stamps is not None and st.stamps.missing}

    def _publish_diagnostics(self) -> None:
        from ins_common.ros.diagnostics import OK, WARN

        lost = self.lost_total
        values: dict[str, object] = {
            "file": str(self.writer.path),
            "messages_written": self.writer.message_count,
            "messages_lost": lost,
            "topics": len(self._subs),
        }
        for topic, st in sorted(self.stats.items()):
            values[f"{topic} received"] = st.received
            if st.lost or st.gaps:
                values[f"{topic} lost"] = st.missing
            if st.stamps is not None and st.stamps.missing:
                values[f"{topic} missing by stamps"] = st.stamps.missing
        upstream = sum(self.stamp_gaps().values())
        level, msg = ((WARN, f"{lost} message(s) lost") if lost else
                      (WARN, f"{upstream} message(s) missing by stamps (not published or lost "
                             "upstream)") if upstream else (OK, "recording"))
        with contextlib.suppress(Exception):
            self._diag.publish(level, msg, values)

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
                q.started, q.requested, q.ready_since = now, False, None
            if now - q.started >= self.opts.param_timeout_s:
                # no services or no answer in time: count an attempt, start over next tick
                q.attempts += 1
                self._drop_clients(q)
                if q.attempts >= _PARAM_ATTEMPTS:
                    self.get_logger().info(f"{full}: no parameters (services do not answer)")
                continue
            ready = q.list_client.service_is_ready() and q.get_client.service_is_ready()
            if ready and q.ready_since is None:
                q.ready_since = now
            # "ready" means the service has matched our request writer; its response writer
            # may not have matched our reader yet (Fast DDS then drops the response and the
            # node prints "failed to send response (timeout)"): give discovery a moment
            if not q.requested and ready and q.ready_since is not None and \
                    now - q.ready_since >= _PARAM_SETTLE_S:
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
            self.write_pending()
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
    parser.add_argument("--chunk-size", type=int, default=1024 * 1024, metavar="BYTES",
                        help="chunk size before compression (default: 1048576; every flush "
                             "closes the chunk too; each chunk costs about 1 kB of memory "
                             "until the file is closed)")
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
    parser.add_argument("--diagnostics-period", type=float, default=1.0, metavar="S",
                        help="publish the recorder's counts (received, lost) on /diagnostics "
                             "this often; 0 = never (default 1)")
    parser.add_argument("--overwrite", action="store_true", help="replace BAG.mcap if it exists")


def record_options(args: argparse.Namespace) -> RecordOptions:
    """The checked options of ``ins record`` from its parsed arguments (ConfigError if bad)."""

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
    for name, value in (("--max-duration", args.max_duration),
                        ("--split-size", args.split_size),
                        ("--split-duration", args.split_duration),
                        ("--diagnostics-period", args.diagnostics_period)):
        if not value >= 0:  # also NaN
            raise ConfigError(f"{name} must be >= 0, got {value}")
    if not args.flush_period > 0:
        raise ConfigError(f"--flush-period must be > 0, got {args.flush_period}")
    if args.chunk_size < 1:
        raise ConfigError(f"--chunk-size must be >= 1, got {args.chunk_size}")
    types: dict[str, str] = {}
    for spec in args.types:
        topic, sep, msgtype = spec.partition("=")
        if not sep or not topic or not msgtype:
            raise ConfigError(f"--type expects TOPIC=MSGTYPE, got {spec!r}")
        try:
            full = normalize_type(msgtype.strip())
            message_definition(full)  # an unknown type fails here, before the file exists
        except BagError as exc:
            raise ConfigError(f"--type {spec}: {exc}") from None
        types[absolute(topic.strip())] = full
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
        param_timeout_s=args.param_timeout, diagnostics_period_s=args.diagnostics_period,
    )


def run(args: argparse.Namespace) -> int:
    from ins_common.ros.runner import (
        StopSignals,
        ros_context,
        shutdown_executor,
        spin_until_stopped,
    )

    opts = record_options(args)
    metadata = [load_metadata_file(s) for s in args.metadata]  # fail before creating the file
    # SIGINT (even when it arrived ignored), SIGTERM and SIGHUP stop the recording and close the
    # file; the handlers are in place before the file exists.
    with StopSignals("ins record", force_exit_s=10.0) as stop:
        writer = BagWriter(
            opts.output, args.compression, chunk_size=args.chunk_size,
            flush_period_s=args.flush_period, fsync=not args.no_fsync,
            split_size_bytes=int(args.split_size * 1e6), split_duration_s=args.split_duration,
            overwrite=args.overwrite,
        )
        node: RecorderNode | None = None
        error: InsError | None = None
        try:
            for name, data in metadata:
                writer.add_metadata(name, data)
            with ros_context(["ins_record"]) as context:
                node = RecorderNode(opts, writer, context=context)
                executor = SingleThreadedExecutor(context=context)
                executor.add_node(node)
                print(f"ins record: recording to {writer.path}", file=sys.stderr, flush=True)
                rec = node
                try:
                    spin_until_stopped(executor, stop, lambda: rec.done)
                finally:
                    shutdown_executor(executor)
                    error = _finish(rec)
                    rec.destroy_node()
        except BaseException:
            if node is None:  # failed before recording anything: leave no file behind
                _discard(writer)
            raise
        finally:
            try:
                writer.close()
            except BagWriteError as exc:
                error = error or exc
    if error is not None:
        raise error
    counts = writer.topic_counts()
    lost = node.lost_total if node is not None else 0
    what = "0 lost" if not lost else "LOST " + ", ".join(
        f"{t} {st.missing}" for t, st in sorted(node.stats.items())
        if st.lost or st.gaps)
    upstream = node.stamp_gaps() if node is not None else {}
    if upstream:
        what += "; missing by stamps (never received): " + ", ".join(
            f"{t} {n}" for t, n in upstream.items())
    print(f"ins record: wrote {', '.join(str(p) for p in writer.paths)}: "
          f"{writer.message_count} messages on {len(counts)} topics; {what}", file=sys.stderr)
    return 0


def _finish(node: RecorderNode) -> InsError | None:
    """Write what is still queued and the loss counts; returns the recorder's error."""
    if node.error is None:
        try:
            node.drain()
            node.writer.add_metadata("ins_recorder", node.loss_summary())
        except BagWriteError as exc:
            node.error = exc
    return node.error


def _discard(writer: BagWriter) -> None:
    with contextlib.suppress(Exception):
        writer.close()
    for p in writer.paths:
        with contextlib.suppress(OSError):
            p.unlink()
