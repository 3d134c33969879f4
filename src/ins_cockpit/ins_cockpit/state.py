"""What the cockpit page shows, built from the graph's messages (pure; no rclpy, no aiohttp).

The ROS side (:mod:`ins_cockpit.cockpit_node`) turns messages into plain values and calls the
``set_*``/``add_*`` methods from its thread; the web side (:mod:`ins_cockpit.server`) reads
:meth:`CockpitState.api_state` and :meth:`CockpitState.frame` from its own. One lock guards all.

Angles follow the paper and INTERFACE.md: bank α about the forward axis (positive = right side
down), pitch β (positive = nose up), heading γ about the vertical (positive = counter-clockwise
seen from above, 0 = the initial heading); on the wire radians, here degrees.

Sections and versions: each part of the page (``nav``, ``gps``, ``temperature_c``,
``diagnostics``) has a version that grows when it changes; a WebSocket client remembers the
versions it was sent and gets only what changed. Track points carry a sequence number, so a
client gets each point once.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Any

__all__ = ["TRACKS", "CockpitState", "Diagnostic", "finite"]

#: The tracks of the page: fused solution (ins/odom), raw GPS fixes, simulated truth.
TRACKS = ("fused", "gps", "truth")

#: NavSatStatus.status values (sensor_msgs/NavSatStatus) as shown on the page.
FIX_NAMES = {-1: "NO_FIX", 0: "FIX", 1: "SBAS_FIX", 2: "GBAS_FIX"}


def finite(x: float | None, digits: int = 6) -> float | None:
    """``x`` rounded, or None when it is missing or not finite (JSON has no NaN)."""
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), digits)


@dataclass
class Diagnostic:
    """One DiagnosticStatus as the page lists it (strings as received: the page escapes)."""

    name: str
    level: int
    message: str
    hardware_id: str
    values: dict[str, str]

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "level": self.level, "message": self.message,
                "hardware_id": self.hardware_id, "values": self.values}


@dataclass
class _Track:
    max_points: int
    points: deque[tuple[int, float, float]] = field(init=False)
    last_t_s: float = -math.inf

    def __post_init__(self) -> None:
        self.points = deque(maxlen=self.max_points)


class CockpitState:
    """The cockpit's current values (thread-safe)."""

    def __init__(self, track_period_s: float = 0.2, track_max_points: int = 3000) -> None:
        self._lock = threading.Lock()
        self.track_period_s = track_period_s
        self._versions = {"nav": 0, "gps": 0, "temperature_c": 0, "diagnostics": 0}
        self._seq = 0
        self._track_epoch = 0  # grows when a track starts over: clients drop what they have
        self._tracks = {k: _Track(track_max_points) for k in TRACKS}
        self._pending_gps: list[tuple[float, float, float]] = []
        self._datum: tuple[float, float, float] | None = None
        self._now_s: float | None = None
        self._nav: dict[str, Any] = {
            "bank_deg": None, "pitch_deg": None, "heading_deg": None, "stamp": None,
            "east_m": None, "north_m": None, "up_m": None, "speed_m_s": None,
            "altitude_m": None, "odom_stamp": None,
        }
        self._gps: dict[str, Any] = {"status": None, "fix_stamp": None, "latitude_deg": None,
                                     "longitude_deg": None}
        self._temperature_c: float | None = None
        self._diagnostics: dict[str, Diagnostic] = {}
        self.counters = {"attitude": 0, "odom": 0, "gps_fix": 0, "diagnostics": 0,
                         "temperature": 0, "truth": 0, "fused_fix": 0}

    # ------------------------------------------------------------------ inputs
    def set_now(self, now_s: float) -> None:
        """The node's ROS time (sim time with ``use_sim_time``), for the GPS age."""
        with self._lock:
            self._now_s = now_s

    def set_attitude(self, stamp_s: float, bank_rad: float, pitch_rad: float,
                     heading_rad: float, count: int = 1) -> None:
        with self._lock:
            self._nav.update(bank_deg=finite(math.degrees(bank_rad), 4),
                             pitch_deg=finite(math.degrees(pitch_rad), 4),
                             heading_deg=finite(math.degrees(heading_rad), 4),
                             stamp=finite(stamp_s, 9))
            self._versions["nav"] += 1
            self.counters["attitude"] += count

    def set_odom(self, stamp_s: float, east_m: float, north_m: float, up_m: float,
                 speed_m_s: float, count: int = 1) -> None:
        with self._lock:
            self._nav.update(east_m=finite(east_m, 3), north_m=finite(north_m, 3),
                             up_m=finite(up_m, 3), speed_m_s=finite(speed_m_s, 3),
                             odom_stamp=finite(stamp_s, 9))
            self._versions["nav"] += 1
            self.counters["odom"] += count
            self._add_point("fused", stamp_s, east_m, north_m)

    def set_truth(self, stamp_s: float, east_m: float, north_m: float, count: int = 1) -> None:
        with self._lock:
            self.counters["truth"] += count
            self._add_point("truth", stamp_s, east_m, north_m)

    def set_fused_fix(self, altitude_m: float) -> None:
        with self._lock:
            self._nav["altitude_m"] = finite(altitude_m, 3)
            self.counters["fused_fix"] += 1

    def set_datum(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        """The odom origin (ins/datum): raw GPS fixes are drawn in ENU about it."""
        with self._lock:
            if not all(math.isfinite(v) for v in (lat_deg, lon_deg, alt_m)):
                return
            new = (lat_deg, lon_deg, alt_m)
            if new == self._datum:
                return
            self._datum = new
            self._tracks["gps"].points.clear()
            self._track_epoch += 1
            pending, self._pending_gps = self._pending_gps, []
            for fix in pending:
                self._add_gps_point(*fix)

    def add_gps_fix(self, stamp_s: float, status: int, lat_deg: float, lon_deg: float,
                    alt_m: float) -> None:
        with self._lock:
            self.counters["gps_fix"] += 1
            self._gps["status"] = FIX_NAMES.get(int(status), str(int(status)))
            has_fix = status >= 0 and math.isfinite(lat_deg) and math.isfinite(lon_deg)
            if has_fix:
                self._gps.update(fix_stamp=stamp_s, latitude_deg=finite(lat_deg, 9),
                                 longitude_deg=finite(lon_deg, 9))
                alt = alt_m if math.isfinite(alt_m) else 0.0
                if self._datum is None:
                    self._pending_gps = [*self._pending_gps[-999:], (lat_deg, lon_deg, alt)]
                else:
                    self._add_gps_point(lat_deg, lon_deg, alt)
            self._versions["gps"] += 1

    def set_temperature(self, temperature_c: float, count: int = 1) -> None:
        with self._lock:
            self._temperature_c = finite(temperature_c, 3)
            self._versions["temperature_c"] += 1
            self.counters["temperature"] += count

    def update_diagnostic(self, diag: Diagnostic) -> None:
        with self._lock:
            self._diagnostics[diag.name] = diag
            self._versions["diagnostics"] += 1
            self.counters["diagnostics"] += 1
            if "satellites" in diag.values or "hdop" in diag.values:
                self._versions["gps"] += 1
            if "phase" in diag.values:
                self._versions["nav"] += 1

    # ------------------------------------------------------------------ internals
    def _add_point(self, track: str, t_s: float, east_m: float, north_m: float) -> None:
        tr = self._tracks[track]
        if not (math.isfinite(east_m) and math.isfinite(north_m)):
            return
        if t_s < tr.last_t_s:  # time went back (a looped bag, a reset): start over
            tr.points.clear()
            self._track_epoch += 1
        elif t_s - tr.last_t_s < self.track_period_s - 1e-6:
            return
        tr.last_t_s = t_s
        self._seq += 1
        tr.points.append((self._seq, round(east_m, 2), round(north_m, 2)))

    def _add_gps_point(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        from ins_sim.geodesy import geodetic_to_enu

        assert self._datum is not None
        enu = geodetic_to_enu(lat_deg, lon_deg, alt_m, self._datum)
        self._seq += 1
        self._tracks["gps"].points.append((self._seq, round(float(enu[0]), 2),
                                           round(float(enu[1]), 2)))

    def _status_values(self, key: str) -> dict[str, str] | None:
        for d in self._diagnostics.values():
            if key in d.values:
                return d.values
        return None

    def _gps_section(self) -> dict[str, Any]:
        values = self._status_values("hdop") or {}
        sats = values.get("satellites")
        hdop = values.get("hdop")
        fix_stamp = self._gps["fix_stamp"]
        age = (self._now_s - fix_stamp
               if fix_stamp is not None and self._now_s is not None else None)
        return {
            "status": self._gps["status"],
            "satellites": int(sats) if sats is not None and sats.isdigit() else None,
            "hdop": _float_or_none(hdop),
            "age_s": finite(age, 2),
            "latitude_deg": self._gps["latitude_deg"],
            "longitude_deg": self._gps["longitude_deg"],
        }

    def _nav_section(self) -> dict[str, Any]:
        values = self._status_values("phase")
        nav = dict(self._nav)
        nav["nav_state"] = values.get("phase") if values else None
        nav["righting"] = (values.get("righting") == "True") if values else None
        return nav

    # ------------------------------------------------------------------ outputs
    def api_state(self) -> dict[str, Any]:
        """``GET /api/state``: the contract's keys (INTERFACE.md, Cockpit) and a few more."""
        with self._lock:
            nav = self._nav_section()
            out: dict[str, Any] = {k: nav[k] for k in (
                "bank_deg", "pitch_deg", "heading_deg", "east_m", "north_m", "up_m",
                "speed_m_s", "stamp")}
            out["gps"] = self._gps_section()
            out["temperature_c"] = self._temperature_c
            out["nav_state"] = nav["nav_state"]
            out["righting"] = nav["righting"]
            out["altitude_m"] = nav["altitude_m"]
            out["diagnostics"] = [d.as_dict() for d in self._diagnostics.values()]
            out["tracks"] = {k: len(t.points) for k, t in self._tracks.items()}
            out["received"] = dict(self.counters)
            return out

    def frame(self, sent: dict[str, int]) -> dict[str, Any] | None:
        """The sections changed since ``sent`` (updated in place), or None when nothing did."""
        with self._lock:
            out: dict[str, Any] = {}
            for key, version in self._versions.items():
                if sent.get(key, -1) == version:
                    continue
                sent[key] = version
                if key == "nav":
                    out["nav"] = self._nav_section()
                elif key == "gps":
                    out["gps"] = self._gps_section()
                elif key == "temperature_c":
                    out["temperature_c"] = self._temperature_c
                else:
                    out["diagnostics"] = [d.as_dict() for d in self._diagnostics.values()]
            full = sent.get("epoch") != self._track_epoch
            last = 0 if full else sent.get("seq", 0)
            tracks: dict[str, list[list[float]]] = {}
            for name, tr in self._tracks.items():
                new = [list(p) for p in tr.points if p[0] > last]
                if new:
                    tracks[name] = new
            if tracks or (full and "epoch" in sent):
                out["tracks"] = tracks
                out["tracks_reset"] = full
            sent["epoch"] = self._track_epoch
            sent["seq"] = self._seq
            return out or None


def _float_or_none(text: str | None) -> float | None:
    try:
        return finite(float(text)) if text is not None else None
    except ValueError:
        return None
