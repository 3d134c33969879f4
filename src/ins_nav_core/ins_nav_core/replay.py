"""``ins replay IN.mcap -o OUT.mcap [--params FILE.yaml] [--set NAME=VALUE …]``.

Runs the navigation core offline over the recorded ``imu/data_raw`` and ``imu/temperature`` as
fast as the machine allows and writes what the live ``strapdown_node`` would publish for the
same input — ``ins/odom``, ``imu/data``, ``ins/attitude`` — built by the node's own conversion
functions and stamped with the input stamps (log time = the input sample's log time). Parameters:
the node's defaults (``config/strapdown_node.yaml``), then a ROS parameter file (``--params``),
then ``--set`` overrides, each validated like the node validates them.

Bag I/O uses :mod:`ins_bag` (reader and crash-safe writer). Messages are processed in log-time
order, as the live node receives them.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import yaml
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, Temperature

from ins_bag.qos import OfferedQos
from ins_bag.reader import BagReader
from ins_bag.writer import BagWriter
from ins_common.config import config_path, load_node_params
from ins_common.errors import ConfigError, InsError
from ins_common.ros.params import validate_value
from ins_nav_core.strapdown_node import (
    PACKAGE,
    PARAMS,
    build_core,
    to_attitude,
    to_imu,
    to_odometry,
)

__all__ = ["add_arguments", "load_params", "run"]

IMU_TOPICS = ("/imu/data_raw", "imu/data_raw")
TEMP_TOPICS = ("/imu/temperature", "imu/temperature")
OUT_TOPICS = {
    "/ins/odom": "nav_msgs/msg/Odometry",
    "/imu/data": "sensor_msgs/msg/Imu",
    "/ins/attitude": "geometry_msgs/msg/Vector3Stamped",
}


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
        total = sum(reader.message_counts().get(t, 0) for t in topics)
        show = args.progress == "always" or (
            args.progress == "auto" and total > 200_000 and sys.stderr.isatty())
        qos = [OfferedQos(depth=int(params["queue_depth"]))]
        n_in = n_out = 0
        t0 = time.perf_counter()
        with BagWriter(out_path, compression=args.compression, overwrite=args.overwrite,
                       fsync=False) as bag:
            for topic, msgtype in OUT_TOPICS.items():
                bag.add_channel(topic, msgtype, qos)
            bar: Any = None
            if show:
                from tqdm import tqdm

                bar = tqdm(total=total, unit="msg", file=sys.stderr, mininterval=0.5)
            imu_frame = "imu_link"
            k = 0
            for m in reader.messages(topics):
                n_in += 1
                if bar is not None and n_in % 4096 == 0:
                    bar.update(4096)
                if m.topic == imu_topic:
                    msg = deserialize_message(m.data, Imu)
                    st = msg.header.stamp
                    a, w = msg.linear_acceleration, msg.angular_velocity
                    out = core.add_imu(st.sec * 1_000_000_000 + st.nanosec,
                                       a.x, a.y, a.z, w.x, w.y, w.z)
                    if msg.header.frame_id:
                        imu_frame = msg.header.frame_id
                    if out is None:
                        continue
                    k += 1
                    if k % every:
                        continue
                    lt = m.log_time_ns
                    bag.write("/ins/odom", serialize_message(to_odometry(out)), lt)
                    bag.write("/imu/data", serialize_message(to_imu(out, imu_frame)), lt)
                    bag.write("/ins/attitude", serialize_message(to_attitude(out)), lt)
                    n_out += 1
                else:
                    tm = deserialize_message(m.data, Temperature)
                    st = tm.header.stamp
                    core.add_temperature(st.sec * 1_000_000_000 + st.nanosec,
                                         float(tm.temperature))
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
    print(f"ins replay: {c.samples} IMU samples, {n_in - c.samples} temperature samples -> "
          f"{n_out} solutions in {elapsed:.2f} s ({rate:,.0f} samples/s); "
          f"initialisations {c.initialisations}, refused {c.init_failures}, "
          f"rejected non-finite {c.rejected_nonfinite}, duplicate {c.rejected_duplicate}, "
          f"resets gap {c.resets_gap} / backwards {c.resets_backwards}; wrote {out_path}")
    if c.initialisations == 0:
        why = core.last_event or "no data"
        print(f"ins replay: warning: the navigation never initialised ({why})", file=sys.stderr)
    return 0
