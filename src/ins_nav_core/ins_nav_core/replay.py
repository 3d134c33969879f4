"""``ins replay IN.mcap -o OUT.mcap [--preset NAME] [--params FILE.yaml] [--set NAME=VALUE …]``.

Runs the navigation core offline over the recorded ``imu/data_raw``, ``imu/temperature``,
``gps/fix`` and ``gps/vel`` (found under any namespace, or named with ``--imu-topic``,
``--temperature-topic``, ``--gps-topic``, ``--gps-vel-topic``; the outputs go to the IMU's
namespace) as fast as the machine allows and writes what the live
``strapdown_node`` would publish for the same input — ``ins/odom``, ``imu/data``,
``ins/attitude``, ``ins/fix``, ``ins/datum`` — stamped with the input stamps (log time = the
input sample's log time) — and the node's ``/diagnostics`` status every
``diagnostics_period_s`` of the bag's log time (:mod:`ins_nav_core.nav_status`, stamped
then). Parameters: the node's defaults (``config/strapdown_node.yaml``), then
a named preset (``--preset paper_regulated|paper_unregulated``, ``config/presets/``), then a ROS
parameter file (``--params``), then ``--set`` overrides, each validated like the node validates
them.

Messages are processed in log-time order, as the live node receives them, in batches of
``BATCH`` messages, through the node's own parts: the batch's IMU and temperature messages are
decoded at once (:mod:`ins_nav_core.cdr`), go into :class:`ins_nav_core.hold.TemperatureHold`
and through :meth:`NavCore.add_imu_block` (the compiled loop); GPS messages reach the core where
they were received; :class:`ins_nav_core.outputs.OutputStage` encodes the solutions from the
same byte templates as the node (``tests/nav/test_cdr.py``), appended with
:meth:`BagWriter.write_many`. Bag I/O is :mod:`ins_bag`. The module imports without rclpy;
rclpy decodes only what :mod:`ins_nav_core.cdr` does not (big-endian CDR, the GPS messages).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ins_bag.columns import MessageColumns
from ins_bag.qos import OfferedQos
from ins_bag.reader import BagReader
from ins_bag.writer import BagWriter
from ins_common.errors import InsError
from ins_nav_core import cdr
from ins_nav_core.core import NavCore
from ins_nav_core.gps_msgs import fix_from_msg, velocity_from_msg
from ins_nav_core.hold import TemperatureHold
from ins_nav_core.mounting import Frames
from ins_nav_core.outputs import FrameTable, OutputStage, TopicRates
from ins_nav_core.params import build_core
from ins_nav_core.replay_args import (
    InputTopics,
    add_arguments,
    choose_topics,
    load_params,
)

__all__ = ["InputTopics", "add_arguments", "choose_topics", "load_params", "run"]

OUT_TOPICS = {
    "ins/odom": "nav_msgs/msg/Odometry",
    "imu/data": "sensor_msgs/msg/Imu",
    "ins/attitude": "geometry_msgs/msg/Vector3Stamped",
    "ins/fix": "sensor_msgs/msg/NavSatFix",
    "ins/datum": "sensor_msgs/msg/NavSatFix",
}
DIAG_TOPIC, DIAG_TYPE = "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"


BATCH = 8192  # messages decoded, navigated and encoded together
_OUT_ORDER = ["ins/odom", "imu/data", "ins/attitude"]  # per sample, as the node publishes


_IMU, _TEMP, _GPS = 0, 1, 2
_FOREVER = 2**62


class _Replayer:
    """The bag's messages, in log-time order, through what the live node does with them.

    IMU samples and temperatures go into the node's :class:`ins_nav_core.hold.TemperatureHold`
    with the log time as the arrival clock and are released before each GPS message (which the
    core gets where it was received) and at the end of each batch: the bag's temperatures are
    there when their samples are navigated (the node waits ``temperature_sync_wait_s`` for
    them), samples beyond the newest temperature wait for the next batch. The solutions go out
    through the node's :class:`ins_nav_core.outputs.OutputStage`, written with the log time of
    their input sample. Each batch is decoded at once (:mod:`ins_nav_core.cdr`, rclpy as the
    fallback)."""

    def __init__(self, core: NavCore, bag: BagWriter, topics: InputTopics,
                 params: dict[str, Any]) -> None:
        self.core = core
        self.bag = bag
        self.imu_topic = topics.imu
        self.fix_topic, self.vel_topic = topics.fix, topics.vel
        self.out_order = [topics.out(t) for t in _OUT_ORDER]
        self.hold = TemperatureHold(core, float(params["temperature_sync_wait_s"]))
        fr = Frames.from_params(params)
        self.out = OutputStage(fr.odom, fr.base, int(params["publish_every"]),
                               float(params["fix_rate_hz"]), imu_frame=fr.imu,
                               rates=TopicRates.from_params(params),
                               mounting=fr.mounting)
        self.frames = FrameTable()
        # per input sample (tag = its number): log time and frame id, kept while it may be held
        self.base = 0
        self.lt: NDArray[np.int64] = np.zeros(0, dtype=np.int64)
        self.fr: NDArray[np.int64] = np.zeros(0, dtype=np.int64)
        self.written = 0
        self.gps_count = 0
        self.gps_frame = "gps"
        self.gps_bad = 0
        self.last_gps_error = ""
        self.diag_period_ns = round(float(params["diagnostics_period_s"]) * 1e9)
        self.diag_next_ns: int | None = None
        self.diag_name = f"{topics.namespace.lstrip('/')}/strapdown_node".lstrip("/")
        self.diag_hw = f"strapdown:{fr.imu}"
        self.diagnostics = 0
        self.last_lt = 0

    def process(self, batch: MessageColumns, final: bool = False) -> int:
        """Navigate and write one batch (in log-time order); returns the solutions written."""
        if not len(batch):
            if not final:
                return 0
            n_end = self._release(_FOREVER)
            if self.diag_next_ns is not None:
                self._diagnostics(self.last_lt)
            return n_end
        gps = (self.fix_topic, self.vel_topic)
        kind_of = np.array([_IMU if t == self.imu_topic else _GPS if t in gps else _TEMP
                            for t in batch.topics], dtype=np.int8)
        kinds = kind_of[batch.topic_index]
        lt = batch.log_time_ns
        self.last_lt = int(lt[-1])
        imu_pos = np.flatnonzero(kinds == _IMU)
        data = batch.data
        dimu = cdr.decode_imu_any([data[i] for i in imu_pos.tolist()])
        temp = cdr.decode_temperature_any([data[i]
                                           for i in np.flatnonzero(kinds == _TEMP).tolist()])
        first_tag = self._remember(lt[imu_pos], dimu)
        n = 0
        i_imu, i_temp = 0, 0
        change = np.flatnonzero(np.diff(kinds)) + 1
        for start, end in zip([0, *change.tolist()], [*change.tolist(), len(data)],
                              strict=True):
            if self.diag_next_ns is None:
                self.diag_next_ns = int(lt[start]) + self.diag_period_ns
            elif lt[start] >= self.diag_next_ns:  # what the node reports by then
                n += self._release(int(lt[start]))
                self._diagnostics(int(lt[start]))
            kind = int(kinds[start])
            if kind == _IMU:
                c = end - start
                sl = slice(i_imu, i_imu + c)
                tags = np.arange(first_tag + i_imu, first_tag + i_imu + c, dtype=np.int64)
                self.hold.add_imu(dimu.t_ns[sl], dimu.imu.reshape(-1, 6)[sl], tags, lt[start:end])
                i_imu += c
                continue
            for k in range(start, end):
                if kind == _TEMP:
                    self.hold.add_temperature(int(temp.t_ns[i_temp]), float(temp.temp_c[i_temp]),
                                              int(lt[k]))
                    i_temp += 1
                else:
                    n += self._release(int(lt[k]))
                    self._gps(batch.topics[batch.topic_index[k]], data[k])
        n += self._release(_FOREVER if final else int(lt[-1]))
        if final:
            self._diagnostics(int(lt[-1]))
        return n

    def _diagnostics(self, t_ns: int) -> None:
        """The node's /diagnostics status as it stands, at log time ``t_ns``."""
        from ins_common.cdr.diagnostics import diagnostic_array
        from ins_nav_core.nav_status import WARN, navigation_status

        level, message, values = navigation_status(self.core)
        values.update(self.out.sent_counts())
        values["gps_undecodable"] = self.gps_bad
        if self.gps_bad:
            level = WARN
            message += f"; {self.gps_bad} GPS messages undecodable ({self.last_gps_error})"
        data = diagnostic_array(t_ns, level, f"{self.diag_name}: navigation", message,
                                self.diag_hw, values)
        self.bag.write(DIAG_TOPIC, data, log_time_ns=t_ns)
        self.diagnostics += 1
        self.diag_next_ns = max(int(self.diag_next_ns or 0) + self.diag_period_ns, t_ns + 1)

    def _remember(self, lt: NDArray[np.int64], dimu: cdr.DecodedImu) -> int:
        """Keep log time and frame of the batch's IMU samples; returns the first one's tag."""
        fr = self.frames.tags(dimu)
        first = self.base + len(self.lt)
        held = self.hold.held
        keep = min(held, len(self.lt))  # held samples are the newest ones
        self.base = first - keep
        self.lt = np.concatenate([self.lt[len(self.lt) - keep:], lt])
        self.fr = np.concatenate([self.fr[len(self.fr) - keep:], fr])
        return first

    def _release(self, now_ns: int) -> int:
        m = 0
        for tags, blk in self.hold.release(now_ns):
            rows = tags - self.base
            enc = self.out.encode(blk, [self.frames.names[f] for f in self.fr[rows].tolist()])
            c = len(enc.odom)
            if enc.aligned:  # every topic at the same solutions
                if c:
                    lt = self.lt[rows[enc.odom_index]]
                    datas: list[bytes] = [b""] * (3 * c)
                    datas[0::3], datas[1::3], datas[2::3] = enc.odom, enc.imu, enc.attitude
                    self.bag.write_many(self.out_order * c, datas, np.repeat(lt, 3))
            else:  # per-topic rates: in sample order, odom before imu/data before attitude
                at = np.concatenate([enc.odom_index, enc.imu_index, enc.attitude_index])
                kind = np.repeat(np.arange(3), [c, len(enc.imu), len(enc.attitude)])
                order = np.lexsort((kind, at))
                all_data = [*enc.odom, *enc.imu, *enc.attitude]
                self.bag.write_many([self.out_order[k] for k in kind[order].tolist()],
                                    [all_data[i] for i in order.tolist()],
                                    self.lt[rows[at[order]]])
            m += len(enc.index)  # solutions sent (publish_every), whatever the topic rates
            gps = self.out.gps_messages(blk, enc.index, self.core.aiding.datum, self.gps_frame)
            if gps:
                from rclpy.serialization import serialize_message

                self.bag.write_many([self.out_order[0].removesuffix("ins/odom") + topic
                                     for topic, _, _ in gps],
                                    [serialize_message(msg) for _, _, msg in gps],
                                    np.array([self.lt[rows[r]] for _, r, _ in gps],
                                             dtype=np.int64))
        return m

    def _gps(self, topic: str, data: bytes) -> None:
        self.gps_count += 1
        # rclpy's serialisation and the message types only when the bag has GPS topics:
        # everything else here runs without rclpy (tests/test_pure_cores.py)
        from geometry_msgs.msg import TwistWithCovarianceStamped
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import NavSatFix

        try:
            if topic == self.fix_topic:
                msg = deserialize_message(data, NavSatFix)
                self.gps_frame = msg.header.frame_id or self.gps_frame
                self.core.add_gps_fix(fix_from_msg(msg))
            else:
                self.core.add_gps_velocity(velocity_from_msg(
                    deserialize_message(data, TwistWithCovarianceStamped)))
        except Exception as exc:  # a corrupt message is counted, never fatal
            self.gps_bad += 1
            self.last_gps_error = f"{topic}: {exc}"


