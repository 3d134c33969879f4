"""Recorded IMU data from a bag as arrays (pure; no rclpy).

:func:`load_recording` reads ``imu/data_raw`` (sensor_msgs/Imu, any namespace, or the topic
given), the ``imu/temperature`` and ``imu/board_calibration`` topics of the same namespace when
present, and returns them sorted by header stamp. Problems a user can hit (missing file, no IMU
topic, wrong type, no messages) raise :class:`ins_calib.errors.CalibError` with one line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ins_bag.errors import BagError
from ins_bag.reader import BagReader
from ins_calib.errors import CalibError

__all__ = ["IMU_TYPE", "Recording", "find_imu_topic", "load_recording"]

Array = NDArray[np.float64]
IMU_TYPE = "sensor_msgs/msg/Imu"
TEMP_TYPE = "sensor_msgs/msg/Temperature"
STRING_TYPE = "std_msgs/msg/String"
BATCH = 50_000  # messages decoded at once
MAX_GAP_S = 3600.0  # a longer jump between consecutive stamps is not one recording


@dataclass(frozen=True)
class Recording:
    """IMU samples (N) and temperatures (M) of one bag, ``t_s`` from the first IMU stamp."""

    path: str
    imu_topic: str
    t0_ns: int
    t_s: Array  # (N,)
    accel_b_m_s2: Array  # (N, 3)
    rate_b_rad_s: Array  # (N, 3)
    temp_t_s: Array  # (M,) same time origin
    temp_c: Array  # (M,)
    board_text: str | None  # imu/board_calibration (the board file the data was converted with)

    @property
    def rate_hz(self) -> float:
        if len(self.t_s) < 2:
            return 0.0
        return float((len(self.t_s) - 1) / (self.t_s[-1] - self.t_s[0]))

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if len(self.t_s) else 0.0


def _norm(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def find_imu_topic(types: dict[str, str], wanted: str | None, bag: str) -> str:
    """The IMU topic: ``wanted`` (checked) or the one ``…/imu/data_raw`` of the bag."""
    by_norm = {_norm(t): t for t in types}
    if wanted:
        t = by_norm.get(_norm(wanted))
        if t is None:
            raise CalibError(f"{bag}: no topic {wanted!r} (topics: {', '.join(sorted(types))})")
        if types[t] != IMU_TYPE:
            raise CalibError(f"{bag}: topic {t} is {types[t] or 'of unknown type'}, "
                             f"not {IMU_TYPE}")
        return t
    cands = sorted(t for t in by_norm if t == "/imu/data_raw" or t.endswith("/imu/data_raw"))
    if not cands:
        imus = sorted(t for t, ty in types.items() if ty == IMU_TYPE)
        hint = f"; IMU topics: {', '.join(imus)} (pass --imu-topic)" if imus else ""
        raise CalibError(f"{bag}: no imu/data_raw topic{hint}")
    if len(cands) > 1:
        raise CalibError(f"{bag}: several imu/data_raw topics ({', '.join(cands)}): "
                         "choose one with --imu-topic")
    t = by_norm[cands[0]]
    if types[t] != IMU_TYPE:
        raise CalibError(f"{bag}: topic {t} is {types[t] or 'of unknown type'}, not {IMU_TYPE}")
    return t


def _decode_string(data: bytes) -> str:
    """std_msgs/String CDR: encapsulation (4), u32 length with NUL, UTF-8 bytes."""
    n = int.from_bytes(data[4:8], "little")
    return data[8:8 + max(0, n - 1)].decode("utf-8", errors="replace")


def load_recording(path: str | Path, imu_topic: str | None = None,
                   temperature_topic: str | None = None) -> Recording:
    """Read the IMU (and temperature, board calibration) of a bag; see the module docstring."""
    from ins_nav_core.cdr import decode_imu, decode_temperature

    bag = str(path)
    try:
        reader = BagReader(path)
    except BagError as exc:
        raise CalibError(str(exc)) from None
    with reader:
        types = reader.topic_types()
        topic = find_imu_topic(types, imu_topic, bag)
        ns = topic.rsplit("/", 1)[0] + "/"  # "/imu/data_raw" → "/imu/"
        temp_topic = ns + "temperature"
        if temperature_topic:  # the user's choice, checked (exists, sensor_msgs/Temperature)
            from ins_bag.graph_topics import find_topic

            temp_topic = find_topic(types, "imu/temperature", wanted=temperature_topic,
                                    msgtype=TEMP_TYPE, what=bag) or temp_topic
        cal_topic = ns + "board_calibration"
        want = [topic]
        if types.get(temp_topic) == TEMP_TYPE:
            want.append(temp_topic)
        if types.get(cal_topic) == STRING_TYPE:
            want.append(cal_topic)
        imu_datas: list[bytes] = []
        temp_datas: list[bytes] = []
        imu_t: list[NDArray[np.int64]] = []
        imu_v: list[Array] = []
        tmp_t: list[NDArray[np.int64]] = []
        tmp_c: list[Array] = []
        board_text: str | None = None

        def flush() -> None:  # decode in batches: the raw messages never all sit in memory
            try:
                if imu_datas:
                    d = decode_imu(imu_datas)
                    imu_t.append(d.t_ns)
                    imu_v.append(d.imu)
                if temp_datas:
                    e = decode_temperature(temp_datas)
                    tmp_t.append(e.t_ns)
                    tmp_c.append(e.temp_c)
            except ValueError as exc:
                raise CalibError(f"{bag}: {topic}: {exc}") from None
            imu_datas.clear()
            temp_datas.clear()

        try:
            for m in reader.messages(want):
                if m.topic == topic:
                    imu_datas.append(m.data)
                    if len(imu_datas) >= BATCH:
                        flush()
                elif m.topic == temp_topic:
                    temp_datas.append(m.data)
                elif board_text is None:
                    board_text = _decode_string(m.data)
        except BagError as exc:
            raise CalibError(str(exc)) from None
        flush()
    if not imu_t:
        raise CalibError(f"{bag}: no messages on {topic}")
    all_t = np.concatenate(imu_t)
    back = int(np.count_nonzero(np.diff(all_t) < 0))
    if back > max(2, len(all_t) // 200):
        raise CalibError(f"{bag}: the stamps on {topic} go back {back} times in "
                         f"{len(all_t)} messages: two publishers, or a restarted clock? "
                         "Record one source (or choose the topic with --imu-topic)")
    order = np.argsort(all_t, kind="stable")
    t_ns = all_t[order]
    t0 = int(t_ns[0])
    if len(t_ns) > 1 and float(np.diff(t_ns).max()) > MAX_GAP_S * 1e9:
        raise CalibError(f"{bag}: the stamps on {topic} jump by "
                         f"{float(np.diff(t_ns).max()) * 1e-9:.0f} s: two clocks in one topic? "
                         "Record one source")
    vals = np.concatenate(imu_v)[order]
    if tmp_t:
        tt = np.concatenate(tmp_t)
        o2 = np.argsort(tt, kind="stable")
        temp_t: Array = ((tt[o2] - t0) * 1e-9).astype(np.float64)
        temp_c: Array = np.concatenate(tmp_c)[o2]
    else:
        temp_t, temp_c = np.empty(0), np.empty(0)
    good = np.all(np.isfinite(vals), axis=1)
    t_s: Array = ((t_ns - t0) * 1e-9).astype(np.float64)[good]
    return Recording(
        path=bag, imu_topic=topic, t0_ns=t0, t_s=t_s,
        accel_b_m_s2=vals[good, 0:3].copy(), rate_b_rad_s=vals[good, 3:6].copy(),
        temp_t_s=temp_t, temp_c=temp_c, board_text=board_text,
    )
