"""``ins replay IN.mcap -o OUT.mcap [--params FILE.yaml] [--set NAME=VALUE …]``.

Runs the navigation core offline over the recorded ``imu/data_raw`` and ``imu/temperature`` as
fast as the machine allows and writes what the live ``strapdown_node`` would publish for the
same input — ``ins/odom``, ``imu/data``, ``ins/attitude`` — built by the node's own conversion
functions and stamped with the input stamps (log time = the input sample's log time). Parameters:
the node's defaults (``config/strapdown_node.yaml``), then a ROS parameter file (``--params``),
then ``--set`` overrides, each validated like the node validates them.

Bag I/O uses :mod:`ins_bag` (reader and crash-safe writer). Messages are processed in log-time
order, as the live node receives them, in batches of ``BATCH`` messages: the inputs are decoded
for the whole batch with :mod:`ins_nav_core.cdr` (rclpy as the fallback for anything else than
little-endian CDR), the temperatures are handed to the core, which applies each by its stamp
(the sample at stamp t uses the latest temperature of stamp ≤ t, as the live node does), the IMU
samples go through :meth:`NavCore.add_imu_block` (the live node's core and compiled loop), and
samples beyond the newest temperature stamp wait for the next batch; the outputs are
encoded for the whole batch from byte templates identical to the node's messages
(``tests/nav/test_cdr.py``) and appended to the bag with one :meth:`BagWriter.write_many` (the
same records, in the same order, as a ``write`` per message).
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from geometry_msgs.msg import TwistWithCovarianceStamped
from numpy.typing import NDArray
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, NavSatFix, Temperature

from ins_bag.qos import OfferedQos
from ins_bag.reader import BagMessage, BagReader
from ins_bag.writer import BagWriter
from ins_common.config import config_path, load_node_params
from ins_common.errors import ConfigError, InsError
from ins_common.params import validate_value
from ins_nav_core import cdr
from ins_nav_core.core import NavCore
from ins_nav_core.gps_msgs import FusedFixes, fix_from_msg, to_navsatfix, velocity_from_msg
from ins_nav_core.params import BASE_FRAME, ODOM_FRAME, PACKAGE, PARAMS, build_core

__all__ = ["add_arguments", "load_params", "run"]

IMU_TOPICS = ("/imu/data_raw", "imu/data_raw")
TEMP_TOPICS = ("/imu/temperature", "imu/temperature")
FIX_TOPICS = ("/gps/fix", "gps/fix")
VEL_TOPICS = ("/gps/vel", "gps/vel")
OUT_TOPICS = {
    "/ins/odom": "nav_msgs/msg/Odometry",
    "/imu/data": "sensor_msgs/msg/Imu",
    "/ins/attitude": "geometry_msgs/msg/Vector3Stamped",
    "/ins/fix": "sensor_msgs/msg/NavSatFix",
    "/ins/datum": "sensor_msgs/msg/NavSatFix",
}


BATCH = 8192  # messages decoded, navigated and encoded together
_OUT_ORDER = ["/ins/odom", "/imu/data", "/ins/attitude"]  # per sample, as the node publishes


class _Replayer:
    """One batch of input messages → the core → the three outputs in the bag."""

    def __init__(self, core: NavCore, bag: BagWriter, imu_topic: str, every: int,
                 fix_rate_hz: float = 10.0) -> None:
        self.core = core
        self.bag = bag
        self.imu_topic = imu_topic
        self.every = every
        self.k = 0  # solutions so far (publish_every)
        self.imu_frame = "imu_link"  # the last non-empty input frame id
        self.enc = cdr.Encoder(ODOM_FRAME, BASE_FRAME)
        # IMU samples held for the temperature of their stamp (see process), with their epoch
        self.h_t = np.zeros(0, dtype=np.int64)
        self.h_imu = np.zeros((0, 6))
        self.h_lt = np.zeros(0, dtype=np.int64)
        self.h_fr: list[str] = []
        self.h_ep = np.zeros(0, dtype=np.int64)
        self.prev_imu = -(2**62)
        self.prev_temp = -(2**62)
        self.imu_epoch = 0
        self.temp_epoch = 0
        self.gps_count = 0
        self.fixes = FusedFixes(fix_rate_hz)
        self.gps_frame = "gps"
        self.gps_bad = 0
        self.last_gps_error = ""

    @staticmethod
    def _decode_imu(datas: list[bytes]) -> cdr.DecodedImu:
        try:
            return cdr.decode_imu(datas)
        except ValueError:
            msgs = [deserialize_message(d, Imu) for d in datas]
            frames = sorted({m.header.frame_id for m in msgs})
            return cdr.DecodedImu(
                np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                          for m in msgs], dtype=np.int64),
                np.array([[m.linear_acceleration.x, m.linear_acceleration.y,
                           m.linear_acceleration.z, m.angular_velocity.x,
                           m.angular_velocity.y, m.angular_velocity.z] for m in msgs],
                         dtype=np.float64).reshape(-1, 6),
                np.array([frames.index(m.header.frame_id) for m in msgs], dtype=np.intp),
                frames)

    @staticmethod
    def _decode_temperature(datas: list[bytes]) -> cdr.DecodedTemperature:
        try:
            return cdr.decode_temperature(datas)
        except ValueError:
            msgs = [deserialize_message(d, Temperature) for d in datas]
            return cdr.DecodedTemperature(
                np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                          for m in msgs], dtype=np.int64),
                np.array([float(m.temperature) for m in msgs], dtype=np.float64))

    def process(self, batch: list[BagMessage], final: bool = False) -> int:
        """One batch in log-time order: the GPS messages are handed to the core where they
        were received, between the IMU and temperature runs before and after them (as the
        live node gets them); returns the number of solutions written."""
        n = 0
        start = 0
        for k, m in enumerate(batch):
            if m.topic in FIX_TOPICS or m.topic in VEL_TOPICS:
                n += self._process(batch[start:k])
                self._gps(m)
                start = k + 1
        return n + self._process(batch[start:], final)

    def _gps(self, m: BagMessage) -> None:
        self.gps_count += 1
        try:
            if m.topic in FIX_TOPICS:
                msg = deserialize_message(m.data, NavSatFix)
                self.gps_frame = msg.header.frame_id or self.gps_frame
                self.core.add_gps_fix(fix_from_msg(msg))
            else:
                self.core.add_gps_velocity(velocity_from_msg(
                    deserialize_message(m.data, TwistWithCovarianceStamped)))
        except Exception as exc:  # a corrupt message is counted, never fatal
            self.gps_bad += 1
            self.last_gps_error = f"{m.topic}: {exc}"

    def _process(self, batch: list[BagMessage], final: bool = False) -> int:
        """Navigate and write IMU/temperature messages; returns the number of solutions.

        Temperatures apply by stamp (the core's queue): before the IMU samples of an epoch (the
        stretch between two backward jumps) the core is handed every temperature of that epoch
        in the batch, and IMU samples at the end of the batch whose stamps are beyond the newest
        temperature stamp wait for the next batch (unless the temperature stream stopped for
        ``temperature_timeout_s``, or ``final``) — the live node's hold, looking ahead in the bag.
        """
        if not batch:
            return 0
        is_imu = [m.topic == self.imu_topic for m in batch]
        imu_pos = [i for i, f in enumerate(is_imu) if f]
        temp_pos = [i for i, f in enumerate(is_imu) if not f]
        dimu = self._decode_imu([batch[i].data for i in imu_pos])
        temp = self._decode_temperature([batch[i].data for i in temp_pos])
        names = dimu.frames
        t_all = np.concatenate([self.h_t, dimu.t_ns])
        imu_all = np.concatenate([self.h_imu, dimu.imu.reshape(-1, 6)])
        lt_all = np.concatenate([self.h_lt, np.array([batch[i].log_time_ns for i in imu_pos],
                                                     dtype=np.int64)])
        fr_all = self.h_fr + [names[f] for f in dimu.frame.tolist()]
        core = self.core
        # epochs, counted over the whole run (a jump may fall on a batch boundary)
        nh = len(self.h_t)
        prev = np.concatenate([[self.prev_imu], t_all[:-1]]) if len(t_all) else t_all
        jump = (t_all < prev) if len(t_all) else np.zeros(0, dtype=np.bool_)
        jump[:nh] = False  # held samples were counted already
        imu_ep = self.imu_epoch + np.cumsum(jump) if len(t_all) else np.zeros(0, np.int64)
        if nh:
            imu_ep[:nh] = self.h_ep
        tp = np.concatenate([[self.prev_temp], temp.t_ns[:-1]]) if len(temp.t_ns) else temp.t_ns
        temp_ep = self.temp_epoch + np.cumsum(temp.t_ns < tp) if len(temp.t_ns) else \
            np.zeros(0, np.int64)
        if len(t_all):
            self.prev_imu = int(t_all[-1])
            self.imu_epoch = int(imu_ep[-1])
        if len(temp.t_ns):
            self.prev_temp = int(temp.t_ns[-1])
            self.temp_epoch = int(temp_ep[-1])
        n_all = len(t_all)
        valid = np.zeros(n_all, dtype=np.bool_)
        outs: list[NDArray[np.float64]] = []
        covs: list[NDArray[np.float64]] = []
        tk = 0  # next temperature
        i = 0
        hold_from = n_all
        while i < n_all:
            e = int(imu_ep[i])
            j = i + int(np.searchsorted(imu_ep[i:], e, side="right"))
            while tk < len(temp_ep) and temp_ep[tk] <= e:
                core.add_temperature(int(temp.t_ns[tk]), float(temp.temp_c[tk]))
                tk += 1
            stop = j
            newest = core.temperature_newest_ns
            if j == n_all and not final and core.comp_model is not None and newest is not None:
                r = i + core.temperature_ready_count(t_all[i:j])
                if r < j and (int(t_all[r]) - newest) * 1e-9 <= core.config.temperature_timeout_s:
                    stop = hold_from = r
            if stop > i:
                blk = core.add_imu_block(t_all[i:stop], imu_all[i:stop])
                valid[i:stop] = blk.valid
                outs.append(blk.out[blk.valid])
                covs.append(blk.cov[blk.valid])
            i = j
        while tk < len(temp_ep):
            core.add_temperature(int(temp.t_ns[tk]), float(temp.temp_c[tk]))
            tk += 1
        self.h_t, self.h_imu = t_all[hold_from:], imu_all[hold_from:]
        self.h_lt, self.h_fr = lt_all[hold_from:], fr_all[hold_from:]
        self.h_ep = imu_ep[hold_from:]
        t_done, lt_done, fr_done = t_all[:hold_from], lt_all[:hold_from], fr_all[:hold_from]
        valid = valid[:hold_from]
        # imu/data carries the last non-empty input frame id at each sample.
        frame = self.imu_frame
        if "" not in fr_done:
            frame_at = fr_done
            frame = fr_done[-1] if fr_done else frame
        else:
            frame_at = []
            for f in fr_done:
                if f:
                    frame = f
                frame_at.append(frame)
        self.imu_frame = frame
        n = int(valid.sum())
        if n == 0:
            return 0
        out = np.concatenate(outs)
        cov = np.concatenate(covs)
        t = t_done[valid]
        lt = lt_done[valid]
        frames = list(itertools.compress(frame_at, valid.tolist()))
        ks = self.k + np.arange(1, n + 1)
        self.k += n
        keep = ks % self.every == 0
        if not keep.all():
            out, cov, t = out[keep], cov[keep], t[keep]
            lt = lt[keep]
            frames = list(itertools.compress(frames, keep.tolist()))
        odom = self.enc.odometry(t, out, cov)
        att = self.enc.attitude(t, out)
        names_out = set(frames)
        if len(names_out) == 1:
            imu_out = self.enc.imu(t, out, cov, frames[0])
        else:
            imu_out = [b""] * len(t)
            fr = np.array(frames, dtype=object)
            for f in names_out:
                sel = np.flatnonzero(fr == f)
                for i, b in zip(sel.tolist(), self.enc.imu(t[sel], out[sel], cov[sel], f),
                                strict=True):
                    imu_out[i] = b
        # one batch in the order the node publishes: odom, imu/data, attitude per sample
        m = len(t)
        datas: list[bytes] = [b""] * (3 * m)
        datas[0::3], datas[1::3], datas[2::3] = odom, imu_out, att
        times = np.repeat(lt, 3)
        self.bag.write_many(_OUT_ORDER * m, datas, times)
        self._write_fixes(t, out, cov, lt)
        return m

    def _write_fixes(self, t: NDArray[np.int64], out: NDArray[np.float64],
                     cov: NDArray[np.float64], lt: NDArray[np.int64]) -> None:
        """ins/datum when it is set and ins/fix at fix_rate_hz, as the node publishes them."""
        datum = self.core.aiding.datum
        topics: list[str] = []
        datas: list[bytes] = []
        times: list[int] = []
        if self.fixes.new_datum(datum):
            assert datum is not None
            topics.append("/ins/datum")
            datas.append(serialize_message(to_navsatfix(int(t[-1]), datum, [0.0] * 9,
                                                        self.gps_frame)))
            times.append(int(lt[-1]))
        for i, ts, llh, c in self.fixes.rows(t, out, cov, datum):
            topics.append("/ins/fix")
            datas.append(serialize_message(to_navsatfix(ts, llh, c, BASE_FRAME)))
            times.append(int(lt[i]))
        if topics:
            self.bag.write_many(topics, datas, np.asarray(times, dtype=np.int64))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", help="input MCAP bag with imu/data_raw (and imu/temperature)")
    parser.add_argument("-o", "--output", required=True, help="output MCAP bag")
    parser.add_argument("--params", help="ROS parameter file (/**: ros__parameters: ...)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override one strapdown_node parameter (repeatable)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output")
    parser.add_argument("--compression", default="zstd", choices=("none", "lz4", "zstd"))
    parser.add_argument("--progress", choices=("auto", "always", "never"), default="auto",
                        help="progress bar on stderr (auto: long bags on a terminal)")


def load_params(params_file: str | None, sets: list[str]) -> dict[str, Any]:
    """The node's defaults, then ``params_file``, then ``NAME=VALUE`` overrides, validated."""
    specs = {p.name: p for p in PARAMS}
    values: dict[str, Any] = dict(load_node_params(config_path(PACKAGE, "strapdown_node.yaml")))
    if params_file:
        extra = load_node_params(params_file)
        unknown = sorted(set(extra) - set(specs))
        if unknown:
            raise ConfigError(f"{params_file}: unknown strapdown_node parameters: "
                              f"{', '.join(unknown)}")
        values.update(extra)
    for item in sets:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ConfigError(f"--set expects NAME=VALUE, got {item!r}")
        if name not in specs:
            raise ConfigError(f"--set: unknown strapdown_node parameter {name!r}")
        try:
            value = yaml.safe_load(text) if text.strip() else ""
        except yaml.YAMLError:
            raise ConfigError(f"--set {name}: cannot parse value {text!r}") from None
        if specs[name].kind is str and not isinstance(value, str):
            value = text
        values[name] = value
    return {name: validate_value(spec, values[name]) for name, spec in specs.items()}


