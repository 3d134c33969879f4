"""One diagnostics naming scheme, ``<node name>: <part>`` with the node's fully qualified name,
and a hardware_id on every status: renamed and namespaced instances never collide."""

from __future__ import annotations

from typing import Any

import pytest


@pytest.mark.integration
def test_renamed_and_namespaced_nodes_have_their_own_status_names(procs: Any, ros: Any) -> None:
    from diagnostic_msgs.msg import DiagnosticArray

    from ins_common.ros.qos import reliable

    seen: dict[str, str] = {}
    node = ros.node("diag_names_peer")
    node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: seen.update({s.name: s.hardware_id for s in m.status}), reliable(100))
    fast = ["-p", "diagnostics_period_s:=0.2"]
    procs.start("ins_daq_driver", "daq_node",
                ["--ros-args", "-r", "__ns:=/robot1", "-p", "rate_hz:=100.0",
                 "-p", "diagnostics_period_s:=0.2"], name="daq1")
    procs.start("ins_daq_driver", "daq_node",
                ["--ros-args", "-r", "__ns:=/robot2", "-r", "__node:=board_b",
                 "-p", "rate_hz:=100.0", "-p", "diagnostics_period_s:=0.2"], name="daq2")
    procs.start("ins_gps_bridge", "gps_node",
                ["--ros-args", "-r", "__ns:=/robot1", "-r", "__node:=gnss",
                 "-p", "port:=/dev/ins-test-no-such-port"], name="gps")
    procs.start("ins_nav_core", "strapdown_node",
                ["--ros-args", "-r", "__ns:=/robot2", "-r", "__node:=nav", *fast], name="nav")
    want = {"robot1/daq_node: acquisition", "robot2/board_b: acquisition",
            "robot1/gnss: receiver", "robot2/nav: navigation"}
    assert ros.spin_until(lambda: want <= set(seen), 60.0), sorted(seen)
    assert seen["robot1/daq_node: acquisition"].startswith("sim:")
    assert seen["robot1/gnss: receiver"] == "gps:/dev/ins-test-no-such-port"
    assert seen["robot2/nav: navigation"] == "strapdown:imu_link"
    assert all(hw for name, hw in seen.items() if name in want)
