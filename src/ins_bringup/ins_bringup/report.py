"""``ins report BAG.mcap``: the drift table and a plot for any recorded run.

Reads the navigation output (``ins/odom``, ``ins/attitude``), the board temperature
(``imu/temperature``), GPS fixes (``gps/fix``) and, for simulated runs, the truth
(``sim/truth``, nav_msgs/Odometry in ``odom``) from an MCAP bag; prints the table of
:mod:`ins_bringup.summary` and writes a PNG with attitude, velocity, position and temperature
against truth. Without truth, the run is compared with a board at rest (the paper's static test).
The topics are found under any namespace (``/robot1/ins/odom``; the namespace of ``ins/odom``
preferred for the others) or named with ``--odom-topic``, ``--attitude-topic``,
``--temperature-topic``, ``--gps-topic``, ``--truth-topic``.
"""

from __future__ import annotations

import argparse
import math
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ins_bringup.summary import RunData, drift_rows, format_table
from ins_common.errors import InsError

__all__ = ["Recording", "add_arguments", "load_recording", "plot_recording", "run"]

Array = NDArray[np.float64]
TOPICS = ("ins/odom", "ins/attitude", "imu/temperature", "gps/fix", "sim/truth")
TOPIC_TYPES = {"ins/odom": "nav_msgs/msg/Odometry",
               "ins/attitude": "geometry_msgs/msg/Vector3Stamped",
               "imu/temperature": "sensor_msgs/msg/Temperature",
               "gps/fix": "sensor_msgs/msg/NavSatFix", "sim/truth": "nav_msgs/msg/Odometry"}
TOPIC_OPTIONS = {"ins/odom": "--odom-topic", "ins/attitude": "--attitude-topic",
                 "imu/temperature": "--temperature-topic", "gps/fix": "--gps-topic",
                 "sim/truth": "--truth-topic"}


@dataclass
class _Series:
    t: list[float] = field(default_factory=list)
    v: list[tuple[float, ...]] = field(default_factory=list)

    def arrays(self) -> tuple[Array, Array]:
        if not self.t:
            return np.zeros(0), np.zeros((0, 0))
        order = np.argsort(np.asarray(self.t), kind="stable")
        return np.asarray(self.t)[order], np.asarray(self.v, dtype=np.float64)[order]


@dataclass(frozen=True)
class Recording:
    """Time series of one run, times in seconds on the stamp clock."""

    odom_t: Array
    pos_n: Array
    vel_n: Array
    att_t: Array
    euler: Array
    temp_t: Array
    temp_c: Array
    gps_t: Array
    gps_llh: Array
    truth_t: Array
    truth_pos_n: Array
    truth_vel_n: Array
    truth_quat: Array
    initial_heading_rad: float = math.pi / 2

    @property
    def has_truth(self) -> bool:
        return len(self.truth_t) > 1


def _quat_rotate(q: Array, v: Array) -> Array:
    """Rotate vectors (N,3) by unit quaternions (N,4: x, y, z, w as in geometry_msgs)."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    u = np.stack([x, y, z], axis=1)
    t = 2.0 * np.cross(u, v)
    return v + w[:, None] * t + np.cross(u, t)


def quat_to_paper_euler(q: Array, initial_heading_rad: float) -> Array:
    """geometry_msgs quaternions (x, y, z, w; body→ENU) to paper (α, β, γ)."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    phi = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    psi = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    gamma = (psi - initial_heading_rad + math.pi) % (2 * math.pi) - math.pi
    return np.stack([phi, -theta, gamma], axis=1)


def _stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)


