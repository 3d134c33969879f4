"""``ins record`` option parsing and the bring-up's pre-declaration flags (no ROS graph)."""

from __future__ import annotations

import argparse

import pytest

from ins_bag.graph_topics import GRAPH_TOPICS, record_type_args
from ins_bag.recorder import add_arguments, metadata_from_yaml_text, record_options
from ins_bag.rosmsg import message_class
from ins_common.errors import ConfigError


def _parse(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_arguments(p)
    return p.parse_args(["-o", "x.mcap", *argv])


def test_type_and_latched_flags() -> None:
    o = record_options(_parse("--type", "imu/data_raw=sensor_msgs/Imu",
                        "--type", "/imu/board_calibration=std_msgs/msg/String",
                        "--latched", "imu/board_calibration"))
    assert o.types == {"/imu/data_raw": "sensor_msgs/msg/Imu",
                       "/imu/board_calibration": "std_msgs/msg/String"}
    assert o.latched == ["/imu/board_calibration"]
    assert o.all_topics  # pre-declaring is not a selection: still --all by default
    # a pre-declared topic is recorded whatever the selection says
    o2 = record_options(_parse("/gps/fix", "--exclude", "imu", "--type",
                         "/imu/data_raw=sensor_msgs/msg/Imu"))
    assert o2.selects("/imu/data_raw") and not o2.selects("/imu/temperature")


@pytest.mark.parametrize("argv, match", [
    (("--type", "/imu/data_raw"), "TOPIC=MSGTYPE"),
    (("--type", "/imu/data_raw=Imu"), "not understood"),
    (("--latched", "/imu/board_calibration"), "also give --type"),
    (("--param-timeout", "0"), "--param-timeout"),
])
def test_bad_flags_are_one_line_errors(argv: tuple[str, ...], match: str) -> None:
    with pytest.raises(ConfigError, match=match) as e:
        record_options(_parse(*argv))
    assert "\n" not in str(e.value)


def test_bringup_flags_cover_the_contract_topics_with_installed_types() -> None:
    args = record_type_args("")
    types = dict(a.split("=", 1) for a in args[1::2] if "=" in a)
    assert set(types) == {t if t.startswith("/") else "/" + t for t in GRAPH_TOPICS}
    for msgtype in types.values():
        message_class(msgtype)  # importable: the recorder can subscribe at start
    assert args[-2:] == ["--latched", "/imu/board_calibration"]
    ns = record_type_args("/robot1/")
    assert "/robot1/imu/data_raw=sensor_msgs/msg/Imu" in ns
    assert "/diagnostics=diagnostic_msgs/msg/DiagnosticArray" in ns  # absolute stays absolute
    o = record_options(_parse(*args))
    assert o.latched == ["/imu/board_calibration"] and len(o.types) == len(GRAPH_TOPICS)


def test_calibration_text_as_metadata() -> None:
    text = "board_id: eth2000\nadxl210:\n  gain: 2.2\n"
    md = metadata_from_yaml_text(text)
    assert md == {"board_id": "eth2000", "adxl210.gain": "2.2", "_yaml": text}
    assert metadata_from_yaml_text("not: [yaml") == {"_yaml": "not: [yaml"}
