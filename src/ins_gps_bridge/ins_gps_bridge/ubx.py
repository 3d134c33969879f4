"""u-blox UBX: NAV-PVT (+ NAV-COV) frames -> :class:`GpsFix`, decoded with ``pyubx2`` (pure).

One UBX navigation epoch is the NAV-PVT and NAV-COV of one ``iTOW`` (GPS time of week, ms).
The epoch is complete at the NAV-COV of the NAV-PVT's iTOW; a receiver whose first epoch ended
(next NAV-PVT or quiet line) without a NAV-COV is taken to send NAV-PVT alone, and its later
epochs are complete at their NAV-PVT.

From NAV-PVT (u-blox interface description; pyubx2 applies the scalings):

- status: ``gnssFixOk`` and fixType 2 (2-D), 3 (3-D) or 4 (GNSS + dead reckoning) -> FIX,
  SBAS_FIX with ``diffSoln``, GBAS_FIX with ``carrSoln`` 1 (float) or 2 (fixed); fixType 0, 1
  (dead reckoning only), 5 (time only), no gnssFixOk or ``invalidLlh`` -> NO_FIX (NaN
  position).
- position: ``lat``, ``lon`` (deg), ``height`` (mm above the ellipsoid: no geoid needed).
- covariance: NAV-COV ``posCov*`` (NED, m²) rotated to ENU, KNOWN; else ``hAcc``² on east
  and north and ``vAcc``² up (mm -> m), DIAGONAL_KNOWN (hAcc taken as the σ of each
  horizontal axis, as ROS u-blox drivers do).
- velocity: ENU = (velE, velN, −velD) (mm/s -> m/s); variance NAV-COV ``velCovEE/NN/DD`` or
  ``sAcc``² on each axis.
- time: year … second + ``nano`` (may be negative) when ``validDate`` and ``validTime``;
  ``time_valid`` needs ``fullyResolved`` too.
"""

from __future__ import annotations

import calendar
import math
from typing import Any

from pyubx2 import UBXReader

from ins_gps_bridge.fix import (
    CovarianceType,
    FixStatus,
    GpsFix,
    NmeaCounters,
    Problem,
    Service,
    diag3,
)

__all__ = ["UbxInterpreter", "pvt_fix", "ubx_config_frames"]

_FIX_TYPES = (2, 3, 4)


def _status(pvt: Any) -> FixStatus:
    if (not getattr(pvt, "gnssFixOk", False) or pvt.fixType not in _FIX_TYPES
            or getattr(pvt, "invalidLlh", False)):
        return FixStatus.NO_FIX
    if getattr(pvt, "carrSoln", 0) in (1, 2):
        return FixStatus.GBAS_FIX
    if getattr(pvt, "diffSoln", False):
        return FixStatus.SBAS_FIX
    return FixStatus.FIX


def _position_cov(pvt: Any, cov: Any) -> tuple[tuple[float, ...], CovarianceType]:
    if cov is not None and getattr(cov, "posCovValid", False):
        nn, ne, nd = cov.posCovNN, cov.posCovNE, cov.posCovND
        ee, ed, dd = cov.posCovEE, cov.posCovED, cov.posCovDD
        # ENU from NED: e = E, n = N, u = −D.
        return ((ee, ne, -ed, ne, nn, -nd, -ed, -nd, dd), CovarianceType.KNOWN)
    h = (pvt.hAcc / 1000.0) ** 2
    return diag3(h, h, (pvt.vAcc / 1000.0) ** 2), CovarianceType.DIAGONAL_KNOWN


def _velocity(pvt: Any, cov: Any) -> tuple[tuple[float, float, float],
                                            tuple[float, float, float]]:
    vel = (pvt.velE / 1000.0, pvt.velN / 1000.0, -pvt.velD / 1000.0)
    if cov is not None and getattr(cov, "velCovValid", False):
        return vel, (float(cov.velCovEE), float(cov.velCovNN), float(cov.velCovDD))
    s = (pvt.sAcc / 1000.0) ** 2
    return vel, (s, s, s)


def _utc(pvt: Any) -> tuple[float | None, int | None, bool]:
    tod = pvt.hour * 3600.0 + pvt.min * 60.0 + pvt.second + pvt.nano * 1e-9
    if not (pvt.validDate and pvt.validTime):
        return tod, None, False
    try:
        day_s = calendar.timegm((pvt.year, pvt.month, pvt.day, pvt.hour, pvt.min, pvt.second))
    except (ValueError, OverflowError):
        return tod, None, False
    return tod, day_s * 1_000_000_000 + int(pvt.nano), bool(pvt.fullyResolved)