def load_recording(path: Path, initial_heading_deg: float = 90.0,
                   truth_from: Path | None = None,
                   topics: dict[str, str] | None = None) -> Recording:
    """Read the topics of :data:`TOPICS` from an MCAP bag (an unreadable bag is an error).

    ``truth_from``: another bag to take ``sim/truth``, ``imu/temperature`` and ``gps/fix`` from
    (e.g. the input of ``ins replay``, whose output holds only the navigation topics).
    ``topics``: the bag's topic for some of :data:`TOPICS` (the rest are found by name).
    """
    from mcap.exceptions import McapError
    from mcap_ros2.reader import read_ros2_messages

    from ins_bag.reader import BagReader

    for p in (path, truth_from):
        if p is not None and not p.is_file():
            raise InsError(f"no such bag: {p}")
    series = {t: _Series() for t in TOPICS}
    quats = _Series()
    truth_quats = _Series()
    nav_topics = ("ins/odom", "ins/attitude")
    sources: list[tuple[Path, tuple[str, ...]]] = [(path, TOPICS)]
    if truth_from is not None:
        sources = [(path, nav_topics),
                   (truth_from, tuple(t for t in TOPICS if t not in nav_topics))]
    for src, names in sources:
        with BagReader(src) as reader:  # not an MCAP file, a cut header: the reader's one line
            chosen = _choose(reader.topic_types(), names, topics or {}, str(src))
        try:
            _read_topics(read_ros2_messages, src, chosen, series, quats, truth_quats)
        except (McapError, OSError, ValueError, KeyError, struct.error, EOFError) as exc:
            raise InsError(f"cannot read {src}: {exc or type(exc).__name__} (not an MCAP bag, "
                           "or cut short: ins recover BAG -o FIXED.mcap)") from None
    return _recording(series, quats, truth_quats, initial_heading_deg)


def _choose(types: dict[str, str], names: tuple[str, ...], wanted: dict[str, str],
            what: str) -> dict[str, str]:
    """The bag's topic → the name of :data:`TOPICS` it gives (``graph_topics.find_topic``)."""
    from ins_bag.graph_topics import find_topic, namespace_of

    res: dict[str, str] = {}
    ns: str | None = None
    for name in names:
        t = find_topic(types, name, wanted=wanted.get(name), option=TOPIC_OPTIONS[name],
                       msgtype=TOPIC_TYPES[name], namespace=ns, what=what)
        if t is not None:
            res[t] = name
            ns = namespace_of(t, name) if ns is None else ns
    return res


def _read_topics(read: Any, path: Path, chosen: dict[str, str], series: dict[str, _Series],
                 quats: _Series, truth_quats: _Series) -> None:
    if not chosen:
        return
    for m in read(str(path), topics=list(chosen)):
        topic = chosen[m.channel.topic]
        msg = m.ros_msg
        t = _stamp(msg)
        if topic in ("ins/odom", "sim/truth"):
            p, o = msg.pose.pose.position, msg.pose.pose.orientation
            lin = msg.twist.twist.linear
            series[topic].t.append(t)
            series[topic].v.append((p.x, p.y, p.z, lin.x, lin.y, lin.z))
            (quats if topic == "ins/odom" else truth_quats).t.append(t)
            (quats if topic == "ins/odom" else truth_quats).v.append((o.x, o.y, o.z, o.w))
        elif topic == "ins/attitude":
            series[topic].t.append(t)
            series[topic].v.append((msg.vector.x, msg.vector.y, msg.vector.z))
        elif topic == "imu/temperature":
            series[topic].t.append(t)
            series[topic].v.append((msg.temperature,))
        elif (topic == "gps/fix" and msg.status.status >= 0
              and math.isfinite(msg.latitude)):
            series[topic].t.append(t)
            series[topic].v.append((msg.latitude, msg.longitude, msg.altitude))


def _recording(series: dict[str, _Series], quats: _Series, truth_quats: _Series,
               initial_heading_deg: float) -> Recording:
    def vec(name: str, cols: int) -> tuple[Array, Array]:
        t, v = series[name].arrays()
        return t, (v if len(t) else np.zeros((0, cols)))

    odom_t, odom = vec("ins/odom", 6)
    _, q = quats.arrays()
    truth_t, truth = vec("sim/truth", 6)
    _, tq = truth_quats.arrays()
    att_t, att = vec("ins/attitude", 3)
    temp_t, temp = vec("imu/temperature", 1)
    gps_t, gps = vec("gps/fix", 3)
    # Twists are in base_link (REP-105): rotate them into odom for comparison.
    vel_n = _quat_rotate(q, odom[:, 3:6]) if len(odom_t) else np.zeros((0, 3))
    truth_vel = _quat_rotate(tq, truth[:, 3:6]) if len(truth_t) else np.zeros((0, 3))
    return Recording(
        odom_t=odom_t, pos_n=odom[:, 0:3], vel_n=vel_n,
        att_t=att_t, euler=att,
        temp_t=temp_t, temp_c=temp[:, 0] if len(temp_t) else np.zeros(0),
        gps_t=gps_t, gps_llh=gps,
        truth_t=truth_t, truth_pos_n=truth[:, 0:3], truth_vel_n=truth_vel,
        truth_quat=tq if len(truth_t) else np.zeros((0, 4)),
        initial_heading_rad=math.radians(initial_heading_deg),
    )