def _checked_topics(reader: BagReader, args: argparse.Namespace, src: Path) -> InputTopics:
    """The input topics, refusing a bag (or a chosen topic) that is not ROS 2 CDR."""
    types = reader.topic_types()
    foreign = reader.foreign_encodings()
    if foreign and len(foreign) == len(reader.channels):
        raise InsError(f"{src} is not a ROS 2 bag (profile {reader.profile!r}, messages "
                       f"{sorted(set(foreign.values()))[0]}): ins replay reads ROS 2 CDR")
    chosen = choose_topics(types, args, str(src))
    if bad := [t for t in chosen.read() if t in foreign]:
        raise InsError(f"{src}: {bad[0]} is not ROS 2 CDR ({foreign[bad[0]]}): ins replay "
                       "reads ROS 2 CDR")
    return chosen


def _progress_bar(progress: str, total: int) -> Any:
    """A tqdm bar on stderr (``--progress always``, or ``auto`` on a terminal for big bags)."""
    if progress == "always" or (progress == "auto" and total > 200_000 and sys.stderr.isatty()):
        from tqdm import tqdm

        return tqdm(total=total, unit="msg", file=sys.stderr, mininterval=0.5)
    return None


def _replay(rp: _Replayer, stream: Iterator[MessageColumns], bar: Any) -> tuple[int, int]:
    """All messages through ``rp`` in batches of :data:`BATCH`; returns (messages, solutions)."""
    n_in = n_out = 0
    batch = next(stream, None)
    while batch is not None:
        nxt = next(stream, None)
        n_in += len(batch)
        n_out += rp.process(batch, final=nxt is None)
        if bar is not None:
            bar.update(len(batch))
        batch = nxt
    if n_in == 0:
        n_out += rp.process(MessageColumns([], np.zeros(0, dtype=np.intp),
                                           np.zeros(0, dtype=np.int64), []), final=True)
    if bar is not None:
        bar.close()
    return n_in, n_out


