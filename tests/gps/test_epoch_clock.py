"""The epoch clock alone (ins_gps_bridge.epochs): the gap before and after the receiver's last
sentence is learned, pauses inside epochs, a split epoch."""

from __future__ import annotations

from ins_gps_bridge.epochs import EpochClock

MS = 1_000_000


def run_epochs(clock: EpochClock, n: int, period_ms: int = 1000, chunk_ms: int = 30,
               chunks: int = 10, pause_ms: int = 0) -> None:
    """n epochs: ``chunks`` reads ``chunk_ms`` apart (one pause of ``pause_ms`` in the middle),
    each epoch ending with the sentence 'ZDA'."""
    for k in range(n):
        t = k * period_ms * MS
        clock.bytes_at(t)  # the first read of the epoch, then its first sentence is complete
        clock.opened(t)
        for i in range(1, chunks):
            t += chunk_ms * MS + (pause_ms * MS if i == chunks // 2 else 0)
            clock.bytes_at(t)
        clock.closed(t, ("GP", "ZDA", True), None, by_content=False)


def test_gap_is_the_initial_one_until_the_last_sentence_is_known() -> None:
    clock = EpochClock(initial_gap_s=0.25)
    assert clock.gap_ns() == 250 * MS and clock.last_key is None
    run_epochs(clock, 1)
    assert clock.gap_ns() == 250 * MS and clock.last_key is None
    run_epochs(clock, 1)  # the same last sentence twice: learned
    assert clock.last_key == ("GP", "ZDA", True) and clock.is_last(("GP", "ZDA", True))
    assert not clock.is_last(("GP", "GST", True))


def test_after_learning_the_gap_is_half_the_period_and_grows_with_pauses() -> None:
    clock = EpochClock(initial_gap_s=0.25)
    run_epochs(clock, 4, period_ms=1000)
    assert clock.gap_ns() == 500 * MS
    clock2 = EpochClock(initial_gap_s=0.25)
    run_epochs(clock2, 4, period_ms=500, pause_ms=150)  # 2 Hz with a 150 ms stall
    assert clock2.gap_ns() == int(1.5 * 180 * MS)  # over half the period: pause 30 + 150 ms


def test_a_split_forgets_the_last_sentence_and_counts_the_pause() -> None:
    clock = EpochClock(initial_gap_s=0.1)
    run_epochs(clock, 3)
    assert clock.last_key is not None
    clock.split(400 * MS)
    assert clock.last_key is None and clock.gap_ns() == 600 * MS
    assert clock.learned()["epoch_last_sentence"] == "-"


def test_the_quiet_before_the_next_epoch_is_not_a_pause_inside_it() -> None:
    clock = EpochClock(initial_gap_s=0.25)
    clock.opened(0)
    clock.bytes_at(10 * MS)
    clock.bytes_at(20 * MS)
    clock.bytes_at(900 * MS)  # the first read of the next epoch
    clock.closed(20 * MS, ("GP", "ZDA", True), 900 * MS, by_content=True)
    clock.opened(900 * MS)
    assert clock.gap_ns() == 250 * MS  # no 880 ms pause was counted
    assert clock.learned()["epoch_quiet_ms"] == 880.0
