"""``ins demo``: the main job on the simulated board and receiver, end to end.

Brings up the whole graph (:mod:`ins_bringup.bringup`: recorder, ``daq_node`` with
``backend: sim``, ``gps_node`` on a simulated u-blox behind a pseudo-terminal,
``strapdown_node``), shows progress while the navigation initialises and runs, stops everything
cleanly (also on Ctrl-C), and then reports from the recorded bag exactly as ``ins report``
does: the drift table in the style of the paper's Tables 4 and 5 against the simulated truth,
and a PNG of attitude, velocity, position and temperature against truth.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from ins_bringup import bringup, report
from ins_bringup.graph import Graph, NodeSpec, executable_path, stop_process_group
from ins_bringup.summary import drift_rows, format_comparison, format_table
from ins_common.config import config_path, load_node_params
from ins_common.errors import InsError
from ins_common.ros.runner import StopSignals
from ins_sim.trajectory import SCENARIOS

__all__ = ["add_arguments", "configuration_label", "run"]



def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="static_level", choices=SCENARIOS,
                   help="simulated scenario (default static_level: the paper's static test)")
    p.add_argument("--duration", type=float, default=65.0,
                   help="seconds of navigation after initialisation (default 65)")
    p.add_argument("--output", type=Path, default=Path("out/demo"),
                   help="directory for the bag, the plot and the logs (default out/demo)")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulation")
    p.add_argument("--no-replay", action="store_true",
                   help="skip the offline comparison of other configurations")
    p.add_argument("--no-cockpit", action="store_true",
                   help="do not start the live cockpit page (ins cockpit)")
    p.add_argument("--cockpit-port", type=int, default=8080,
                   help="port of the cockpit page on 127.0.0.1 (default 8080)")
    bringup.add_arguments(p, demo=True)


class _Progress:
    """Watches ``ins/odom`` from this process to show what the navigation is doing."""

    def __init__(self, init_s: float) -> None:
        import rclpy
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor

        from ins_common.ros.qos import reliable

        self._context = rclpy.context.Context()
        rclpy.init(context=self._context)
        self._node = rclpy.create_node("ins_demo_progress", context=self._context)
        self.init_s = init_s
        self.count = 0
        self.last: Any = None
        self._node.create_subscription(Odometry, "ins/odom", self._on_odom, reliable(50))
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_odom(self, msg: Any) -> None:
        self.count += 1
        self.last = msg.pose.pose.position

    def _spin(self) -> None:
        while self._context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.1)
            except Exception:
                break

    def line(self, elapsed: float, total: float) -> str:
        if self.last is None:
            state = ("initialising (keep still)" if elapsed < self.init_s + 2
                     else "waiting for ins/odom")
            return f"{elapsed:5.1f}/{total:.0f} s  {state}"
        p = self.last
        return (f"{elapsed:5.1f}/{total:.0f} s  navigating  "
                f"E {p.x:+9.2f}  N {p.y:+9.2f}  U {p.z:+8.2f} m  ({self.count} odom)")

    def close(self) -> None:
        self._node.destroy_node()
        self._context.try_shutdown()
        self._thread.join(timeout=2.0)


def run(args: argparse.Namespace) -> int:
    out: Path = args.output
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "run.mcap"
    for old in (bag, bag.with_suffix(".png")):
        old.unlink(missing_ok=True)
    args.record = bag
    opts = bringup.options_from_args(args)
    opts.log_dir = out / "logs"
    init_s = float(opts.params.get("strapdown_node", {}).get(
        "init_duration_s",
        load_node_params(config_path("ins_nav_core", "strapdown_node.yaml"))["init_duration_s"]))
    total = bringup.SIM_START_DELAY_S + init_s + args.duration
    print(f"ins demo: scenario {args.scenario}: {init_s:g} s initialisation at rest, then "
          f"{args.duration:g} s of navigation; recording {bag}", flush=True)
    # SIGINT (even when it arrived ignored), SIGTERM and SIGHUP stop the graph cleanly and keep
    # the bag; the report is still printed, the offline replays are skipped.
    stop = StopSignals("ins demo").install()
    try:
        return _run(args, opts, bag, init_s, total, stop)
    finally:
        stop.restore()


def _run(args: argparse.Namespace, opts: bringup.BringupOptions, bag: Path, init_s: float,
         total: float, stop: StopSignals) -> int:
    out: Path = args.output
    progress = _Progress(bringup.SIM_START_DELAY_S + init_s)
    tty = sys.stdout.isatty()
    try:
        with bringup.running_graph(opts, out, stop) as graph:
            print("  started: " + ", ".join(p.name for p in graph.procs), flush=True)
            if not args.no_cockpit:
                _start_cockpit(graph, args.cockpit_port, opts.namespace)
            t0 = time.monotonic()
            total += graph.start_delay_s - bringup.SIM_START_DELAY_S  # longer on a loaded machine
            last_print = -10.0
            while (elapsed := time.monotonic() - t0) < total + 1.0 and not stop.requested:
                dead = graph.wait_any_exit(0.5)
                if dead is not None:
                    raise InsError(f"{dead.name} exited with code {dead.popen.returncode}: "
                                   f"{graph.tail(dead, 3)}")
                if tty:
                    print("\r  " + progress.line(elapsed, total).ljust(90), end="", flush=True)
                elif elapsed - last_print >= 10.0:
                    print("  " + progress.line(elapsed, total), flush=True)
                    last_print = elapsed
            if stop.requested:
                print("\nins demo: interrupted; stopping the graph and keeping the bag",
                      flush=True)
    finally:
        progress.close()
    interrupted = stop.requested
    if tty:
        print()
    bad = bringup.unclean_exits(graph.exit_codes)
    if bad:
        print("ins demo: warning: not every process stopped cleanly (exit codes "
              + ", ".join(f"{k} {v}" for k, v in bad.items()) + ")", file=sys.stderr)
    rec = report.load_recording(bag)
    data = report.run_data(rec)
    if len(data.t_s) == 0:
        raise InsError(f"no navigation output was recorded; see the logs in {opts.log_dir}")
    print(f"ins demo: {len(data.t_s)} odometry messages over {data.t_s[-1]:.1f} s of navigation")
    truth = "the simulated truth" if rec.has_truth else "a board at rest"
    live_rows = drift_rows(data)
    label = configuration_label(args)
    print(format_table(live_rows, f"Drift of the live run against {truth} ({args.scenario}, "
                                  f"{label})"))
    if line := report.gps_comparison(rec):
        print(line)
    png = report.plot_recording(rec, bag.with_suffix(".png"),
                                title=f"ins demo: {args.scenario}")
    if not interrupted and not args.no_replay:
        runs = [(f"live: {label}", live_rows)]
        for label, name, sets in REPLAYS:
            out_bag = out / f"replay_{name}.mcap"
            if not _replay(bag, out_bag, sets, stop):
                print("ins demo: interrupted; offline comparison skipped", flush=True)
                return 0
            runs.append((f"replay: {label}",
                         drift_rows(report.run_data(report.load_recording(out_bag,
                                                                          truth_from=bag)))))
        print()
        print(format_comparison(runs, "The same run, other configurations (ins replay of the "
                                      "recorded IMU data), against the paper:"))
    print(f"\nbag:  {bag}\nplot: {png}\nlook again later with: ins report {bag}")
    return 0


def configuration_label(args: argparse.Namespace) -> str:
    """What the live run really ran: the defaults or the preset, every ``--param``, every
    ``--params-file``, and whether the GPS was left out."""
    if getattr(args, "preset", None):
        parts = [f"preset {args.preset}"]
    elif args.no_gps:
        parts = ["config/ defaults (ZUPT, NHC, innovation-gated righting)"]
    else:
        parts = ["config/ defaults (GPS filter, ZUPT, NHC)"]
    parts += list(getattr(args, "param", None) or [])
    parts += [f"params file {f}" for f in getattr(args, "params_file", None) or []]
    if args.no_gps:
        parts.append("no GPS")
    return ", ".join(parts)


# Configurations replayed offline over the recorded IMU data (label, file name, ins replay
# options). The paper's modes are the presets config/presets/paper_*.yaml (righting gated by
# | |f| - g | and |ω| only, no zero-velocity updates, GPS not fused).
REPLAYS: list[tuple[str, str, list[str]]] = [
    ("preset paper_unregulated (righting off)", "unregulated", ["--preset", "paper_unregulated"]),
    ("preset paper_regulated (righting on)", "regulated", ["--preset", "paper_regulated"]),
    ("defaults without GPS (ZUPT, NHC, innovation-gated righting)", "no_gps",
     ["--set", "gps_aiding=false"]),
]


def _replay(bag: Path, out_bag: Path, sets: list[str], stop: StopSignals) -> bool:
    """Run ``ins replay``; False when a stop was requested meanwhile (the child is stopped)."""
    cmd = [str(executable_path("ins_bringup", "ins")), "replay", str(bag), "-o", str(out_bag),
           "--overwrite", "--progress", "never"]
    cmd += sets
    with subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True, start_new_session=True) as child:
        stop.on_stop(lambda: _signal_group(child.pid))
        try:
            _, err = child.communicate(timeout=600)
        except subprocess.TimeoutExpired:
            stop_process_group(child)  # type: ignore[arg-type]
            raise InsError("ins replay did not finish within 600 s") from None
    if stop.requested:
        return False
    if child.returncode != 0:
        lines = err.strip().splitlines()
        raise InsError(f"ins replay failed: {lines[-1] if lines else child.returncode}")
    return True


def _start_cockpit(graph: Graph, port: int, namespace: str) -> None:
    """``ins cockpit`` beside the graph (stopped with it); skipped when the port is taken."""
    import socket

    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds
        try:
            s.bind(("127.0.0.1", port))
        except OSError as exc:
            print(f"  cockpit: not started: port {port}: {exc.strerror} (--cockpit-port)",
                  flush=True)
            return
    args = ("cockpit", "--port", str(port)) + (("--namespace", namespace) if namespace else ())
    graph.start(NodeSpec("ins_bringup", "ins", "cockpit", args=args, is_node=False))
    print(f"  cockpit: http://127.0.0.1:{port}/  (the live page; --no-cockpit to skip)",
          flush=True)


def _signal_group(pid: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pid, signal.SIGINT)