def _interp(t_new: Array, t: Array, v: Array) -> Array:
    return np.stack([np.interp(t_new, t, v[:, i]) for i in range(v.shape[1])], axis=1)


def run_data(rec: Recording, label: str = "") -> RunData:
    """Navigation output with truth interpolated at its stamps (RunData of the summary)."""
    if len(rec.odom_t) == 0:
        return RunData(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
                       label=label)
    t0 = rec.odom_t[0]
    euler = (_interp(rec.odom_t, rec.att_t, np.unwrap(rec.euler, axis=0))
             if len(rec.att_t) else np.zeros((len(rec.odom_t), 3)))
    truth: dict[str, Array | None] = {"p": None, "v": None, "e": None}
    if rec.has_truth:
        teul = np.unwrap(quat_to_paper_euler(rec.truth_quat, rec.initial_heading_rad), axis=0)
        truth = {"p": _interp(rec.odom_t, rec.truth_t, rec.truth_pos_n),
                 "v": _interp(rec.odom_t, rec.truth_t, rec.truth_vel_n),
                 "e": _interp(rec.odom_t, rec.truth_t, teul)}
    return RunData(rec.odom_t - t0, rec.pos_n, rec.vel_n, euler,
                   truth["p"], truth["v"], truth["e"], label=label)


def _gps_origin(rec: Recording) -> tuple[float, float, float]:
    """The navigation's origin is where it initialised: the mean of the fixes taken before its
    first output (as the filter's datum: the fixes of the initialisation window)."""
    t0 = rec.odom_t[0]
    before = rec.gps_llh[rec.gps_t <= t0] if np.any(rec.gps_t <= t0) else rec.gps_llh[:1]
    mean = before.mean(axis=0)
    return float(mean[0]), float(mean[1]), float(mean[2])


def gps_comparison(rec: Recording) -> str:
    """Fused solution and raw GPS fixes against the truth (a simulated run with GPS): the
    horizontal RMS at the fixes' stamps, and the fused error at the end of the longest gap of
    more than 3 s between fixes (an outage). Empty without truth or GPS."""
    if not rec.has_truth or len(rec.gps_t) < 2 or len(rec.odom_t) < 2:
        return ""
    from ins_sim.geodesy import geodetic_to_enu

    t0, t1 = rec.odom_t[0], rec.odom_t[-1]
    sel = (rec.gps_t >= t0) & (rec.gps_t <= t1)
    if sel.sum() < 2:
        return ""
    gt = rec.gps_t[sel]
    enu = np.asarray(geodetic_to_enu(rec.gps_llh[sel, 0], rec.gps_llh[sel, 1],
                                     rec.gps_llh[sel, 2], _gps_origin(rec)))
    truth = _interp(gt, rec.truth_t, rec.truth_pos_n)
    fused = _interp(gt, rec.odom_t, rec.pos_n)
    raw_rms = float(np.sqrt(np.mean(np.sum((enu[:, :2] - truth[:, :2]) ** 2, axis=1))))
    fused_rms = float(np.sqrt(np.mean(np.sum((fused[:, :2] - truth[:, :2]) ** 2, axis=1))))
    line = (f"GPS against the truth (horizontal RMS at the {len(gt)} fixes): fused "
            f"{fused_rms:.2f} m, raw fixes {raw_rms:.2f} m")
    gaps = np.diff(gt)
    if len(gaps) and gaps.max() > 3.0:
        k = int(np.argmax(gaps))
        t_end = gt[k + 1] - 1e-3
        p = _interp(np.array([t_end]), rec.odom_t, rec.pos_n)[0]
        tp = _interp(np.array([t_end]), rec.truth_t, rec.truth_pos_n)[0]
        line += (f"; outage of {gaps[k]:.0f} s from {gt[k] - t0:.0f} s: fused error "
                 f"{float(np.hypot(*(p[:2] - tp[:2]))):.1f} m at its end")
    return line


