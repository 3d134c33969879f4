"""``ins foxglove``: the graph's topics live in Foxglove, through the Foxglove SDK's WebSocket
server (``foxglove-sdk``), plus the cockpit's panels as a Foxglove layout.

:class:`FoxgloveBridge` finds the graph's topics (once a second), subscribes to each one with the
QoS its publishers offer (transient local for latched topics such as ``ins/datum``) and hands the
raw CDR bytes to a Foxglove channel with the ``ros2msg`` schema (the full concatenated message
definition, as in the bags: :func:`ins_bag.schema.message_definition`) — nothing is decoded or
re-encoded. Each callback also takes what is already queued (:func:`take_waiting`), so the
300 Hz topics cost one executor dispatch per batch. The SDK sends a channel's messages only to
the viewers subscribed to it.

Loopback by default (the Foxglove protocol has no authentication): another ``--host`` needs
``--allow-remote``. ``ins bringup --foxglove`` runs this beside the graph, ``ins play
--foxglove`` in the player's process. :func:`cockpit_layout` is the layout of
``config/cockpit_foxglove_layout.json`` (attitude plots, the map of the fixes, raw messages,
diagnostics); ``ins foxglove --write-layout FILE`` writes it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

__all__ = ["FoxgloveBridge", "add_arguments", "cockpit_layout", "run"]

DEFAULT_PORT = 8765


def cockpit_layout() -> Any:
    """The cockpit's panels as a Foxglove layout (``foxglove.layouts``)."""
    import foxglove.layouts as fl

    def series(path: str, label: str) -> Any:
        return fl.PlotSeries(value=path, label=label, timestamp_method="headerStamp")

    attitude = fl.PlotPanel(title="attitude (rad): bank α, pitch β, heading γ",
                            config=fl.PlotConfig(
        paths=[series("/ins/attitude.vector.x", "bank α"),
               series("/ins/attitude.vector.y", "pitch β"),
               series("/ins/attitude.vector.z", "heading γ")],
        show_legend=True, time_window_mode="sliding", following_view_width=60.0))
    position = fl.PlotPanel(title="position in odom (m)", config=fl.PlotConfig(
        paths=[series("/ins/odom.pose.pose.position.x", "east"),
               series("/ins/odom.pose.pose.position.y", "north"),
               series("/ins/odom.pose.pose.position.z", "up"),
               series("/sim/truth.pose.pose.position.x", "east (truth)"),
               series("/sim/truth.pose.pose.position.y", "north (truth)")],
        show_legend=True, time_window_mode="sliding", following_view_width=60.0))
    temperature = fl.PlotPanel(title="board temperature (°C)", config=fl.PlotConfig(
        paths=[series("/imu/temperature.temperature", "temperature")],
        time_window_mode="sliding", following_view_width=300.0))
    fixes = fl.MapPanel(title="fused position and GPS fixes", config=fl.MapConfig(
        follow_topic="/ins/fix", topic_colors={"/ins/fix": "#4fc3f7", "/gps/fix": "#ff9f43"},
        zoom_level=17.0))
    raw = fl.RawMessagesPanel(title="ins/odom", config=fl.RawMessagesConfig(
        topic_path="/ins/odom"))
    summary = fl.DiagnosticsSummaryPanel(title="diagnostics")
    detail = fl.DiagnosticsDetailPanel(title="diagnostic values")
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=1.2, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(content=attitude), fl.SplitItem(content=position),
            fl.SplitItem(proportion=0.6, content=temperature)])),
        fl.SplitItem(content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(content=fixes), fl.SplitItem(content=raw)])),
        fl.SplitItem(proportion=0.8, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(content=summary), fl.SplitItem(content=detail)])),
    ]))


