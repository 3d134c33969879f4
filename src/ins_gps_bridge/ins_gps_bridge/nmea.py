"""NMEA 0183 (and UBX) interpretation: bytes from a serial line -> one :class:`GpsFix` per
receiver epoch.

Pure (no rclpy); time is an argument (``rx_t_ns``, the caller's receive clock). Stages:

1. :class:`~ins_gps_bridge.framing.NmeaFramer` cuts the bytes into candidate sentences and UBX
   frames, each with the receive time of its first byte; the rest is counted as garbage.
2. Each sentence is parsed with ``pynmea2.parse(line, check=True)`` (checksum always checked);
   the fields are read by :mod:`ins_gps_bridge.nmea_fields` (strict, tolerant of known
   receiver variants). UBX frames go to :mod:`ins_gps_bridge.ubx` (NAV-PVT, NAV-COV).
3. :class:`NmeaInterpreter` groups the sentences of one epoch — every sentence, used or not,
   and every byte count as the receiver talking — and ends it as
   :class:`~ins_gps_bridge.epochs.EpochClock` says: another time of fix, a repeated sentence of
   the same talker and type, the receiver's learned last sentence, or a learned quiet gap.
   One fix per epoch: sentences that arrive with the time of an epoch already published are
   counted (``late_sentences``), never published again.

The interpretation of an epoch (talkers, status, altitude, covariance, velocity, time) is in
:mod:`ins_gps_bridge.interpret`.
"""

from __future__ import annotations

from typing import NamedTuple

import pynmea2

from ins_gps_bridge.epochs import EpochClock
from ins_gps_bridge.fix import (
    UNKNOWN_VARIANCE,
    CovarianceType,
    FixStatus,
    GpsFix,
    InterpreterConfig,
    NmeaCounters,
    Problem,
    Service,
    WarningThrottle,
    clip,
)
from ins_gps_bridge.framing import NmeaFramer
from ins_gps_bridge.geoid import GeoidModel, load_geoid
from ins_gps_bridge.interpret import (
    POSITION_KINDS,
    REPEATABLE,
    Epoch,
    EpochInterpreter,
    single_keys,
)
from ins_gps_bridge.nmea_fields import KNOT_M_S, USED, FieldError, Gsa, Parsed, parse_fields

__all__ = [
    "KNOT_M_S",
    "UNKNOWN_VARIANCE",
    "CovarianceType",
    "FixStatus",
    "GpsFix",
    "GpsStreamDecoder",
    "InterpreterConfig",
    "NmeaCounters",
    "NmeaFramer",
    "NmeaInterpreter",
    "Problem",
    "Service",
    "WarningThrottle",
    "nmea_checksum",
    "with_checksum",
]

_UBX_HOLD_NS = 3_000_000_000  # NMEA epochs are not published this long after a NAV-PVT


def nmea_checksum(body: str) -> int:
    """XOR of the characters between ``$`` and ``*``."""
    c = 0
    for ch in body.encode("ascii"):
        c ^= ch
    return c


def with_checksum(body: str) -> str:
    """``$<body>*HH`` for a sentence body such as ``GPGGA,...`` (no CR/LF)."""
    return f"${body}*{nmea_checksum(body):02X}"

class _Sentence(NamedTuple):
    talker: str
    kind: str
    data: list[str]
    last_page: bool = True