def plot_recording(rec: Recording, path: Path, title: str = "") -> Path:
    """Attitude, velocity, position and temperature against truth, as one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = run_data(rec)
    t0 = rec.odom_t[0] if len(rec.odom_t) else 0.0
    fig, axes = plt.subplots(4, 1, figsize=(10, 12), sharex=True)
    colors = ("tab:red", "tab:green", "tab:blue")
    panels = [
        (axes[0], np.degrees(data.euler_rad),
         None if data.truth_euler_rad is None else np.degrees(data.truth_euler_rad),
         ("bank α", "pitch β", "heading γ"), "attitude [°]"),
        (axes[1], data.vel_n_m_s, data.truth_vel_n_m_s, ("v E", "v N", "v U"), "velocity [m/s]"),
        (axes[2], data.pos_n_m, data.truth_pos_n_m, ("E", "N", "U"), "position [m]"),
    ]
    for ax, est, truth, names, ylabel in panels:
        for i, (name, c) in enumerate(zip(names, colors, strict=True)):
            if len(data.t_s):
                ax.plot(data.t_s, est[:, i], color=c, label=f"{name} INS")
            if truth is not None:
                ax.plot(data.t_s, truth[:, i], color=c, ls="--", lw=1.0, label=f"{name} truth")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(ncol=3, fontsize=8, loc="upper left")
    if len(rec.gps_t) > 1 and len(data.t_s):
        from ins_sim.geodesy import geodetic_to_enu

        enu = np.asarray(geodetic_to_enu(rec.gps_llh[:, 0], rec.gps_llh[:, 1],
                                         rec.gps_llh[:, 2], _gps_origin(rec)))
        for i, c in enumerate(colors[:2]):
            axes[2].plot(rec.gps_t - t0, enu[:, i], "o", ms=2.5, color=c, alpha=0.6,
                         label=f"{'EN'[i]} GPS")
        axes[2].legend(ncol=4, fontsize=8, loc="upper left")
    if len(rec.temp_t):
        axes[3].plot(rec.temp_t - t0, rec.temp_c, color="tab:orange", lw=0.5, alpha=0.35,
                     label="samples (12-bit steps)")
        n = max(1, round(len(rec.temp_t) / max(rec.temp_t[-1] - rec.temp_t[0], 1e-9)))
        if len(rec.temp_c) > n:
            mean = np.convolve(rec.temp_c, np.ones(n) / n, mode="valid")
            axes[3].plot(rec.temp_t[n - 1:] - t0, mean, color="tab:orange", label="1 s mean")
        axes[3].legend(fontsize=8, loc="upper left")
    axes[3].set_ylabel("board temperature [°C]")
    axes[3].set_xlabel("time since start of navigation [s]")
    axes[3].grid(True, alpha=0.3)
    fig.suptitle(title or "INS run")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", type=Path, help="recorded run (MCAP)")
    p.add_argument("-o", "--plot", type=Path, default=None,
                   help="PNG to write (default: next to the bag, BAG.png)")
    p.add_argument("--initial-heading-deg", type=float, default=90.0,
                   help="the strapdown node's initial_heading_deg of the run (default 90)")
    for name in TOPICS:
        p.add_argument(TOPIC_OPTIONS[name], dest=_dest(name), default=None,
                       help=f"{TOPIC_TYPES[name]} topic (default: {name} in any namespace)")


def _dest(name: str) -> str:
    return TOPIC_OPTIONS[name].lstrip("-").replace("-", "_")


def _check_writable(path: Path) -> None:
    """An output that cannot be written fails before any work (one line)."""
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise InsError(f"cannot write the plot to {path}: it is a directory")
    if not parent.is_dir():
        raise InsError(f"cannot write the plot to {path}: no directory {parent}")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InsError(f"cannot write the plot to {path}: permission denied")


def run(args: argparse.Namespace) -> int:
    plot_path: Path = args.plot or args.bag.with_suffix(".png")
    _check_writable(plot_path)
    wanted = {n: getattr(args, _dest(n)) for n in TOPICS if getattr(args, _dest(n), None)}
    rec = load_recording(args.bag, args.initial_heading_deg, topics=wanted)
    if len(rec.odom_t) == 0:
        raise InsError(f"{args.bag} has no ins/odom messages: record the strapdown node's "
                       "output, or run: ins replay BAG -o OUT.mcap")
    data = run_data(rec)
    truth = "simulated truth" if rec.has_truth else "a board at rest (no truth in the bag)"
    print(format_table(drift_rows(data), f"Drift of {args.bag.name} against {truth}"))
    if line := gps_comparison(rec):
        print(line)
    try:
        png = plot_recording(rec, plot_path, title=args.bag.name)
    except OSError as exc:
        raise InsError(f"cannot write the plot to {plot_path}: {exc.strerror or exc}") from None
    print(f"plot: {png}")
    return 0
