"""From solutions to output messages, the same for ``strapdown_node`` and ``ins replay`` (pure).

:class:`OutputStage` takes the :class:`ins_nav_core.core.NavBlock` of each processed run with
the input frame id of every sample and gives the CDR bytes of ``ins/odom``, ``imu/data`` and
``ins/attitude`` for the solutions to send (every ``publish_every``-th one; ``imu/data`` carries
the last non-empty input frame id, ``imu_frame`` until one came), the ``/tf`` messages
``odom_frame`` → ``base_frame`` at the same solutions (when ``publish_tf``), and the ``ins/fix``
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

__all__ = ["Encoded", "FrameTable", "OutputStage"]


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
    """The messages of one run: ``index`` into the run's samples, the CDR lists (``tf`` is
    empty without ``publish_tf``)."""

    index: NDArray[np.intp]
    odom: list[bytes]
    imu: list[bytes]
    attitude: list[bytes]
    tf: list[bytes]


class OutputStage:
    def __init__(self, odom_frame: str, base_frame: str, publish_every: int,
                 fix_rate_hz: float, *, imu_frame: str = "imu_link",
                 mounting: Mounting | None = None, publish_tf: bool = False) -> None:
        self.enc = cdr.Encoder(odom_frame, base_frame)
        self.base_frame = base_frame
        self.every = publish_every
        self.count = 0  # solutions so far (publish_every counts over the whole run)
        self.imu_frame = imu_frame  # the last non-empty input frame id
        self.mounting = mounting or Mounting()
        self.tf = TfEncoder(odom_frame, base_frame) if publish_tf else None
        self.fixes = FusedFixes(fix_rate_hz)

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
        if len(idx) == 0:
            return Encoded(idx, [], [], [], [])
        t, out, cov = blk.t_ns[idx], blk.out[idx], blk.cov[idx]
        vout, vcov = self.mounting.apply(out, cov)
        tf = [] if self.tf is None else self.tf.encode(t, vout[:, 0:3], vout[:, 9:13])
        fr = [frames[i] for i in idx.tolist()]
        names = set(fr)
        if len(names) == 1:
            imu = self.enc.imu(t, out, cov, fr[0])
        else:
            imu = [b""] * len(fr)
            arr = np.array(fr, dtype=object)
            for f in names:
                sel = np.flatnonzero(arr == f)
                for i, b in zip(sel.tolist(), self.enc.imu(t[sel], out[sel], cov[sel], f),
                                strict=True):
                    imu[i] = b
        return Encoded(idx, self.enc.odometry(t, vout, vcov), imu, self.enc.attitude(t, out), tf)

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
