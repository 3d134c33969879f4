"""From solutions to output messages, the same for ``strapdown_node`` and ``ins replay`` (pure).

:class:`OutputStage` takes the :class:`ins_nav_core.core.NavBlock` of each processed run with
the input frame id of every sample and gives the CDR bytes of ``ins/odom``, ``imu/data`` and
``ins/attitude`` for the solutions to send (every ``publish_every``-th one, then each topic at
most at its own rate, :class:`RateGate`; ``imu/data`` carries the last non-empty input frame id,
``imu_frame`` until one came), the ``/tf`` messages ``odom_frame`` → ``base_frame`` at the
solutions of ``ins/odom`` (when ``publish_tf``), and the ``ins/fix``
/ ``ins/datum`` messages (:class:`ins_nav_core.gps_msgs.FusedFixes`). ``ins/odom``, ``/tf`` and
``ins/fix`` carry the vehicle (``base_frame``: the board's solution moved through the
``mounting``, :mod:`ins_nav_core.mounting`); ``imu/data`` and ``ins/attitude`` stay the board's.
The node publishes them, the replay writes them with the input samples' log times: one
implementation of what goes out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ins_nav_core import cdr
from ins_nav_core.core import NavBlock
from ins_nav_core.gps_msgs import FusedFixes, to_navsatfix
from ins_nav_core.mounting import Mounting, TfEncoder

__all__ = ["Encoded", "FrameTable", "OutputStage", "RateGate", "TopicRates"]


class RateGate:
    """A topic at most at ``rate_hz``: of the solutions offered, the first one in each period
    of the stamp grid (``stamp // period``), so the live node and ``ins replay`` send the same
    messages whatever the blocks the samples came in. ``rate_hz`` 0: every solution."""

    def __init__(self, rate_hz: float) -> None:
        self.period_ns = round(1e9 / rate_hz) if rate_hz > 0.0 else 0
        self.last_slot: int | None = None

    def select(self, t_ns: NDArray[np.int64]) -> NDArray[np.intp]:
        """Positions in ``t_ns`` (ascending stamps) of the solutions to send."""
        if self.period_ns == 0 or len(t_ns) == 0:
            return np.arange(len(t_ns), dtype=np.intp)
        slots = t_ns // self.period_ns
        prev = np.empty_like(slots)
        prev[0] = slots[0] - 1 if self.last_slot is None else self.last_slot
        prev[1:] = slots[:-1]
        self.last_slot = int(slots[-1])
        return np.flatnonzero(slots != prev)  # a stamp that jumps back starts a new slot too


@dataclass(frozen=True, slots=True)
class TopicRates:
    """Highest rates of the outputs, Hz (0: every sent solution); ``/tf`` follows ``ins/odom``."""

    odom_hz: float = 0.0
    imu_hz: float = 0.0
    attitude_hz: float = 0.0

    @staticmethod
    def from_params(p: Any) -> TopicRates:
        return TopicRates(float(p["odom_rate_hz"]), float(p["imu_data_rate_hz"]),
                          float(p["attitude_rate_hz"]))


class FrameTable:
    """Input frame ids as small integers (the tags the hold carries per sample)."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self._ids: dict[str, int] = {}

    def tags(self, dec: cdr.DecodedImu) -> NDArray[np.int64]:
        """The frame number of each decoded sample."""
        ids = []
        for name in dec.frames:
            if name not in self._ids:
                self._ids[name] = len(self.names)
                self.names.append(name)
            ids.append(self._ids[name])
        if not ids:
            return np.zeros(len(dec.t_ns), dtype=np.int64)
        return np.asarray(ids, dtype=np.int64)[dec.frame]


@dataclass(frozen=True, slots=True)
class Encoded:
    """The messages of one run: ``index`` into the run's samples (the solutions sent after
    ``publish_every``; ``ins/fix`` is chosen among them), the CDR lists with the run's sample
    of each (``odom_index`` for ``odom`` and ``tf``; ``tf`` is empty without ``publish_tf``)."""

    index: NDArray[np.intp]
    odom: list[bytes]
    imu: list[bytes]
    attitude: list[bytes]
    tf: list[bytes]
    odom_index: NDArray[np.intp]
    imu_index: NDArray[np.intp]
    attitude_index: NDArray[np.intp]

    @property
    def aligned(self) -> bool:
        """All three topics at the same solutions (no per-topic rate made a difference)."""
        return (np.array_equal(self.odom_index, self.imu_index)
                and np.array_equal(self.odom_index, self.attitude_index))


class OutputStage:
    def __init__(self, odom_frame: str, base_frame: str, publish_every: int,
                 fix_rate_hz: float, *, imu_frame: str = "imu_link",
                 mounting: Mounting | None = None, publish_tf: bool = False,
                 rates: TopicRates | None = None) -> None:
        rates = rates or TopicRates()
        self.gates = (RateGate(rates.odom_hz), RateGate(rates.imu_hz),
                      RateGate(rates.attitude_hz))
        self.enc = cdr.Encoder(odom_frame, base_frame)
        self.base_frame = base_frame
        self.every = publish_every
        self.count = 0  # solutions so far (publish_every counts over the whole run)
        self.imu_frame = imu_frame  # the last non-empty input frame id
        self.mounting = mounting or Mounting()
        self.tf = TfEncoder(odom_frame, base_frame) if publish_tf else None
        self.fixes = FusedFixes(fix_rate_hz)
        self.sent = [0, 0, 0]  # messages of ins/odom, imu/data, ins/attitude encoded so far

    def sent_counts(self) -> dict[str, int]:
        """Messages sent per topic (``/diagnostics``: with per-topic rates, fewer than the
        solutions)."""
        return {"odom_sent": self.sent[0], "imu_data_sent": self.sent[1],
                "attitude_sent": self.sent[2]}

    def frames_at(self, names: list[str]) -> list[str]:
        """The frame id ``imu/data`` carries at each sample (empty ids keep the last one)."""
        frame = self.imu_frame
        if "" not in names:
            self.imu_frame = names[-1] if names else frame
            return names
        out = []
        for f in names:
            if f:
                frame = f
            out.append(frame)
        self.imu_frame = frame
        return out

    def encode(self, blk: NavBlock, frame_names: list[str]) -> Encoded:
        """Messages for the valid solutions of ``blk`` that are sent (publish_every)."""
        frames = self.frames_at(frame_names)
        idx = np.flatnonzero(blk.valid)
        if len(idx) and self.every > 1:
            ks = self.count + np.arange(1, len(idx) + 1)
            self.count += len(idx)
            idx = idx[ks % self.every == 0]
        else:
            self.count += len(idx)
        t_all = blk.t_ns[idx]
        io, ii, ia = (idx[g.select(t_all)] for g in self.gates)
        self.sent[0] += len(io)
        self.sent[1] += len(ii)
        self.sent[2] += len(ia)
        if len(io):
            t, vout, vcov = blk.t_ns[io], *self.mounting.apply(blk.out[io], blk.cov[io])
            odom = self.enc.odometry(t, vout, vcov)
            tf = [] if self.tf is None else self.tf.encode(t, vout[:, 0:3], vout[:, 9:13])
        else:
            odom, tf = [], []
        imu = self._imu(blk, ii, [frames[i] for i in ii.tolist()])
        att = self.enc.attitude(blk.t_ns[ia], blk.out[ia]) if len(ia) else []
        return Encoded(idx, odom, imu, att, tf, io, ii, ia)

    def _imu(self, blk: NavBlock, idx: NDArray[np.intp], fr: list[str]) -> list[bytes]:
        """``imu/data`` of the rows ``idx`` with their frame ids ``fr``."""
        if len(idx) == 0:
            return []
        t, out, cov = blk.t_ns[idx], blk.out[idx], blk.cov[idx]
        names = set(fr)
        if len(names) == 1:
            return self.enc.imu(t, out, cov, fr[0])
        imu = [b""] * len(fr)
        arr = np.array(fr, dtype=object)
        for f in names:
            sel = np.flatnonzero(arr == f)
            for i, b in zip(sel.tolist(), self.enc.imu(t[sel], out[sel], cov[sel], f),
                            strict=True):
                imu[i] = b
        return imu

    def gps_messages(self, blk: NavBlock, index: NDArray[np.intp],
                     datum: tuple[float, float, float] | None, gps_frame: str
                     ) -> list[tuple[str, int, Any]]:
        """(topic, row of ``blk``, NavSatFix) of ``ins/datum`` (when set or changed) and
        ``ins/fix`` (at fix_rate_hz) among the sent solutions ``index``."""
        if len(index) == 0:
            return []
        res: list[tuple[str, int, Any]] = []
        if self.fixes.new_datum(datum):
            assert datum is not None
            last = int(index[-1])
            res.append(("ins/datum", last, to_navsatfix(int(blk.t_ns[last]), datum, [0.0] * 9,
                                                        gps_frame)))
        vout, vcov = self.mounting.apply(blk.out[index], blk.cov[index])
        for k, t, llh, cov in self.fixes.rows(blk.t_ns[index], vout, vcov, datum):
            res.append(("ins/fix", int(index[k]), to_navsatfix(t, llh, cov, self.base_frame)))
        return res
