"""``ins bringup``: the whole graph — recorder, ``daq_node``, ``gps_node``, ``strapdown_node`` —
as separate processes with parameters from ``config/``, on the simulated board and receiver or
on hardware, stopped cleanly (bag closed, no orphans) on Ctrl-C or after ``--duration``.

Simulation (default): ``daq_node`` with ``backend: sim`` and a simulated u-blox receiver on a
pseudo-terminal, read by ``gps_node`` through its real serial code path. Hardware
(``--hardware``): ``backend: nidaqmx`` and the serial port given with ``--port``.

Node names and the namespace can be overridden (``--namespace``, ``--name daq_node=imu0``), as
can any parameter (``--param strapdown_node.mechanisation=quaternion``) or whole parameter files
(``--params-file strapdown_node=FILE.yaml``). On a machine with a full ROS 2 install,
``ros2 launch ins_bringup ins.launch.py`` starts the same graph.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ins_bringup.graph import Graph, NodeProcess, NodeSpec
from ins_common.config import config_path
from ins_common.errors import ConfigError, InsError
from ins_sim.trajectory import SCENARIOS, make_trajectory

__all__ = [
    "BringupOptions",
    "add_arguments",
    "graph_specs",
    "options_from_args",
    "run",
    "running_graph",
    "sim_receiver",
]

#: Least delay from starting the sources (once the subscribers are up) to simulated t = 0, s;
#: on a loaded machine twice what the subscribers took to start plus DISCOVERY_S (the
#: subscribers must also have matched daq_node's publishers: that took 1.7 s once at load 12),
#: at most MAX_START_DELAY_S.
SIM_START_DELAY_S = 3.0
DISCOVERY_S = 2.0
MAX_START_DELAY_S = 20.0

NODES = {
    "daq_node": ("ins_daq_driver", "daq_node", "daq_node.yaml"),
    "gps_node": ("ins_gps_bridge", "gps_node", "gps_node.yaml"),
    "strapdown_node": ("ins_nav_core", "strapdown_node", "strapdown_node.yaml"),
}


@dataclass
class BringupOptions:
    hardware: bool = False
    scenario: str = "static_level"
    seed: int = 0
    gps: bool = True
    port: str | None = None  # hardware serial port (sim: the simulated receiver's pty)
    baud: int | None = None
    namespace: str = ""
    names: dict[str, str] = field(default_factory=dict)
    params: dict[str, dict[str, str]] = field(default_factory=dict)
    params_files: dict[str, list[Path]] = field(default_factory=dict)
    record: Path | None = None
    record_args: list[str] = field(default_factory=list)
    log_dir: Path | None = None
    gps_outages: tuple[tuple[float, float], ...] = ()  # simulated receiver silent (sim time, s)


def _node_spec(key: str, opts: BringupOptions, fixed: dict[str, str]) -> NodeSpec:
    package, exe, cfg = NODES[key]
    overrides = {**fixed, **opts.params.get(key, {})}
    return NodeSpec(
        package, exe, opts.names.get(key, key), namespace=opts.namespace,
        params_files=(config_path(package, cfg), *opts.params_files.get(key, [])),
        overrides=overrides,
    )


def graph_specs(opts: BringupOptions, gps_port: str | None,
                sim_start_time_s: float = 0.0) -> list[NodeSpec]:
    """Specs in start order: recorder first (so it stops last and keeps everything).

    ``sim_start_time_s``: ROS time of simulated t = 0 for the simulated board (0: its start).
    """
    specs: list[NodeSpec] = []
    if opts.record is not None:
        from ins_bag.graph_topics import record_type_args  # subscribe before data flows

        args = ["record", "-o", str(opts.record), *record_type_args(opts.namespace),
                *opts.record_args]
        specs.append(NodeSpec("ins_bringup", "ins", "recorder", args=tuple(args), is_node=False))
    # daq_node holds its first sample until strapdown_node and the recorder have matched
    # imu/data_raw (what it publishes before a match never reaches them)
    daq: dict[str, str] = {"backend": "nidaqmx" if opts.hardware else "sim",
                           "wait_for_subscribers": str(1 + (opts.record is not None))}
    if not opts.hardware:
        daq.update({"sim_scenario": opts.scenario, "sim_seed": str(opts.seed)})
        if sim_start_time_s > 0.0:
            daq["sim_start_time_s"] = repr(float(sim_start_time_s))
    specs.append(_node_spec("daq_node", opts, daq))
    if opts.gps and gps_port is not None:
        gps = {"port": gps_port}
        if opts.baud is not None:
            gps["baud"] = str(opts.baud)
        specs.append(_node_spec("gps_node", opts, gps))
    specs.append(_node_spec("strapdown_node", opts, {}))
    return specs


@contextlib.contextmanager
def sim_receiver(opts: BringupOptions, link: Path, start_time_s: float) -> Iterator[str | None]:
    """The simulated receiver on a pty for the scenario (or nothing on hardware / no GPS).

    Its simulated time 0 is the wall-clock instant ``start_time_s`` (the ROS time at which the
    simulated board starts too), and its UTC starts there, so both simulators share one
    timeline and the receiver's time agrees with the stamps.
    """
    if opts.hardware or not opts.gps:
        yield opts.port
        return
    from ins_gps_bridge.sim_receiver import SimReceiverConfig, start_sim_receiver

    traj = make_trajectory(opts.scenario)
    t0_monotonic = time.monotonic() + (start_time_s - time.time())
    config = SimReceiverConfig(seed=opts.seed,
                               start_utc=datetime.fromtimestamp(start_time_s, UTC),
                               outages=opts.gps_outages)
    rx, path = start_sim_receiver(traj, link=link, config=config, t0_monotonic=t0_monotonic)
    try:
        yield path
    finally:
        rx.close()


#: Lines the subscribers print once they are subscribed; the sample clock starts after both.
READY_LINES = {"ins": "ins record: recording to", "strapdown_node": "strapdown_node: mechanisation"}
#: How long the bring-up waits for them before it starts the sources anyway (with a warning), s.
READY_TIMEOUT_S = 60.0
#: The executables that produce the data (started once the subscribers are ready).
SOURCES = ("daq_node", "gps_node")


def _wait_ready(graph: Graph, procs: Sequence[NodeProcess], stop: Any,
                timeout_s: float = READY_TIMEOUT_S) -> None:
    """Wait until every process of ``procs`` has printed its ready line (``READY_LINES``).

    A process that exits is an error (one line with its last output); one that is not ready
    within ``timeout_s`` gets a warning and the bring-up goes on."""
    waiting = [p for p in procs if p.spec.executable in READY_LINES]
    deadline = time.monotonic() + timeout_s
    while waiting and time.monotonic() < deadline and not (stop is not None and stop.requested):
        for p in list(waiting):
            if not p.alive():
                raise InsError(f"{p.name} exited with code {p.popen.returncode}: "
                               f"{graph.tail(p, 3)}")
            if READY_LINES[p.spec.executable] in graph.tail(p, 50):
                waiting.remove(p)
        if waiting:
            time.sleep(0.05)
    if waiting and not (stop is not None and stop.requested):
        print(f"ins: warning: {', '.join(p.name for p in waiting)} not ready after "
              f"{timeout_s:g} s; starting the sources anyway (their first data may be missing)",
              file=sys.stderr, flush=True)


@contextlib.contextmanager
def running_graph(opts: BringupOptions, work_dir: Path, stop: Any = None) -> Iterator[Graph]:
    """Start everything; on exit stop the nodes in reverse order and the simulated receiver.

    Order: first the subscribers — the recorder and ``strapdown_node`` — and only once both
    say they are subscribed (``READY_LINES``) the sources: the simulated receiver and
    ``gps_node``, and ``daq_node``, whose simulated t = 0 is ``SIM_START_DELAY_S`` after that
    moment. So the bag and the navigation both start at the first sample (a recorder that
    came up late on a loaded machine lost the first second of the drive demo's IMU data).
    ``stop`` (with ``.requested``, e.g. :class:`StopSignals`) cuts the wait short.
    """
    work_dir.mkdir(parents=True, exist_ok=True)
    graph = Graph(log_dir=opts.log_dir or work_dir / "logs")
    try:
        t_launch = time.monotonic()
        first = [graph.start(spec) for spec in graph_specs(opts, None)
                 if spec.executable not in SOURCES]
        _wait_ready(graph, first, stop)
        if stop is not None and stop.requested:
            yield graph  # stopped while starting: no sources
            return
        # Simulated t = 0 a moment from now, once daq_node is up (ROS time is wall time here):
        # daq_node loads about what the subscribers loaded, so the time they took says how
        # loaded the machine is; a daq_node later than t = 0 publishes its backlog at once,
        # possibly before the subscribers have matched it.
        startup_s = time.monotonic() - t_launch
        graph.start_delay_s = min(MAX_START_DELAY_S,
                                  max(SIM_START_DELAY_S, 2.0 * startup_s + DISCOVERY_S))
        start_time_s = 0.0 if opts.hardware else time.time() + graph.start_delay_s
        graph.data_start = time.monotonic() + (0.0 if opts.hardware else graph.start_delay_s)
        with sim_receiver(opts, work_dir / "gps_pty", start_time_s) as port:
            for spec in graph_specs(opts, port, start_time_s):
                if spec.executable in SOURCES:
                    graph.start(spec)
            yield graph
    finally:
        codes = graph.stop_all()
        bad = unclean_exits(codes)
        if bad:
            print(f"ins: processes that did not stop cleanly (exit codes): {bad}",
                  file=sys.stderr)


def unclean_exits(codes: dict[str, int]) -> dict[str, int]:
    """The processes that did not stop cleanly (exit code other than 0; -SIGINT means a node
    stopped before its handlers were installed, which is clean too)."""
    return {k: v for k, v in codes.items() if v not in (0, -signal.SIGINT)}


def _pairs(values: Sequence[str], what: str) -> list[tuple[str, str]]:
    out = []
    for v in values:
        key, sep, rest = v.partition("=")
        if not sep or not key or not rest:
            raise ConfigError(f"{what} must look like KEY=VALUE, got {v!r}")
        out.append((key, rest))
    return out


def add_arguments(p: argparse.ArgumentParser, demo: bool = False) -> None:
    if not demo:
        p.add_argument("--hardware", action="store_true",
                       help="NI-DAQmx card and a real serial GPS instead of the simulation")
        p.add_argument("--port", help="GPS serial port (hardware), e.g. /dev/ttyACM0")
        p.add_argument("--baud", type=int, help="GPS serial speed (default from config)")
        p.add_argument("--record", type=Path, help="record all topics to this MCAP bag")
        p.add_argument("--duration", type=float, default=None,
                       help="stop after this many seconds of data, counted from the first "
                            "sample (start-up not included; default: run until Ctrl-C)")
        p.add_argument("--scenario", default="static_level", choices=SCENARIOS,
                       help="simulated scenario (default static_level)")
        p.add_argument("--seed", type=int, default=0, help="seed of the simulation")
        p.add_argument("--work-dir", type=Path, default=Path("out/bringup"),
                       help="logs and the simulated receiver's pty link (default out/bringup)")
        p.add_argument("--foxglove", action="store_true",
                       help="also serve the graph's topics to Foxglove (ins foxglove)")
        p.add_argument("--foxglove-port", type=int, default=8765,
                       help="port of the Foxglove server on 127.0.0.1 (default 8765)")
    p.add_argument("--no-gps", action="store_true", help="start without gps_node")
    p.add_argument("--gps-outage", action="append", default=[], metavar="START:END",
                   help="simulated receiver silent from START to END s of simulated time "
                        "(repeatable), e.g. 60:90")
    p.add_argument("--namespace", default="", help="namespace of all nodes")
    p.add_argument("--name", action="append", default=[], metavar="NODE=NAME",
                   help="rename a node, e.g. daq_node=imu0 (repeatable)")
    p.add_argument("--param", action="append", default=[], metavar="NODE.NAME=VALUE",
                   help="override a parameter, e.g. strapdown_node.mechanisation=quaternion")
    p.add_argument("--params-file", action="append", default=[], metavar="NODE=FILE",
                   help="extra parameter file for a node (applied after config/)")
    p.add_argument("--preset", choices=("paper_regulated", "paper_unregulated", "paper"),
                   help="strapdown_node in one of the paper's modes (config/presets/NAME.yaml; "
                        "applied before --params-file)")


def options_from_args(args: argparse.Namespace) -> BringupOptions:
    opts = BringupOptions(
        hardware=getattr(args, "hardware", False), scenario=args.scenario, seed=args.seed,
        gps=not args.no_gps, port=getattr(args, "port", None), baud=getattr(args, "baud", None),
        namespace=args.namespace, record=getattr(args, "record", None),
    )
    for node, name in _pairs(args.name, "--name"):
        if node not in NODES:
            raise ConfigError(f"--name: unknown node {node!r}; one of {', '.join(NODES)}")
        opts.names[node] = name
    for key, value in _pairs(args.param, "--param"):
        node, dot, pname = key.partition(".")
        if node not in NODES or not dot or not pname:
            raise ConfigError(f"--param must look like NODE.NAME=VALUE with NODE one of "
                              f"{', '.join(NODES)}, got {key!r}")
        opts.params.setdefault(node, {})[pname] = value
    if getattr(args, "preset", None):
        from ins_nav_core.params import preset_path

        opts.params_files.setdefault("strapdown_node", []).append(preset_path(args.preset))
    _add_params_files(opts, args.params_file)
    if opts.hardware and opts.gps and not opts.port:
        raise ConfigError("--hardware needs --port PATH for the GPS receiver (or --no-gps)")
    outages = _gps_outages(getattr(args, "gps_outage", None) or [])
    if outages and (opts.hardware or not opts.gps):
        raise ConfigError("--gps-outage is for the simulated receiver (not with --hardware or "
                          "--no-gps)")
    opts.gps_outages = outages
    return opts


def _add_params_files(opts: BringupOptions, given: list[str]) -> None:
    """``--params-file NODE=FILE``: checked now (one line), applied after config/."""
    for node, path in _pairs(given, "--params-file"):
        if node not in NODES:
            raise ConfigError(f"--params-file: unknown node {node!r}")
        if not Path(path).is_file():
            raise ConfigError(f"--params-file: no such file {path}")
        from ins_common.ros.runner import check_ros_args

        check_ros_args(["--ros-args", "--params-file", path])  # not YAML: one line, now
        opts.params_files.setdefault(node, []).append(Path(path))


def _gps_outages(texts: list[str]) -> tuple[tuple[float, float], ...]:
    """``--gps-outage START:END`` (s of simulated time, 0 <= START < END)."""
    outages = []
    for text in texts:
        a, sep, b = text.partition(":")
        try:
            start, end = float(a), float(b)
        except ValueError:
            start = end = -1.0
        if not sep or not 0.0 <= start < end:
            raise ConfigError(f"--gps-outage expects START:END in seconds with 0 <= START < END, "
                              f"got {text!r}")
        outages.append((start, end))
    return tuple(outages)


def run(args: argparse.Namespace) -> int:
    from ins_common.ros.runner import StopSignals

    opts = options_from_args(args)
    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f"--duration must be > 0, got {args.duration}")
    mode = "hardware" if opts.hardware else f"simulation ({opts.scenario})"
    # SIGINT (even when it arrived ignored), SIGTERM and SIGHUP stop the graph in order.
    with StopSignals("ins bringup") as stop, running_graph(opts, args.work_dir, stop) as graph:
        if args.foxglove:  # the Foxglove server beside the graph (ins_cockpit.foxglove_live)
            ns = ("--namespace", opts.namespace) if opts.namespace else ()
            graph.start(NodeSpec("ins_bringup", "ins", "foxglove", is_node=False,
                                 args=("foxglove", "--port", str(args.foxglove_port), *ns)))
        print(f"ins bringup: {mode}; " + ", ".join(p.name for p in graph.procs)
              + f"; logs in {graph.log_dir}; Ctrl-C stops", flush=True)
        # --duration counts from the first sample (simulated t = 0, start_delay_s after the
        # sources' start; on hardware the sources' start), however long the start-up took.
        end = None if args.duration is None else graph.data_start + args.duration
        while not stop.requested:
            if end is not None and time.monotonic() >= end:
                break
            dead = graph.wait_any_exit(0.2)
            if dead is not None:
                raise InsError(f"{dead.name} exited with code {dead.popen.returncode}: "
                               f"{graph.tail(dead, 3)}")
        if stop.requested:
            print("\nins bringup: stopping", flush=True)
    bad = unclean_exits(graph.exit_codes)
    if bad:
        raise InsError("not every process stopped cleanly (exit codes "
                       + ", ".join(f"{k} {v}" for k, v in bad.items())
                       + (f"); {opts.record} may need ins recover" if opts.record else ")"))
    if opts.record is not None:
        print(f"ins bringup: recorded {opts.record}")
    return 0
