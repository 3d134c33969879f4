"""``ins demo``: the whole graph on the simulated board, with a summary at the end.

Starts ``daq_node`` (``backend: sim``) and ``strapdown_node`` as separate processes with their
parameters from ``config/``, watches ``ins/odom`` from this process while showing progress,
stops everything cleanly (also on Ctrl-C) and prints the drift table of the run in the style of
the paper's Tables 4 and 5.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from ins_bringup.graph import Graph, NodeSpec, override_text
from ins_bringup.summary import RunData, drift_rows, format_table
from ins_common.config import config_path
from ins_common.errors import InsError
from ins_sim.trajectory import SCENARIOS

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="static_level", choices=SCENARIOS,
                   help="simulated scenario (default: static_level)")
    p.add_argument("--duration", type=float, default=70.0,
                   help="seconds of navigation after the initialisation window (default 70)")
    p.add_argument("--output", type=Path, default=Path("out/demo"),
                   help="directory for logs, the bag and the plot (default out/demo)")
    p.add_argument("--rate-hz", type=float, default=300.0, help="IMU sample rate (default 300)")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated board")
    p.add_argument("--mechanisation", choices=("euler", "quaternion"), default=None,
                   help="override the strapdown mechanisation")


class _Observer:
    """An in-process node that collects ``ins/odom`` and ``ins/attitude`` for the summary."""

    def __init__(self) -> None:
        import rclpy
        from geometry_msgs.msg import Vector3Stamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor

        from ins_common.ros.qos import reliable

        self._context = rclpy.context.Context()
        rclpy.init(context=self._context)
        self.node = rclpy.create_node("ins_demo_observer", context=self._context)
        self.odom: list[tuple[float, tuple[float, ...], tuple[float, ...]]] = []
        self.att: list[tuple[float, tuple[float, float, float]]] = []
        self._lock = threading.Lock()
        self.node.create_subscription(Odometry, "ins/odom", self._on_odom, reliable(1000))
        self.node.create_subscription(Vector3Stamped, "ins/attitude", self._on_att,
                                      reliable(1000))
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.1)
            except Exception:
                break

    @staticmethod
    def _t(stamp: object) -> float:
        return float(stamp.sec) + 1e-9 * float(stamp.nanosec)  # type: ignore[attr-defined]

    def _on_odom(self, msg: object) -> None:
        p = msg.pose.pose.position  # type: ignore[attr-defined]
        v = msg.twist.twist.linear  # type: ignore[attr-defined]
        with self._lock:
            self.odom.append((self._t(msg.header.stamp), (p.x, p.y, p.z),  # type: ignore[attr-defined]
                              (v.x, v.y, v.z)))

    def _on_att(self, msg: object) -> None:
        v = msg.vector  # type: ignore[attr-defined]
        with self._lock:
            self.att.append((self._t(msg.header.stamp), (v.x, v.y, v.z)))  # type: ignore[attr-defined]

    def latest(self) -> tuple[int, tuple[float, ...] | None]:
        with self._lock:
            return len(self.odom), (self.odom[-1][1] if self.odom else None)

    def run_data(self) -> RunData:
        with self._lock:
            odom, att = list(self.odom), list(self.att)
        if not odom or not att:
            return RunData(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
        t_odom = np.array([o[0] for o in odom])
        t_att = np.array([a[0] for a in att])
        eul = np.array([a[1] for a in att])
        # Attitude is published with the odometry; align by nearest stamp.
        idx = np.clip(np.searchsorted(t_att, t_odom), 0, len(t_att) - 1)
        return RunData(
            t_s=t_odom - t_odom[0],
            pos_n_m=np.array([o[1] for o in odom]),
            vel_n_m_s=np.array([o[2] for o in odom]),
            euler_rad=eul[idx],
        )

    def close(self) -> None:
        self.node.destroy_node()
        self._context.try_shutdown()
        self._thread.join(timeout=2.0)


def run(args: argparse.Namespace) -> int:
    out: Path = args.output
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    nav_cfg = config_path("ins_nav_core", "strapdown_node.yaml")
    daq_cfg = config_path("ins_daq_driver", "daq_node.yaml")
    init_s = 5.0
    nav_overrides = {"init_duration_s": override_text(init_s)}
    if args.mechanisation:
        nav_overrides["mechanisation"] = args.mechanisation
    specs = [
        NodeSpec("ins_daq_driver", "daq_node", "daq_node", params_files=(daq_cfg,),
                 overrides={"backend": "sim", "sim_scenario": args.scenario,
                            "sim_seed": str(args.seed), "rate_hz": override_text(args.rate_hz)}),
        NodeSpec("ins_nav_core", "strapdown_node", "strapdown_node", params_files=(nav_cfg,),
                 overrides=nav_overrides),
    ]
    total_s = init_s + args.duration
    print(f"ins demo: scenario {args.scenario}, {args.rate_hz:g} Hz, {init_s:g} s "
          f"initialisation + {args.duration:g} s navigation; logs in {out / 'logs'}",
          flush=True)
    observer = _Observer()
    graph = Graph(log_dir=out / "logs")
    interrupted = False
    try:
        for spec in specs:
            graph.start(spec)
        t0 = time.monotonic()
        while (elapsed := time.monotonic() - t0) < total_s + 1.0:
            dead = graph.wait_any_exit(1.0)
            if dead is not None:
                raise InsError(f"{dead.name} exited with code {dead.popen.returncode}: "
                               f"{graph.tail(dead, 3)}")
            n, pos = observer.latest()
            state = "initialising" if n == 0 else "navigating"
            where = ("" if pos is None else
                     f"  pos E {pos[0]:+8.2f} N {pos[1]:+8.2f} U {pos[2]:+8.2f} m")
            if sys.stdout.isatty():
                print(f"\r  {elapsed:5.1f}/{total_s:.0f} s  {state:12s}{where}   ", end="",
                      flush=True)
            elif int(elapsed) % 10 == 0:
                print(f"  {elapsed:5.1f}/{total_s:.0f} s  {state}{where}", flush=True)
    except KeyboardInterrupt:
        interrupted = True
        print("\nins demo: interrupted, stopping the graph", flush=True)
    finally:
        codes = graph.stop_all()
        run_data = observer.run_data()
        observer.close()
    if sys.stdout.isatty():
        print()
    bad = {k: v for k, v in codes.items() if v not in (0, -2)}
    if bad:
        print(f"ins demo: processes did not stop cleanly: {bad}", file=sys.stderr)
    n = len(run_data.t_s)
    print(f"ins demo: {n} odometry messages over "
          f"{run_data.t_s[-1] if n else 0.0:.1f} s of navigation")
    rows = drift_rows(run_data)
    print(format_table(rows, f"Drift against the simulated truth ({args.scenario}, at rest)"))
    if n:
        p = run_data.pos_n_m[-1]
        print(f"final position E {p[0]:+.2f} N {p[1]:+.2f} U {p[2]:+.2f} m, "
              f"attitude (bank, pitch, heading) "
              + ", ".join(f"{math.degrees(a):+.2f}°" for a in run_data.euler_rad[-1]))
    return 130 if interrupted else (0 if n and not bad else 1)
