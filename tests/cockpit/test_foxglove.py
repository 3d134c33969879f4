"""Foxglove live: ``ins foxglove`` serves the graph's topics over the Foxglove WebSocket
protocol (Foxglove SDK) with their ros2msg schemas, the bytes as published; the layout file in
config/ is the one the code builds; a taken port is one line."""

from __future__ import annotations

import asyncio
import json
import math
import re
import struct
import time
from typing import Any

import aiohttp
import pytest
from cockpit_fixtures import FakeGraph
from rclpy.serialization import deserialize_message

from harness import ProcessManager, repo_root

pytestmark = pytest.mark.integration


def _start(procs: ProcessManager, *args: str) -> tuple[Any, int]:
    proc = procs.start("ins_bringup", "ins", ["foxglove", "--port", "0", *args], name="foxglove")
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        m = re.search(r"ws://127\.0\.0\.1:(\d+)", proc.output())
        if m:
            return proc, int(m.group(1))
        assert proc.running(), proc.output()
        time.sleep(0.05)
    raise AssertionError(proc.output())


async def _first_message(port: int, topic: str) -> tuple[dict[str, Any], bytes]:
    async with aiohttp.ClientSession() as s, \
            s.ws_connect(f"ws://127.0.0.1:{port}", protocols=["foxglove.sdk.v1"]) as w:
        channels: dict[str, dict[str, Any]] = {}
        deadline = time.monotonic() + 30
        while topic not in channels:
            assert time.monotonic() < deadline, f"{topic} not advertised: {sorted(channels)}"
            msg = await w.receive(timeout=30)
            if msg.type == aiohttp.WSMsgType.TEXT:
                data = json.loads(msg.data)
                if data.get("op") == "advertise":
                    channels.update({c["topic"]: c for c in data["channels"]})
        subscribe = json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 7, "channelId": channels[topic]["id"]}]})
        await w.send_str(subscribe)
        while True:
            msg = await w.receive(timeout=30)
            if msg.type == aiohttp.WSMsgType.TEXT and "Unknown channel ID" in msg.data:
                # foxglove-sdk 0.30.3 sends a channel's advertise before the channel is known
                # to the client's session: a subscribe within about 0.1 ms of it is refused
                # with this status (1 run in ~10 under load). A client subscribes again.
                assert time.monotonic() < deadline, msg.data
                await asyncio.sleep(0.1)
                await w.send_str(subscribe)
                continue
            if msg.type == aiohttp.WSMsgType.BINARY and msg.data[0] == 1:  # message data
                sub_id, _t_ns = struct.unpack_from("<IQ", msg.data, 1)
                assert sub_id == 7
                return channels[topic], bytes(msg.data[13:])


def test_foxglove_serves_the_graphs_topics(procs: ProcessManager, fake_graph: FakeGraph) -> None:
    from geometry_msgs.msg import Vector3Stamped

    fake_graph.bank_deg = 20.0
    _, port = _start(procs)
    channel, payload = asyncio.run(_first_message(port, "/ins/attitude"))
    assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
    assert channel["schemaName"] == "geometry_msgs/msg/Vector3Stamped"
    assert "Vector3 vector" in channel["schema"]
    assert "MSG: std_msgs/Header" in channel["schema"]  # the full concatenated definition
    msg = deserialize_message(payload, Vector3Stamped)
    assert math.degrees(msg.vector.x) == pytest.approx(20.0)
    # a second server on the same port: one line, non-zero
    second = procs.start("ins_bringup", "ins", ["foxglove", "--port", str(port)], name="fg2")
    assert second.popen.wait(timeout=60) != 0
    lines = second.output().strip().splitlines()
    assert len(lines) == 1 and "cannot serve Foxglove" in lines[0], lines


def test_layout_file_is_the_built_layout(tmp_path: Any) -> None:
    from ins_cockpit.foxglove_live import cockpit_layout

    built = json.loads(cockpit_layout().to_json())
    stored = json.loads((repo_root() / "config" / "cockpit_foxglove_layout.json").read_text())
    assert stored == built, ("regenerate: ins foxglove --write-layout "
                             "config/cockpit_foxglove_layout.json")
    text = json.dumps(stored)
    for needle in ('"panelType": "Plot"', '"panelType": "Map"', '/ins/attitude.vector.x',
                   '/gps/fix', '"panelType": "RawMessages"', '"panelType": "DiagnosticsSummary"'):
        assert needle in text, needle
