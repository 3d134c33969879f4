"""``ins replay``'s command line: its options, the parameters it runs with (the node's defaults,
a preset, a parameter file, ``--set``) and the choice of the bag's input topics (pure; no
rclpy). :mod:`ins_nav_core.replay` runs it."""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from typing import Any

import yaml

from ins_bag.graph_topics import find_topic, namespace_of
from ins_common.config import config_path, load_node_params
from ins_common.errors import ConfigError, InsError
from ins_common.params import validate_value
from ins_nav_core.params import PACKAGE, PARAMS, PRESETS, preset_path

__all__ = ["IMU_TYPE", "InputTopics", "add_arguments", "choose_topics", "load_params"]

IMU_TYPE = "sensor_msgs/msg/Imu"


@dataclass(frozen=True)
class InputTopics:
    """The bag's topics the replay reads (None: not in the bag) and the output namespace."""

    imu: str
    temperature: str | None
    fix: str | None
    vel: str | None
    namespace: str  # "" or "/robot1"

    def out(self, name: str) -> str:
        return f"{self.namespace}/{name}"

    def read(self) -> list[str]:
        return [t for t in (self.imu, self.temperature, self.fix, self.vel) if t]


def choose_topics(types: dict[str, str], args: argparse.Namespace, what: str) -> InputTopics:
    """The input topics: named by the options, else the graph's under any namespace (one
    match; the IMU's namespace preferred), else the bag's only sensor_msgs/Imu for the IMU."""
    imu = find_topic(types, "imu/data_raw", wanted=getattr(args, "imu_topic", None),
                     option="--imu-topic", msgtype=IMU_TYPE, what=what)
    if imu is None:
        imus = sorted(t for t, ty in types.items() if ty == IMU_TYPE)
        if len(imus) != 1:
            listed = f" (IMU topics: {', '.join(imus)})" if imus else (
                f" (topics: {', '.join(sorted(types)) or 'none'})")
            raise InsError(f"{what} has no imu/data_raw topic{listed}: name one with "
                           "--imu-topic")
        imu = imus[0]
        print(f"ins replay: no imu/data_raw; reading {imu}, the bag's only {IMU_TYPE}",
              file=sys.stderr)
    ns = namespace_of(imu, "imu/data_raw") if imu.endswith("imu/data_raw") else \
        namespace_of(imu, "imu/" + imu.rsplit("/", 1)[-1])
    temp = find_topic(types, "imu/temperature", wanted=getattr(args, "temperature_topic", None),
                      option="--temperature-topic", msgtype="sensor_msgs/msg/Temperature",
                      namespace=ns, what=what)
    fix = find_topic(types, "gps/fix", wanted=getattr(args, "gps_topic", None),
                     option="--gps-topic", msgtype="sensor_msgs/msg/NavSatFix", namespace=ns,
                     what=what)
    vel = find_topic(types, "gps/vel", wanted=getattr(args, "gps_vel_topic", None),
                     option="--gps-vel-topic",
                     msgtype="geometry_msgs/msg/TwistWithCovarianceStamped", namespace=ns,
                     what=what)
    return InputTopics(imu, temp, fix, vel, ns)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", help="input MCAP bag with imu/data_raw (and imu/temperature)")
    parser.add_argument("--imu-topic", help="IMU input, sensor_msgs/Imu (default: imu/data_raw "
                        "in any namespace, else the bag's only Imu topic)")
    parser.add_argument("--temperature-topic",
                        help="board temperature, sensor_msgs/Temperature (default: "
                             "imu/temperature in the IMU's namespace or any)")
    parser.add_argument("--gps-topic", help="GPS fixes, sensor_msgs/NavSatFix (default: gps/fix "
                        "in the IMU's namespace or any)")
    parser.add_argument("--gps-vel-topic", help="GPS velocity, TwistWithCovarianceStamped "
                        "(default: gps/vel in the IMU's namespace or any)")
    parser.add_argument("-o", "--output", required=True, help="output MCAP bag")
    parser.add_argument("--preset", choices=PRESETS,
                        help="a named configuration (config/presets/), applied before --params")
    parser.add_argument("--params", help="ROS parameter file (/**: ros__parameters: ...)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override one strapdown_node parameter (repeatable)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output")
    parser.add_argument("--compression", default="zstd", choices=("none", "lz4", "zstd"))
    parser.add_argument("--progress", choices=("auto", "always", "never"), default="auto",
                        help="progress bar on stderr (auto: long bags on a terminal)")


def load_params(params_file: str | None, sets: list[str],
                preset: str | None = None) -> dict[str, Any]:
    """The node's defaults, then the ``preset``, then ``params_file``, then ``NAME=VALUE``
    overrides, validated."""
    specs = {p.name: p for p in PARAMS}
    values: dict[str, Any] = dict(load_node_params(config_path(PACKAGE, "strapdown_node.yaml")))
    files = ([str(preset_path(preset))] if preset else []) + ([params_file] if params_file else [])
    for path in files:
        extra = load_node_params(path)
        unknown = sorted(set(extra) - set(specs))
        if unknown:
            raise ConfigError(f"{path}: unknown strapdown_node parameters: "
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