def _report(core: NavCore, rp: _Replayer, n_in: int, n_out: int, elapsed: float,
            out_path: Path) -> None:
    c = core.counters
    rate = c.samples / elapsed if elapsed > 0 else float("inf")
    a = core.aiding.counters
    print(f"ins replay: {c.samples} IMU samples, {n_in - c.samples - rp.gps_count} temperature "
          f"samples, {a.fixes} GPS fixes ({a.fixes_used} used) and {a.velocities} GPS "
          f"velocities ({a.velocities_used} used), rejected {a.rejected_innovation} by the "
          f"gate, {a.rejected_invalid + a.rejected_no_fix} invalid, "
          f"{a.rejected_stale + a.rejected_future + a.rejected_not_navigating} out of time, "
          f"{rp.gps_bad} undecodable; {a.zupts} zero-velocity updates -> "
          f"{n_out} solutions in {elapsed:.2f} s ({rate:,.0f} samples/s); "
          f"initialisations {c.initialisations}, refused {c.init_failures}, "
          f"rejected non-finite {c.rejected_nonfinite}, duplicate {c.rejected_duplicate}, "
          f"resets gap {c.resets_gap} / backwards {c.resets_backwards}; "
          f"{rp.diagnostics} /diagnostics statuses; wrote {out_path}")
    if c.initialisations == 0:
        why = core.last_event or "no data"
        print(f"ins replay: warning: the navigation never initialised ({why})", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    params = load_params(args.params, list(args.set), args.preset)
    core = build_core(params)
    src = Path(args.input)
    out_path = Path(args.output)
    if src.resolve() == out_path.resolve():
        raise InsError("the output must be a different file from the input")
    reader = BagReader(src)
    try:
        chosen = _checked_topics(reader, args, src)
        topics = chosen.read()
        total = sum(reader.message_counts().get(t, 0) for t in topics)
        qos = [OfferedQos(depth=int(params["queue_depth"]))]
        t0 = time.perf_counter()
        with BagWriter(out_path, compression=args.compression, overwrite=args.overwrite,
                       fsync=False) as bag:
            for topic, msgtype in OUT_TOPICS.items():
                bag.add_channel(chosen.out(topic), msgtype,
                                [OfferedQos(depth=1, durability="transient_local")]
                                if topic == "ins/datum" else qos)
            bag.add_channel(DIAG_TOPIC, DIAG_TYPE, [OfferedQos(depth=10)])
            rp = _Replayer(core, bag, chosen, params)
            n_in, n_out = _replay(rp, reader.message_columns(topics, BATCH),
                                  _progress_bar(args.progress, total))
            bag.add_metadata("ins_replay", {
                "input": str(src), **{k2: str(v) for k2, v in params.items()},
            })
        elapsed = time.perf_counter() - t0
    finally:
        reader.close()
    _report(core, rp, n_in, n_out, elapsed, out_path)
    return 0