class NmeaInterpreter:
    """Groups parsed sentences into epochs and interprets each epoch into a :class:`GpsFix`."""

    def __init__(self, config: InterpreterConfig, counters: NmeaCounters | None = None) -> None:
        self.config = config
        self.counters = counters if counters is not None else NmeaCounters()
        self.problems: list[Problem] = []
        self.clock = EpochClock(config.epoch_gap_s)
        self.geoid: GeoidModel = load_geoid(config.geoid_model)
        self._interpreter = EpochInterpreter(config, self.counters, self.geoid, self._problem)
        self._epoch: Epoch | None = None
        self._published_tod: float | None = None
        self._published_end_ns = 0
        self._published_keys: set[tuple[str, str]] = set()

    # -- input -----------------------------------------------------------------------------

    def _parse(self, line: str) -> _Sentence | None:
        """pynmea2 with the checksum checked; None (counted) for what cannot be read."""
        c = self.counters
        try:
            msg = pynmea2.parse(line, check=True)
        except pynmea2.ChecksumError as exc:
            c.checksum_errors += 1
            self._problem("checksum_errors", f"{exc.args[0]}: {clip(line)!r}")
            return None
        except pynmea2.SentenceTypeError:
            c.unknown_types += 1
            self._problem("unknown_types", f"unknown sentence type: {clip(line)!r}")
            return None
        except (pynmea2.ParseError, ValueError, IndexError, TypeError, AttributeError):
            c.parse_errors += 1
            self._problem("parse_errors", f"not an NMEA sentence: {clip(line)!r}")
            return None
        kind = getattr(msg, "sentence_type", None)
        talker = getattr(msg, "talker", None)
        data: list[str] = msg.data
        if not isinstance(kind, str) or not isinstance(talker, str):
            # Proprietary ($PUBX, $PSRF...) or query sentences: valid, part of the epoch,
            # told apart by their address (and u-blox's message ID).
            fields = line[1:].split("*", 1)[0].split(",", 2)
            addr = ",".join(fields[:2]) if fields[0] == "PUBX" else fields[0]
            return _Sentence("P", addr, data)
        last_page = kind != "GSV" or (len(data) > 1 and data[0].strip() == data[1].strip())
        return _Sentence(talker, kind, data, last_page)

    def feed_line(self, line: str, rx_t_ns: int, start_ns: int | None = None) -> list[GpsFix]:
        """Interpret one candidate sentence whose last byte arrived at ``rx_t_ns`` (and its
        first at ``start_ns``, default the same); returns finished epochs."""
        c = self.counters
        c.sentences += 1
        self.clock.bytes_at(rx_t_ns)
        start = rx_t_ns if start_ns is None else start_ns
        s = self._parse(line)
        if s is None:
            return []
        parsed: Parsed | None = None
        if s.kind in USED:
            try:
                parsed = parse_fields(s.kind, s.data)
            except FieldError as exc:
                c.field_errors += 1
                self._problem("field_errors", f"{s.talker}{s.kind}: {exc}")
                return []
        else:
            c.ignored += 1
        c.sentences_ok += 1
        key = (s.talker, s.kind)
        out = self._close_if_new(key, getattr(parsed, "tod_s", None), start)
        self._add(key, s, parsed, start, rx_t_ns)
        last_key = (s.talker, s.kind, s.last_page)
        assert self._epoch is not None
        self._epoch.last_key = last_key
        if self.clock.is_last(last_key):
            out += self._close(by_content=True, boundary_ns=None)
        return out

    def _close_if_new(self, key: tuple[str, str], tod: float | None,
                      start_ns: int) -> list[GpsFix]:
        ep = self._epoch
        if ep is None:
            return []
        new_time = tod is not None and ep.tod_s is not None and abs(tod - ep.tod_s) > 5e-4
        repeated = key[1] not in REPEATABLE and key[0] != "P" and key in ep.keys
        if new_time or repeated:
            return self._close(by_content=True, boundary_ns=start_ns)
        return []

    def _add(self, key: tuple[str, str], s: _Sentence, parsed: Parsed | None, start_ns: int,
             end_ns: int) -> None:
        ep = self._epoch
        if ep is None:
            ep = self._epoch = Epoch(first_ns=start_ns, last_ns=end_ns)
            self.clock.opened(start_ns)
        ep.last_ns = max(ep.last_ns, end_ns)
        ep.keys.add(key)
        if s.talker != "P":
            ep.talkers.add(s.talker)
        tod = getattr(parsed, "tod_s", None)
        if tod is not None and ep.tod_s is None:
            ep.tod_s = tod
            # The rest of an epoch already published (it was closed too early), unless it
            # repeats one of that epoch's sentences: then it is a new epoch with the same time
            # (a receiver whose clock stands still without a fix).
            ep.late = (self._published_tod is not None
                       and abs(tod - self._published_tod) <= 5e-4
                       and not (single_keys(ep.keys) & self._published_keys))
        elif ep.late and key in self._published_keys:
            ep.late = False
        if isinstance(parsed, Gsa):
            ep.gsa.append(parsed)
            self.counters.gsa_variants += int(parsed.variant)
            if parsed.system_id is not None:
                ep.system_ids.add(parsed.system_id)
        elif parsed is not None:
            ep.parts.setdefault(key, parsed)

    def poll(self, now_ns: int) -> list[GpsFix]:
        """Close the open epoch if the line has been quiet for the learned gap until
        ``now_ns``."""
        if self._epoch is not None and self.clock.quiet_since_ns(now_ns) > self.clock.gap_ns():
            return self._close(by_content=False, boundary_ns=None)
        return []

    def flush(self) -> list[GpsFix]:
        """Close the open epoch now (end of a stream)."""
        return self._close(by_content=False, boundary_ns=None) if self._epoch else []

    def _problem(self, kind: str, detail: str) -> None:
        if len(self.problems) < 1000:
            self.problems.append(Problem(kind, detail))

    # -- interpretation --------------------------------------------------------------------

    def _close(self, by_content: bool, boundary_ns: int | None) -> list[GpsFix]:
        """End the open epoch: its fix, or nothing when it held no position sentence or
        repeats the time of an epoch already published."""
        ep = self._epoch
        assert ep is not None
        self._epoch = None
        self.clock.closed(ep.last_ns, ep.last_key, boundary_ns, by_content)
        if ep.late:
            self.counters.late_sentences += len(ep.keys)
            self.clock.split(max(0, ep.first_ns - self._published_end_ns))
            return []
        if not any(k in POSITION_KINDS for _, k in ep.parts):
            return []
        fix = self._interpreter.interpret(ep)
        self._published_tod = ep.tod_s
        self._published_end_ns = ep.last_ns
        self._published_keys = single_keys(ep.keys)
        c = self.counters
        c.epochs += 1
        if fix.has_fix:
            c.fixes += 1
        else:
            c.no_fix_epochs += 1
        return [fix]

