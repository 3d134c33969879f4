"""``ins record -o BAG.mcap [topics…]``: record topics to a rosbag2-compatible MCAP bag (rclpy).

The recorder subscribes with *raw* subscriptions (the CDR bytes as received, never re-serialised)
and hands them to :class:`ins_bag.writer.BagWriter`, which flushes at least every
``--flush-period`` seconds: a recorder killed with SIGKILL loses at most about that much, and
``ins recover`` turns the file into a clean one. SIGINT and SIGTERM close the file properly.

Topic selection and the other options: :mod:`ins_bag.recorder_options`. The graph is polled
every ``--discovery-period`` s, so topics that appear later are picked up.

QoS (:mod:`ins_bag.ros_qos`): per topic the subscription is reliable if every publisher offers
reliable (else best effort) and transient-local if every publisher offers it, KEEP_LAST with
``--queue-depth`` (default 10000: 5 s of a 2 kHz IMU); the publishers' offered profiles are
stored in the channel metadata.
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

- ``--metadata NAME=FILE.yaml`` stores a YAML file as record ``NAME``
  (:func:`ins_bag.recorder_options.load_metadata_file`).
- ``node_parameters:<node>`` per node of the graph: at start and whenever a new node appears, the
  recorder asks it for its parameters (:class:`ins_bag.ros_params.NodeParameters`:
  asynchronous, a node that does not answer within ``--param-timeout`` s is asked again later,
  at most three times). ``--no-node-parameters`` turns this off.
- ``board_calibration``: the text of the latched ``imu/board_calibration`` (std_msgs/String,
  published by ``daq_node``) when that topic is recorded, flattened like ``--metadata`` with the
  text under ``_yaml`` and the topic under ``_topic`` (``board_calibration:<topic>`` for a topic
  other than ``/imu/board_calibration``).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from collections.abc import Callable
from typing import Any

from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor

from ins_bag import recorder_stats
from ins_bag.errors import BagError, BagWriteError
from ins_bag.recorder_options import (
    RecordOptions,
    add_arguments,
    load_metadata_file,
    metadata_from_yaml_text,
    record_options,
)
from ins_bag.ros_discovery import TopicDiscovery
from ins_bag.ros_params import NodeParameters
from ins_bag.ros_qos import offered_from_profile
from ins_bag.schema import message_definition
from ins_bag.writer import BagWriter
from ins_common.cdr import header_stamps_ns
from ins_common.errors import ConfigError, InsError
from ins_common.ros.take import take_waiting_with_info

__all__ = ["RecordOptions", "RecorderNode", "add_arguments", "load_metadata_file",
           "metadata_from_yaml_text", "offered_from_profile", "record_options", "run"]

BOARD_CALIBRATION_TOPIC = "/imu/board_calibration"
#: Messages taken from one subscription per wake-up before the others get their turn.
_DRAIN_MAX = 5000
#: Pending messages that are written at once (else every 0.1 s tick).
_BATCH = 2000
#: At most one callback per this period, s (:func:`spin_until_stopped`): the callbacks drain
#: their subscription, so a 2 kHz topic costs about 200 wake-ups a second instead of 2000;
#: 10000 messages of depth per topic hold the 5 ms many times over at any rate it can take.
_WAKE_PERIOD_S = 0.005


class RecorderNode(TopicDiscovery):
    """Discovers and records topics into a :class:`BagWriter` (owned by the caller).

    Receiving: each subscription's callback takes the message the executor handed it and then
    every further message already queued for that subscription (a take loop, up to
    ``_DRAIN_MAX``), so one wake-up of the executor moves a whole burst instead of one
    message. Messages are queued in memory and written with :meth:`BagWriter.write_many` in
    batches of ``_BATCH`` (or every 0.1 s).

    Accounting (:mod:`ins_bag.recorder_stats`): per topic the messages received, the DDS
    message-lost events (``SubscriptionEventCallbacks(message_lost=...)``) and the gaps in the
    publishers' sequence numbers (while a topic has a single publisher); for stamped periodic
    topics with one publisher, the messages missing by their header stamps (never published or
    lost upstream). They go to ``/diagnostics`` every second, into the final line and into the
    bag's ``ins_recorder`` metadata record.
    """

    def __init__(self, opts: RecordOptions, writer: BagWriter, **kwargs: Any) -> None:
        super().__init__(opts, writer, **kwargs)
        self.error: InsError | None = None
        self.done = False
        self._pending_topics: list[str] = []
        self._pending_data: list[bytes] = []
        self._pending_times: list[int] = []
        self._diag: Any = None
        self._params = NodeParameters(self, self._store_parameters, opts.param_timeout_s)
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
    def parameter_nodes(self) -> list[str]:
        """Nodes whose parameters were stored."""
        return self._params.done_nodes

    def _discover(self) -> None:
        self._discover_topics()
        if self.opts.node_parameters:
            self._params.poll()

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
                st.sequence(info.get("publication_sequence_number"))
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
        return recorder_stats.lost_total(self.stats)

    def loss_summary(self) -> dict[str, str]:
        """Per topic received / DDS lost / sequence gaps (the bag's ``ins_recorder`` record)."""
        return recorder_stats.loss_summary(self.stats)

    def stamp_gaps(self) -> dict[str, int]:
        """Per periodic stamped topic, messages missing by their header stamps (any cause)."""
        return recorder_stats.stamp_gaps(self.stats)

    def _publish_diagnostics(self) -> None:
        from ins_common.ros.diagnostics import OK, WARN

        values: dict[str, object] = {
            "file": str(self.writer.path),
            "messages_written": self.writer.message_count,
            "messages_lost": self.lost_total,
            "topics": len(self._subs),
        }
        warn, msg = recorder_stats.diagnostic_status(self.stats, values)
        with contextlib.suppress(Exception):
            self._diag.publish(WARN if warn else OK, msg, values)

    def _store_parameters(self, name: str, data: dict[str, str]) -> bool:
        """One node's parameters as a metadata record; False (and the recording stops) when
        the writer failed."""
        try:
            self.writer.add_metadata(name, data)
        except BagWriteError as exc:
            self.error = exc
            self.done = True
            return False
        return True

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
                    spin_until_stopped(executor, stop, lambda: rec.done, _WAKE_PERIOD_S)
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
    what = recorder_stats.final_line(node.stats if node is not None else {})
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
