"""Framing of raw serial bytes into sentences, and property tests over random byte streams."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ins_gps_bridge.nmea import GpsStreamDecoder, NmeaCounters, NmeaFramer, with_checksum

GGA = with_checksum("GPGGA,123519.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,")
RMC = with_checksum("GPRMC,123519.00,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W,A")
# A UBX frame (binary; this payload has no CR, LF or "$" so every byte counts as garbage).
UBX = b"\xb5\x62\x01\x07\x28\x00" + bytes(range(0x80, 0xA8)) + b"\x12\x34"


def frame(data: bytes, chunks: list[int] | None = None, max_len: int = 120) -> tuple[
        list[str], NmeaCounters]:
    c = NmeaCounters()
    fr = NmeaFramer(c, max_len)
    out: list[str] = []
    if chunks is None:
        out += fr.feed(data)
    else:
        i = 0
        for n in chunks:
            out += fr.feed(data[i:i + n])
            i += n
        out += fr.feed(data[i:])
    return out, c


def test_lines_reassembled_across_reads_one_byte_at_a_time() -> None:
    data = f"{GGA}\r\n{RMC}\r\n".encode()
    lines, c = frame(data, [1] * len(data))
    assert lines == [GGA, RMC]
    assert c.garbage_bytes == 0


def test_lf_only_and_cr_only_line_ends() -> None:
    assert frame(f"{GGA}\n{RMC}\n".encode())[0] == [GGA, RMC]
    assert frame(f"{GGA}\r{RMC}\r".encode())[0] == [GGA, RMC]


def test_ubx_binary_between_sentences_is_skipped_and_counted() -> None:
    lines, c = frame(GGA.encode() + b"\r\n" + UBX + RMC.encode() + b"\r\n")
    assert lines == [GGA, RMC]
    assert c.garbage_bytes == len(UBX)


def test_truncated_sentence_dropped_next_one_kept() -> None:
    lines, c = frame(GGA[:30].encode() + RMC.encode() + b"\r\n")
    assert lines == [RMC]
    assert c.truncated == 1


def test_concatenated_sentences_without_line_end_are_both_kept() -> None:
    lines, c = frame((GGA + RMC + "\r\n").encode())
    assert lines == [GGA, RMC]
    assert c.concatenated == 1


def test_non_ascii_inside_a_sentence_drops_it() -> None:
    bad = GGA[:20].encode() + b"\xe9" + GGA[21:].encode()
    lines, c = frame(bad + b"\r\n" + RMC.encode() + b"\r\n")
    assert lines == [RMC]
    assert c.non_ascii == 1


def test_overlong_line_dropped_even_when_split_across_reads() -> None:
    long = "$GPTXT," + "A" * 300
    data = (long + "\r\n" + RMC + "\r\n").encode()
    lines, c = frame(data, [50] * 8, max_len=120)
    assert lines == [RMC]
    assert c.overlong == 1


# -- property tests -------------------------------------------------------------------------------

SENTENCES = [
    "GPGGA,123519.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
    "GNRMC,123520.00,A,4807.03800,N,01131.00000,E,0.013,,230394,,,A,V",
    "GPGGA,123521.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
    "GNGGA,123522.00,4807.038,N,01131.000,E,2,08,0.9,545.4,M,46.9,M,,",
]

junk = st.one_of(
    st.binary(max_size=40),
    st.sampled_from([b"\r\n", b"$", b"*", b"$GPGGA,", b"\xb5\x62", b"$GPGGA,1*00\r\n",
                     b"\x00\xff", UBX, b"$GPXYZ,1*50\r\n", b",,,,", b"\n\n"]),
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(junks=st.lists(junk, min_size=5, max_size=5),
       split_seed=st.integers(0, 2**32 - 1))
def test_valid_sentences_survive_random_garbage(junks: list[bytes], split_seed: int) -> None:
    """Each valid sentence, on its own line between random junk, comes through as a fix; the
    decoder never raises, and the counters account for the bytes."""
    parts: list[bytes] = []
    for body, j in zip(SENTENCES, junks[:4], strict=True):
        parts.append(j)
        parts.append(b"\r\n" + with_checksum(body).encode() + b"\r\n")
    parts.append(junks[4])
    data = b"".join(parts)
    rng = np.random.default_rng(split_seed)
    dec = GpsStreamDecoder()
    fixes = []
    i = 0
    while i < len(data):
        n = int(rng.integers(1, 64))
        fixes += dec.feed(data[i:i + n], 0)
        i += n
    fixes += dec.flush()
    c = dec.counters
    # Every embedded epoch (distinct times 12:35:19..22) gives exactly one fix; junk can add
    # nothing with a position (a valid GGA/RMC would need a correct checksum).
    good = [f for f in fixes if f.has_fix and f.utc_time_of_day_s is not None
            and 45319.0 <= f.utc_time_of_day_s <= 45322.0]
    times = sorted(t for f in good if (t := f.utc_time_of_day_s) is not None)
    assert times == [45319.0, 45320.0, 45321.0, 45322.0]
    assert c.bytes_in == len(data)
    assert c.sentences_ok >= 4
    assert c.sentences == c.sentences_ok + c.rejected
    assert c.garbage_bytes <= len(data)


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=400))
def test_random_bytes_never_crash(data: bytes) -> None:
    dec = GpsStreamDecoder()
    dec.feed(data, 0)
    dec.flush()
    c = dec.counters
    assert c.bytes_in == len(data)
    assert c.sentences == c.sentences_ok + c.rejected


@settings(max_examples=200, deadline=None)
@given(body=st.text(alphabet=st.characters(min_codepoint=0x20, max_codepoint=0x7E,
                                           exclude_characters="$*"), max_size=80))
def test_random_printable_sentences_with_valid_checksum_never_crash(body: str) -> None:
    """Valid framing and checksum, arbitrary content: interpreted or counted, never raised."""
    for talker in ("GPGGA,", "GNRMC,", "GPVTG,", "GNGSA,", "GPGST,", "GPZDA,", "GNGNS,"):
        dec = GpsStreamDecoder()
        dec.feed((with_checksum(talker + body) + "\r\n").encode(), 0)
        dec.flush()
        c = dec.counters
        assert c.sentences == 1
        assert c.sentences_ok + c.rejected == 1