def pvt_fix(pvt: Any, cov: Any, rx_t_ns: int) -> GpsFix:
    """The fix of a decoded NAV-PVT (and the NAV-COV of the same iTOW, or None)."""
    status = _status(pvt)
    nan = math.nan
    tod, utc_ns, valid = _utc(pvt)
    types = ("NAV-PVT",) + (("NAV-COV",) if cov is not None else ())
    if status == FixStatus.NO_FIX:
        return GpsFix(rx_t_ns=rx_t_ns, status=status, service=int(Service.GPS), lat_deg=nan,
                      lon_deg=nan, alt_m=nan, position_cov_enu_m2=(0.0,) * 9,
                      cov_type=CovarianceType.UNKNOWN, vel_enu_m_s=None,
                      vel_cov_enu_m2_s2=(0.0, 0.0, 0.0), utc_time_of_day_s=tod,
                      utc_t_ns=utc_ns, num_sats=pvt.numSV, sentence_types=types,
                      time_valid=False, source="ubx")
    pcov, ctype = _position_cov(pvt, cov)
    vel, vcov = _velocity(pvt, cov)
    return GpsFix(rx_t_ns=rx_t_ns, status=status, service=int(Service.GPS),
                  lat_deg=float(pvt.lat), lon_deg=float(pvt.lon), alt_m=pvt.height / 1000.0,
                  position_cov_enu_m2=tuple(float(v) for v in pcov), cov_type=ctype,
                  vel_enu_m_s=vel, vel_cov_enu_m2_s2=vcov, utc_time_of_day_s=tod,
                  utc_t_ns=utc_ns, num_sats=pvt.numSV, sentence_types=types,
                  time_valid=valid, geoid_source="receiver", source="ubx")


class UbxInterpreter:
    """Groups NAV-PVT and NAV-COV by iTOW and makes one :class:`GpsFix` per epoch."""

    def __init__(self, counters: NmeaCounters) -> None:
        self.counters = counters
        self.problems: list[Problem] = []
        self._pvt: Any = None
        self._pvt_rx_ns = 0
        self._cov: Any = None  # NAV-COV of the open epoch (may come before its NAV-PVT)
        self._expect_cov: bool | None = None  # does this receiver send NAV-COV? (learned)
        self.last_pvt_rx_ns: int | None = None

    def feed_frame(self, frame: bytes, rx_t_ns: int) -> list[GpsFix]:
        try:
            msg = UBXReader.parse(frame)
        except Exception as exc:  # pyubx2 raises several types for bad payloads
            self.counters.ubx_unused += 1
            if len(self.problems) < 1000:
                self.problems.append(Problem("ubx_unused", f"UBX frame not decoded: {exc}"))
            return []
        ident = getattr(msg, "identity", "")
        if ident == "NAV-PVT":
            return self._on_pvt(msg, rx_t_ns)
        if ident == "NAV-COV":
            return self._on_cov(msg)
        self.counters.ubx_unused += 1
        return []

    def _on_pvt(self, msg: Any, rx_t_ns: int) -> list[GpsFix]:
        out = self._close(cov_missing=True) if self._pvt is not None else []
        if self._cov is not None and self._cov.iTOW != msg.iTOW:
            self._cov = None
        self._pvt, self._pvt_rx_ns = msg, rx_t_ns
        self.last_pvt_rx_ns = rx_t_ns
        if self._cov is not None or self._expect_cov is False:
            out += self.flush()
        return out

    def _on_cov(self, msg: Any) -> list[GpsFix]:
        self._expect_cov = True
        if self._pvt is not None and self._pvt.iTOW == msg.iTOW:
            self._cov = msg
            return self.flush()
        out = self._close(cov_missing=True) if self._pvt is not None else []
        self._cov = msg
        return out

    def _close(self, cov_missing: bool) -> list[GpsFix]:
        if cov_missing and self._expect_cov is None:
            self._expect_cov = False  # this receiver sends NAV-PVT alone
        return self.flush()

    def poll_quiet(self) -> list[GpsFix]:
        """The line is quiet: close an epoch still waiting for its NAV-COV."""
        return self._close(cov_missing=True) if self._pvt is not None else []

    def flush(self) -> list[GpsFix]:
        """Close the open epoch (quiet line, end of stream, or the epoch is complete)."""
        if self._pvt is None:
            return []
        cov = self._cov if self._cov is not None and self._cov.iTOW == self._pvt.iTOW else None
        fix = pvt_fix(self._pvt, cov, self._pvt_rx_ns)
        self._pvt = self._cov = None
        c = self.counters
        c.epochs += 1
        if fix.has_fix:
            c.fixes += 1
        else:
            c.no_fix_epochs += 1
        if not fix.time_valid:
            c.time_not_valid += 1
        return [fix]


def ubx_config_frames(rate_hz: float) -> bytes:
    """The receiver configuration ``ubx_configure`` sends: measurement period 1 / ``rate_hz``,
    NAV-PVT and NAV-COV once per epoch on UART1 and USB — as UBX-CFG-VALSET (RAM layer, u-blox
    generation 9 and later) and as the legacy CFG-RATE + CFG-MSG (u-blox 6 to 8); a receiver
    NAKs the kind it does not know."""
    from pyubx2 import SET, SET_LAYER_RAM, TXN_NONE, UBXMessage

    period_ms = round(1000.0 / rate_hz)
    items: list[tuple[str, int]] = [("CFG_RATE_MEAS", period_ms)]
    for port in ("UART1", "USB"):
        items += [(f"CFG_MSGOUT_UBX_NAV_PVT_{port}", 1), (f"CFG_MSGOUT_UBX_NAV_COV_{port}", 1)]
    frames = [UBXMessage.config_set(SET_LAYER_RAM, TXN_NONE, items),
              UBXMessage("CFG", "CFG-RATE", SET, measRate=period_ms, navRate=1, timeRef=0)]
    for msg_id in (0x07, 0x36):  # NAV-PVT, NAV-COV
        frames.append(UBXMessage("CFG", "CFG-MSG", SET, msgClass=0x01, msgID=msg_id, rateDDC=0,
                                 rateUART1=1, rateUART2=0, rateUSB=1, rateSPI=0, reserved=0))
    return b"".join(bytes(f.serialize()) for f in frames)