def run(args: argparse.Namespace) -> int:
    params = load_params(args.params, list(args.set))
    core = build_core(params)
    every = int(params["publish_every"])
    src = Path(args.input)
    out_path = Path(args.output)
    if src.resolve() == out_path.resolve():
        raise InsError("the output must be a different file from the input")
    reader = BagReader(src)
    try:
        types = reader.topic_types()
        imu_topic = next((t for t in IMU_TOPICS if t in types), None)
        if imu_topic is None:
            raise InsError(f"{src} has no imu/data_raw topic (topics: "
                           f"{', '.join(sorted(types)) or 'none'})")
        temp_topic = next((t for t in TEMP_TOPICS if t in types), None)
        topics = [imu_topic] + ([temp_topic] if temp_topic else [])
        topics += [t for t in (*FIX_TOPICS, *VEL_TOPICS) if t in types]
        total = sum(reader.message_counts().get(t, 0) for t in topics)
        show = args.progress == "always" or (
            args.progress == "auto" and total > 200_000 and sys.stderr.isatty())
        qos = [OfferedQos(depth=int(params["queue_depth"]))]
        n_in = n_out = 0
        t0 = time.perf_counter()
        with BagWriter(out_path, compression=args.compression, overwrite=args.overwrite,
                       fsync=False) as bag:
            for topic, msgtype in OUT_TOPICS.items():
                bag.add_channel(topic, msgtype, [OfferedQos(depth=1, durability="transient_local")]
                                if topic == "/ins/datum" else qos)
            bar: Any = None
            if show:
                from tqdm import tqdm

                bar = tqdm(total=total, unit="msg", file=sys.stderr, mininterval=0.5)
            rp = _Replayer(core, bag, imu_topic, every, float(params["fix_rate_hz"]))
            stream = reader.messages(topics)
            batch: list[BagMessage] = list(itertools.islice(stream, BATCH))
            while len(batch) >= BATCH:
                n_in += len(batch)
                n_out += rp.process(batch)
                if bar is not None:
                    bar.update(len(batch))
                batch = list(itertools.islice(stream, BATCH))
            n_in += len(batch)
            n_out += rp.process(batch, final=True)
            if batch and bar is not None:
                bar.update(len(batch))
            if bar is not None:
                bar.close()
            bag.add_metadata("ins_replay", {
                "input": str(src), **{k2: str(v) for k2, v in params.items()},
            })
        elapsed = time.perf_counter() - t0
    finally:
        reader.close()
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
          f"resets gap {c.resets_gap} / backwards {c.resets_backwards}; wrote {out_path}")
    if c.initialisations == 0:
        why = core.last_event or "no data"
        print(f"ins replay: warning: the navigation never initialised ({why})", file=sys.stderr)
    return 0
