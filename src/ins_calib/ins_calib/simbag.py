"""Simulated recordings written offline: the simulated board (``ins_daq_driver.sim_source``)
on an ``ins_sim`` scenario, straight into a bag as fast as the machine allows (pure; no rclpy).

The bag has what ``daq_node`` records (``/imu/data_raw``, ``/imu/temperature`` one per sample,
``/imu/board_calibration`` with the board file's text), stamped on the sample clock
``t0 + n / rate``, so ``ins calibrate``/``ins allan`` (and ``ins replay``) read it like a
recording of the node. The CDR messages are built with numpy from a fixed layout (XCDR1 little
endian, fields aligned to their size from the end of the 4-byte encapsulation header);
``tests/calib`` checks them against ``rclpy.serialization``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ins_bag.qos import OfferedQos
from ins_bag.writer import BagWriter
from ins_calib.recording import Recording

__all__ = ["SimRecording", "encode_imu", "encode_string", "encode_temperature", "simulate",
           "to_recording", "write_bag"]

Array = NDArray[np.float64]
T0_NS = 1_760_000_000_000_000_000  # stamp of sample 0 (any fixed epoch)


def _header_dtype_fields(frame_id: str) -> tuple[list[tuple[str, str]], int]:
    """Header fields and the byte length up to the end of the frame id string."""
    fid = frame_id.encode() + b"\x00"
    return [("enc", "V4"), ("sec", "<i4"), ("nanosec", "<u4"), ("fid_len", "<u4"),
            ("fid", f"V{len(fid)}")], 16 + len(fid)


def _pad_to(fields: list[tuple[str, str]], used: int, align: int) -> int:
    pad = (-(used - 4)) % align
    if pad:
        fields.append((f"_pad{used}", f"V{pad}"))
    return used + pad


def _imu_dtype(frame_id: str) -> np.dtype[np.void]:
    fields, used = _header_dtype_fields(frame_id)
    used = _pad_to(fields, used, 8)
    fields += [("orientation", "(4,)<f8"), ("orientation_covariance", "(9,)<f8"),
               ("angular_velocity", "(3,)<f8"), ("angular_velocity_covariance", "(9,)<f8"),
               ("linear_acceleration", "(3,)<f8"),
               ("linear_acceleration_covariance", "(9,)<f8")]
    return np.dtype(fields)


def _temperature_dtype(frame_id: str) -> np.dtype[np.void]:
    fields, used = _header_dtype_fields(frame_id)
    used = _pad_to(fields, used, 8)
    fields += [("temperature", "<f8"), ("variance", "<f8")]
    return np.dtype(fields)


def _fill_header(rec: NDArray[np.void], t_ns: NDArray[np.int64], frame_id: str) -> None:
    fid = frame_id.encode() + b"\x00"
    rec["enc"] = np.void(b"\x00\x01\x00\x00")
    sec, nsec = np.divmod(t_ns, 1_000_000_000)
    rec["sec"] = sec
    rec["nanosec"] = nsec
    rec["fid_len"] = len(fid)
    rec["fid"] = np.void(fid)


def _split(rec: NDArray[np.void]) -> list[bytes]:
    b = rec.tobytes()
    n = rec.dtype.itemsize
    return [b[i:i + n] for i in range(0, len(b), n)]


def encode_imu(t_ns: NDArray[np.int64], accel_b_m_s2: Array, rate_b_rad_s: Array,
               frame_id: str = "imu_link", accel_var: float = 0.0025,
               rate_var: float = 2.5e-5) -> list[bytes]:
    """``sensor_msgs/Imu`` CDR of ``imu/data_raw`` (no orientation: covariance[0] = −1)."""
    rec = np.zeros(len(t_ns), dtype=_imu_dtype(frame_id))
    _fill_header(rec, t_ns, frame_id)
    rec["orientation_covariance"][:, 0] = -1.0
    rec["angular_velocity"] = rate_b_rad_s
    rec["linear_acceleration"] = accel_b_m_s2
    for k in (0, 4, 8):
        rec["angular_velocity_covariance"][:, k] = rate_var
        rec["linear_acceleration_covariance"][:, k] = accel_var
    return _split(rec)


def encode_temperature(t_ns: NDArray[np.int64], temp_c: Array, frame_id: str = "imu_link",
                       variance: float = 0.01) -> list[bytes]:
    rec = np.zeros(len(t_ns), dtype=_temperature_dtype(frame_id))
    _fill_header(rec, t_ns, frame_id)
    rec["temperature"] = temp_c
    rec["variance"] = variance
    return _split(rec)


def encode_string(text: str) -> bytes:
    raw = text.encode() + b"\x00"
    return b"\x00\x01\x00\x00" + len(raw).to_bytes(4, "little") + raw


@dataclass(frozen=True)
class SimRecording:
    """What the simulated board produced (imu_link SI) and the board object (its truth)."""

    t_ns: NDArray[np.int64]
    accel_b_m_s2: Array
    rate_b_rad_s: Array
    temp_c: Array
    board_text: str
    sim: Any  # ins_daq_driver.sim_source.SimBoard (per-seed truth: turn_on_bias, …)


def simulate(
    scenario: str, duration_s: float, rate_hz: float = 100.0, seed: int = 0,
    board: Any = None, temperature: Any = None, quantise: bool = True,
    min_internal_rate_hz: float = 2000.0, block_s: float = 60.0,
    traj_opts: dict[str, Any] | None = None,
) -> SimRecording:
    """Run the simulated board over ``duration_s`` of ``scenario`` (blocks of ``block_s``)."""
    from ins_common.config import config_path
    from ins_daq_driver.board import Board, load_board
    from ins_daq_driver.sim_source import SimBoard
    from ins_daq_driver.source import sample_stamps_ns
    from ins_sim.trajectory import make_trajectory

    b: Board = board if board is not None else load_board(
        config_path("ins_daq_driver", "board_eth2000.yaml"))
    traj = make_trajectory(scenario, **(traj_opts or {}))
    sim = SimBoard(b, traj.sample, rate_hz, seed, temperature=temperature,
                   min_internal_rate_hz=min_internal_rate_hz, quantise=quantise)
    n = round(duration_s * rate_hz)
    step = max(1, round(block_s * rate_hz))
    acc, rate, temp = [], [], []
    left = n
    while left > 0:
        k = min(step, left)
        _t, volts = sim.generate(k)
        a, w, c = b.volts_to_imu(volts)
        acc.append(a)
        rate.append(w)
        temp.append(c)
        left -= k
    t_ns = np.asarray(sample_stamps_ns(T0_NS, 0, n, rate_hz), dtype=np.int64)
    return SimRecording(t_ns, np.concatenate(acc), np.concatenate(rate), np.concatenate(temp),
                        b.source_text, sim)


def to_recording(rec: SimRecording, path: str = "<simulated>") -> Recording:
    """The :class:`ins_calib.recording.Recording` a bag of ``rec`` would load as (no bag)."""
    t_s: Array = ((rec.t_ns - rec.t_ns[0]) * 1e-9).astype(np.float64)
    return Recording(path, "/imu/data_raw", int(rec.t_ns[0]), t_s, rec.accel_b_m_s2,
                     rec.rate_b_rad_s, t_s, rec.temp_c, rec.board_text)


def write_bag(path: str | Path, rec: SimRecording, namespace: str = "",
              temperature_every: int = 1, batch: int = 20_000,
              progress: Callable[[int, int], None] | None = None) -> Path:
    """Write ``rec`` as ``daq_node`` would record it (``namespace`` e.g. ``/robot1``)."""
    ns = namespace.rstrip("/")
    imu_t, temp_t = ns + "/imu/data_raw", ns + "/imu/temperature"
    cal_t = ns + "/imu/board_calibration"
    n = len(rec.t_ns)
    with BagWriter(path, compression="zstd", overwrite=True, fsync=False) as bag:
        bag.add_channel(imu_t, "sensor_msgs/msg/Imu", [OfferedQos(depth=300)])
        bag.add_channel(temp_t, "sensor_msgs/msg/Temperature", [OfferedQos(depth=300)])
        latched = OfferedQos(depth=1, durability="transient_local")
        bag.add_channel(cal_t, "std_msgs/msg/String", [latched])
        if n:
            bag.write(cal_t, encode_string(rec.board_text), int(rec.t_ns[0]))
        for lo in range(0, n, batch):
            hi = min(n, lo + batch)
            t = rec.t_ns[lo:hi]
            imu = encode_imu(t, rec.accel_b_m_s2[lo:hi], rec.rate_b_rad_s[lo:hi])
            sel = np.arange(lo, hi)
            sel = sel[sel % temperature_every == 0]
            tmp = encode_temperature(rec.t_ns[sel], rec.temp_c[sel])
            # interleave: each temperature right after its IMU sample, as the node publishes
            topics: list[str] = []
            datas: list[bytes] = []
            times: list[int] = []
            ti = 0
            for i in range(hi - lo):
                topics.append(imu_t)
                datas.append(imu[i])
                times.append(int(t[i]))
                if ti < len(sel) and sel[ti] == lo + i:
                    topics.append(temp_t)
                    datas.append(tmp[ti])
                    times.append(int(t[i]))
                    ti += 1
            bag.write_many(topics, datas, times)
            if progress is not None:
                progress(hi, n)
    return Path(path)