class FoxgloveBridge:
    """Serves the topics of ``context``'s graph on a Foxglove WebSocket server."""

    def __init__(self, context: Any, host: str = "127.0.0.1", port: int = DEFAULT_PORT,
                 namespace: str = "") -> None:
        import foxglove
        from rclpy.node import Node

        from ins_common.errors import ConfigError

        self._fg = foxglove
        try:
            self.server = foxglove.start_server(name="ins", host=host, port=port)
        except RuntimeError as exc:  # FoxgloveError: e.g. the port is taken
            raise ConfigError(f"cannot serve Foxglove on {host}:{port}: "
                              f"{str(exc).removeprefix('FoxgloveError: ')}") from None
        self.node = Node("foxglove_bridge", context=context,
                         namespace="/" + namespace.strip("/") if namespace.strip("/") else "")
        self.port = int(self.server.port)
        self.channels: dict[str, Any] = {}
        self._subs: dict[str, Any] = {}
        self.refused: dict[str, str] = {}
        self.forwarded = 0
        self._discover()
        self.node.create_timer(1.0, self._discover)

    def _qos(self, topic: str) -> Any:
        from ins_common.ros.qos import best_effort, latched

        infos = self.node.get_publishers_info_by_topic(topic)
        if infos and all(int(i.qos_profile.durability) == 1 for i in infos):  # TRANSIENT_LOCAL
            return latched(10)
        return best_effort(100)

    def _discover(self) -> None:
        from ins_bag.rosmsg import message_class
        from ins_bag.schema import message_definition

        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.channels or topic in self.refused or not types:
                continue
            type_name = types[0]
            try:
                schema = self._fg.Schema(name=type_name, encoding="ros2msg",
                                         data=message_definition(type_name).encode())
                cls = message_class(type_name)
            except Exception as exc:  # a type this install cannot describe: say so, skip it
                self.refused[topic] = f"{type(exc).__name__}: {exc}"
                continue
            channel = self._fg.Channel(topic, message_encoding="cdr", schema=schema)
            self.channels[topic] = channel
            self._subs[topic] = self.node.create_subscription(
                cls, topic, self._callback(topic, channel), self._qos(topic), raw=True)

    def _callback(self, topic: str, channel: Any) -> Any:
        from ins_common.ros.take import take_waiting

        def forward(data: bytes) -> None:
            now = time.time_ns()
            channel.log(data, log_time=now)
            n = 1
            sub = self._subs.get(topic)
            while sub is not None and (more := take_waiting(sub)) is not None:
                channel.log(more, log_time=now)
                n += 1
            self.forwarded += n

        return forward

    def close(self) -> None:
        self.server.stop()
        self.node.destroy_node()


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1",
                   help="address of the Foxglove server (default 127.0.0.1; others need "
                        "--allow-remote: the protocol has no authentication)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"port (default {DEFAULT_PORT}, Foxglove's)")
    p.add_argument("--allow-remote", action="store_true", help="allow a non-loopback --host")
    p.add_argument("--namespace", default="", help="namespace of the graph (default /)")
    p.add_argument("--write-layout", type=Path, metavar="FILE",
                   help="write the cockpit's Foxglove layout to FILE and exit")


def run(args: argparse.Namespace) -> int:
    if args.write_layout is not None:
        import json

        text = json.dumps(json.loads(cockpit_layout().to_json()), indent=2, ensure_ascii=False)
        args.write_layout.write_text(text + "\n", encoding="utf-8")
        print(f"ins foxglove: wrote {args.write_layout}")
        return 0
    from rclpy.executors import SingleThreadedExecutor

    from ins_cockpit.server import check_bind
    from ins_common.ros.runner import (
        StopSignals,
        ros_context,
        shutdown_executor,
        spin_until_stopped,
    )

    check_bind(args.host, args.allow_remote)
    with StopSignals("ins foxglove", force_exit_s=10.0) as stop, \
            ros_context(["ins_foxglove"]) as context:
        bridge = FoxgloveBridge(context, args.host, args.port, args.namespace)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(bridge.node)
        print(f"ins foxglove: ws://{args.host}:{bridge.port} (open it in Foxglove: Open "
              "connection, Foxglove WebSocket; layout config/cockpit_foxglove_layout.json)",
              flush=True)
        try:
            spin_until_stopped(executor, stop)
        finally:
            shutdown_executor(executor)
            bridge.close()
        print(f"ins foxglove: forwarded {bridge.forwarded} messages on "
              f"{len(bridge.channels)} topics"
              + (f"; not served: {', '.join(sorted(bridge.refused))}" if bridge.refused else ""),
              flush=True)
    return 0
