"""daq_node's publish pacing (ins_daq_driver.pacing): batch sizes from the latency budget and
tick instants on the sample clock."""

from __future__ import annotations

import pytest

from ins_daq_driver.pacing import Pacing


@pytest.mark.parametrize(("rate", "budget", "batch"), [
    (300.0, 0.002, 1), (300.0, 0.02, 6), (2000.0, 0.002, 4), (2000.0, 0.02, 40),
    (150.0, 0.0005, 1), (500.0, 0.01, 5), (1.0, 0.1, 1)])
def test_batch_is_the_largest_within_the_budget(rate: float, budget: float, batch: int) -> None:
    p = Pacing(rate, budget)
    assert p.batch == batch
    # the first sample of a batch waits (batch - 1) / rate + margin: within the budget ...
    assert (p.batch - 1) / rate + p.margin_s <= budget or p.batch == 1
    # ... and one more sample would not be
    assert p.batch / rate + p.margin_s > budget


def test_ticks_follow_the_last_sample_of_each_batch() -> None:
    p = Pacing(2000.0, 0.002)  # batches of 4, every 2 ms
    mono0 = 10_000_000_000
    # before the start: the first tick is when sample 3 is due plus the margin
    assert p.first_tick_ns(0, mono0) == mono0 + 1_500_000 + 200_000
    t = p.first_tick_ns(mono0 + 5_000_000, mono0)  # 5 ms in: the tick at 5.7 ms
    assert t == mono0 + 5_700_000
    assert p.first_tick_ns(t + 1, mono0) == t + 2_000_000  # the next one, 2 ms on
    # after 10 000 ticks still on the sample clock (no slip of a rounded period)
    assert p.first_tick_ns(t + 20_000_000_000 - 1, mono0) == t + 20_000_000_000
    assert p.period_ns == 2_000_000


def test_a_per_sample_tick_at_300_hz() -> None:
    p = Pacing(300.0, 0.002)
    assert p.batch == 1 and p.period_ns == 3_333_333
    mono0 = 0
    t = p.first_tick_ns(1_000_000_000, mono0)  # sample 300 due at 1 s exactly
    assert t == 1_000_200_000