class GpsStreamDecoder:
    """Framer + interpreters: feed raw serial bytes with their receive time, get fixes.

    A mixed UBX + NMEA stream: every sentence and frame is read; while NAV-PVT frames arrive
    (within 3 s) they give the fixes and the NMEA epochs are counted (``nmea_superseded``); a
    fix of one source for the receiver time just published by the other is dropped too, so
    there is one fix per receiver epoch whatever the order of the two outputs.
    """

    def __init__(self, config: InterpreterConfig | None = None) -> None:
        from ins_gps_bridge.ubx import UbxInterpreter

        self.config = config if config is not None else InterpreterConfig()
        self.counters = NmeaCounters()
        self.framer = NmeaFramer(self.counters, self.config.max_line_length)
        self.interpreter = NmeaInterpreter(self.config, self.counters)
        self.ubx = UbxInterpreter(self.counters)
        self._last_out: GpsFix | None = None

    def feed(self, data: bytes, rx_t_ns: int) -> list[GpsFix]:
        lines = self.framer.feed(data, rx_t_ns)
        if not lines:  # (each line reports the bytes' time itself)
            self.interpreter.clock.bytes_at(rx_t_ns)
        out = self._framed(lines, rx_t_ns)
        return self._unique(out) if out else out

    def _framed(self, lines: list[str], rx_t_ns: int) -> list[GpsFix]:
        out: list[GpsFix] = []
        feed_line = self.interpreter.feed_line
        for line, start in zip(lines, self.framer.starts, strict=True):
            fixes = feed_line(line, rx_t_ns, start)
            if fixes:
                out.extend(self._nmea(fixes, rx_t_ns))
        if self.framer.frames:
            for frame, start in self.framer.take_frames():
                out.extend(self.ubx.feed_frame(frame, start))
        return out

    def _drop(self, fixes: list[GpsFix]) -> None:
        c = self.counters
        c.nmea_superseded += len(fixes)
        c.epochs -= len(fixes)  # counted once, as the epochs of the other source
        c.fixes -= sum(f.has_fix for f in fixes)
        c.no_fix_epochs -= sum(not f.has_fix for f in fixes)

    def _nmea(self, fixes: list[GpsFix], now_ns: int) -> list[GpsFix]:
        last = self.ubx.last_pvt_rx_ns
        if fixes and last is not None and now_ns - last < _UBX_HOLD_NS:
            self._drop(fixes)
            return []
        return fixes

    def _unique(self, fixes: list[GpsFix]) -> list[GpsFix]:
        out: list[GpsFix] = []
        for f in fixes:
            prev = self._last_out
            if (prev is not None and prev.source != f.source
                    and prev.utc_time_of_day_s is not None and f.utc_time_of_day_s is not None
                    and abs(prev.utc_time_of_day_s - f.utc_time_of_day_s) < 1e-3):
                self._drop([f])
                continue
            self._last_out = f
            out.append(f)
        return out

    def poll(self, now_ns: int) -> list[GpsFix]:
        out = self._nmea(self.interpreter.poll(now_ns), now_ns)
        if self.interpreter.clock.quiet_since_ns(now_ns) > self.interpreter.clock.gap_ns():
            out += self.ubx.poll_quiet()
            if self.framer.pending:
                out += self._framed(self.framer.flush(), now_ns)
        return self._unique(out)

    def flush(self) -> list[GpsFix]:
        """End of the stream: close everything that is open."""
        last = self.interpreter.clock.last_byte_ns or 0
        out = self._framed(self.framer.flush(), last)
        out += self._nmea(self.interpreter.flush(), last)
        out += self.ubx.flush()
        return self._unique(out)

    def take_problems(self) -> list[Problem]:
        """The bad-input reports since the last call (oldest first)."""
        out = self.framer.problems + self.interpreter.problems + self.ubx.problems
        self.framer.problems = []
        self.interpreter.problems = []
        self.ubx.problems = []
        return out
