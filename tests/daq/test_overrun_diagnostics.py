"""A buffer overrun of the NI card, end to end through ``daq_node``: the fake nidaqmx
(tests/daq/fake_nidaqmx.py, behind the public ``load_nidaqmx`` the node's source calls) raises
the driver's overrun error on one read; /diagnostics goes to WARN naming the overrun, with
``overruns: 1`` and the lost samples, and the published stamps skip exactly those samples
(the sample grid is kept across the restart)."""

from __future__ import annotations

import itertools
from typing import Any

import pytest
from fake_nidaqmx import FakeDevice, make_fake

from harness import RosHarness

RATE_HZ = 1000.0


def test_an_overrun_shows_on_diagnostics_and_in_the_stamps(
        ros: RosHarness, monkeypatch: pytest.MonkeyPatch) -> None:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import Imu

    import ins_daq_driver.nidaqmx_source as ni
    from ins_common.ros.qos import reliable
    from ins_daq_driver.daq_node import DaqNode

    dev = FakeDevice(overrun_at_read=100, overrun_gap_s=0.3)  # about 2 s in
    monkeypatch.setattr(ni, "load_nidaqmx", lambda: make_fake(dev))
    params = {"backend": "nidaqmx", "device": "Dev1", "rate_hz": RATE_HZ,
              "ni_read_period_s": 0.02, "diagnostics_period_s": 0.2}
    node = ros.add(DaqNode(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()]))
    obs = ros.node("overrun_observer")
    imus: list[int] = []
    diags: list[dict[str, Any]] = []

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            kv = {k.key: k.value for k in st.values}
            if st.hardware_id.startswith("nidaqmx:") and "overruns" in kv:
                diags.append({"level": st.level, "message": st.message, **kv})

    obs.create_subscription(Imu, "imu/data_raw",
                            lambda m: imus.append(m.header.stamp.sec * 10**9
                                                  + m.header.stamp.nanosec), reliable(5000))
    obs.create_subscription(DiagnosticArray, "/diagnostics", on_diag, reliable(50))

    def overrun_reported() -> bool:
        return any(d["overruns"] == "1" for d in diags) and len(imus) > 2500

    assert ros.spin_until(overrun_reported, 30.0), diags[-1:] or "no diagnostics"
    d = next(d for d in diags if d["overruns"] == "1")
    assert d["level"] == DiagnosticStatus.WARN and "1 overrun(s)" in d["message"]
    lost = int(d["dropped_samples"])
    assert lost > 0
    assert node.source.stats().overruns == 1
    # before the overrun: OK with 0 overruns (the figure is not stuck at any value)
    assert diags[0]["overruns"] == "0"
    # the stamps: on the 1 ms grid, one jump over the lost samples
    period = round(1e9 / RATE_HZ)
    steps = [b - a for a, b in itertools.pairwise(imus)]
    jumps = [s for s in steps if s != period]
    assert len(jumps) == 1 and jumps[0] % period == 0
    assert jumps[0] // period - 1 == node.source.stats().dropped_samples == lost
