"""Schema text for every type the project uses, checked against the installed definition files
and, independently, against the RIHS01 type hash the message package ships."""

from __future__ import annotations

import importlib
from typing import Any

import pytest
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.msg import get_types_from_msg

from ins_bag.errors import SchemaNotFoundError
from ins_bag.schema import (
    DELIMITER,
    find_definition_file,
    has_header,
    message_definition,
    normalize_type,
    type_hash,
)

PROJECT_TYPES = [
    "sensor_msgs/msg/Imu", "sensor_msgs/msg/Temperature", "sensor_msgs/msg/NavSatFix",
    "nav_msgs/msg/Odometry", "geometry_msgs/msg/Vector3Stamped",
    "geometry_msgs/msg/TwistWithCovarianceStamped", "sensor_msgs/msg/TimeReference",
    "diagnostic_msgs/msg/DiagnosticArray", "rosgraph_msgs/msg/Clock",
]


def _closure(type_name: str) -> set[str]:
    """Nested message types of a type, from the generated Python classes (independent of the
    .msg text parsing under test)."""
    pkg, _, name = type_name.split("/")
    cls: Any = getattr(importlib.import_module(f"{pkg}.msg"), name)
    out: set[str] = set()
    for ftype in cls.get_fields_and_field_types().values():
        base = ftype.split("[")[0].removeprefix("sequence<").rstrip(">").split(",")[0]
        if "/" in base:
            short = base
            if short not in out:
                out.add(short)
                p, n = short.split("/")
                out |= _closure(f"{p}/msg/{n}")
    return out


@pytest.mark.parametrize("type_name", PROJECT_TYPES)
def test_schema_sections_are_the_definition_files(type_name: str) -> None:
    text = message_definition(type_name)
    sections = text.split("\n" + DELIMITER)
    root_file = find_definition_file(type_name).read_text(encoding="utf-8")
    assert sections[0] == root_file
    names = []
    for section in sections[1:]:
        header, body = section.split("\n", 1)
        assert header.startswith("MSG: ")
        dep = header.removeprefix("MSG: ")
        names.append(dep)
        assert body == find_definition_file(dep).read_text(encoding="utf-8"), dep
    assert len(names) == len(set(names)), "a dependency was emitted twice"
    assert set(names) == _closure(type_name)


@pytest.mark.parametrize("type_name", PROJECT_TYPES)
def test_schema_parses_to_the_type_with_the_packaged_hash(type_name: str) -> None:
    types = get_types_from_msg(message_definition(type_name), type_name)
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    expected = type_hash(type_name)
    assert expected.startswith("RIHS01_")
    assert store.hash_rihs01(type_name) == expected


def test_imu_dependency_order_is_rosbag2s() -> None:
    text = message_definition("sensor_msgs/Imu")
    order = [line.removeprefix("MSG: ") for line in text.splitlines() if line.startswith("MSG: ")]
    # sorted per definition, depth first, each once
    assert order == ["geometry_msgs/Quaternion", "geometry_msgs/Vector3", "std_msgs/Header",
                     "builtin_interfaces/Time"]


def test_header_detection() -> None:
    assert has_header("sensor_msgs/msg/Imu")
    assert has_header("nav_msgs/msg/Odometry")
    assert not has_header("rosgraph_msgs/msg/Clock")
    assert not has_header("sensor_msgs/msg/NavSatStatus")


def test_unknown_type_is_a_clear_error() -> None:
    with pytest.raises(SchemaNotFoundError, match="no installed definition"):
        message_definition("nonexistent_msgs/msg/Foo")
    with pytest.raises(SchemaNotFoundError, match="not understood"):
        normalize_type("Imu")
