"""Events inside the compiled navigation loop (``NavCore.add_imu_block`` → ``step.navigate_block``,
the path ``strapdown_node`` and ``ins replay`` run): a gap, a duplicate stamp and a non-finite
or implausible value on each of the six channels, placed at every offset inside blocks of 1, 6
and 30 samples, with and without a temperature topic; and the temperature-timeout fallback of
a non-zero compensation crossing at every offset.

Two kinds of expectation: blocks of N give the solution of blocks of 1 (to 1e-12), and the
behaviour itself — a 2 s gap is not integrated (the sample gives no solution, a reset is
counted, a new initialisation follows), a duplicate or a non-finite sample is refused and
counted and the solution is the one of the same data without that sample (finite throughout),
and a compensation is no longer subtracted once the temperature is older than
``temperature_timeout_s``. The second kind fails when a check of the compiled loop is disabled,
even though the block-of-1 path then goes wrong in the same way.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from navdata import ImuData, make_config, sim_board_imu

from ins_nav_core.compensation import ChannelModel, CompensationModel
from ins_nav_core.core import NavCore, NavPhase

BLOCKS = (1, 6, 30)
RATE_HZ = 300.0
INIT_S = 0.5  # init_duration_s of these tests (a short window keeps the many runs quick)
N_INIT = round(INIT_S * RATE_HZ)
BASE = N_INIT + 61  # first event sample: navigating for 60 samples already
N = BASE + 90
TEMP_EVERY = 30
TEMP_PHASE = 13  # temperature stamps at i % 30 == 13: never on a block boundary of 6 or 30
CHANNELS = ("accel_x", "accel_y", "accel_z", "rate_x", "rate_y", "rate_z")
SAME = 1e-12


@cache
def _data() -> ImuData:
    """The simulated board: at rest for 0.7 s (the initialisation), then gyrating."""
    return sim_board_imu("gyrating", N / RATE_HZ, seed=11, rest_s=0.7)


def _offsets(block: int) -> list[int]:
    """Event sample indices at every offset inside a block (BASE is a block start for every
    block size in BLOCKS)."""
    assert BASE % 30 == 1 or block == 1 or BASE % block != 0  # not trivially aligned
    start = BASE - BASE % block
    return [start + k for k in range(block)] if block > 1 else [BASE]


def _core(with_temp: bool) -> NavCore:
    cfg = make_config(init_duration_s=INIT_S, compensation=with_temp)
    return NavCore(cfg, _linear_model(0.002) if with_temp else None)


def _linear_model(per_c: float) -> CompensationModel:
    """b = per_c · T on every channel (no mean window): a correction that follows the
    temperature at once."""
    ch = ChannelModel(poly=(per_c, 0.0), mean_window_s=0.0)
    return CompensationModel(channels=(ch,) * 6, dtdt_tau_s=30.0, dtdt_smooth_s=5.0)


def _temps(t_ns: np.ndarray) -> list[tuple[int, float]]:
    """A temperature every 30 samples, rising 0.2 °C/s from 25 °C."""
    return [(int(t_ns[i]), 25.0 + 0.2 * t_ns[i] * 1e-9)
            for i in range(TEMP_PHASE, len(t_ns), TEMP_EVERY)]


def _feed(core: NavCore, t_ns: np.ndarray, imu: np.ndarray, block: int,
          temps: list[tuple[int, float]]) -> tuple[np.ndarray, np.ndarray]:
    """Blocks of ``block`` samples; each temperature handed in with the block holding its
    stamp (before it, as the node's hold and the replay's look-ahead do)."""
    n = len(t_ns)
    valid = np.zeros(n, dtype=np.bool_)
    out = np.full((n, 22), np.nan)
    k = 0
    for s in range(0, n, block):
        e = min(n, s + block)
        while k < len(temps) and temps[k][0] <= int(t_ns[e - 1]):
            core.add_temperature(*temps[k])
            k += 1
        b = core.add_imu_block(t_ns[s:e], imu[s:e])
        valid[s:e] = b.valid
        out[s:e][b.valid] = b.out[b.valid]
    return valid, out


def _run(t_ns: np.ndarray, imu: np.ndarray, block: int, with_temp: bool,
         temps_of: np.ndarray | None = None) -> tuple[NavCore, np.ndarray, np.ndarray]:
    """``temps_of``: the stamps the temperatures are taken from (default ``t_ns``)."""
    core = _core(with_temp)
    temps = _temps(t_ns if temps_of is None else temps_of) if with_temp else []
    valid, out = _feed(core, t_ns, imu, block, temps)
    return core, valid, out


def _imu() -> tuple[np.ndarray, np.ndarray]:
    d = _data()
    return d.t_ns.copy(), np.hstack([d.accel, d.rate])


def _same_as_blocks_of_one(t_ns: np.ndarray, imu: np.ndarray, block: int, with_temp: bool,
                           valid: np.ndarray, out: np.ndarray) -> None:
    if block == 1:
        return
    _, v1, o1 = _run(t_ns, imu, 1, with_temp)
    assert np.array_equal(v1, valid)
    assert np.abs(o1[v1] - out[valid]).max() <= SAME


@pytest.mark.parametrize("with_temp", [False, True], ids=["no_temperature", "temperature"])
@pytest.mark.parametrize("block", BLOCKS)
def test_a_gap_is_not_integrated_at_any_offset(block: int, with_temp: bool) -> None:
    for k in _offsets(block):
        t_ns, imu = _imu()
        t_ns[k:] += 2_000_000_000  # 2 s gap before sample k (threshold 0.5 s)
        core, valid, out = _run(t_ns, imu, block, with_temp)
        assert core.counters.resets_gap == 1, k
        assert valid[k - 50:k].all(), k  # navigating up to the gap
        # no solution from the gap on: the sample after it starts a new initialisation window
        assert not valid[k:k + N_INIT].any(), k
        assert core.phase is NavPhase.INITIALISING
        assert "gap of 2.00" in core.last_event
        assert np.isfinite(out[valid]).all()
        _same_as_blocks_of_one(t_ns, imu, block, with_temp, valid, out)


@pytest.mark.parametrize("with_temp", [False, True], ids=["no_temperature", "temperature"])
@pytest.mark.parametrize("block", BLOCKS)
def test_a_backward_jump_is_not_integrated_at_any_offset(block: int, with_temp: bool) -> None:
    """The stamps jump 1 s back at sample k (a looped bag): no step with a negative dt; a reset
    is counted and a new initialisation starts there."""
    for k in _offsets(block):
        t_ns, imu = _imu()
        t_ns[k:] -= 1_000_000_000
        core, valid, out = _run(t_ns, imu, block, with_temp)
        assert core.counters.resets_backwards == 1 and core.counters.resets_gap == 0, k
        assert valid[k - 50:k].all(), k
        assert not valid[k:k + N_INIT].any(), k
        assert core.phase is NavPhase.INITIALISING
        assert np.isfinite(out[valid]).all()
        _same_as_blocks_of_one(t_ns, imu, block, with_temp, valid, out)


def _same_without(k: int, t_ns: np.ndarray, imu: np.ndarray, with_temp: bool,
                  valid: np.ndarray, out: np.ndarray) -> None:
    """The solution equals the one of the same data (and temperatures) with sample ``k``
    removed (fed sample by sample)."""
    keep = np.ones(len(t_ns), dtype=np.bool_)
    keep[k] = False
    _, v2, o2 = _run(t_ns[keep], imu[keep], 1, with_temp, temps_of=t_ns)
    assert np.array_equal(valid[keep], v2), k
    assert np.abs(out[keep][v2] - o2[v2]).max() <= SAME, k


@pytest.mark.parametrize("with_temp", [False, True], ids=["no_temperature", "temperature"])
@pytest.mark.parametrize("block", BLOCKS)
def test_a_duplicate_stamp_is_refused_at_any_offset(block: int, with_temp: bool) -> None:
    for k in _offsets(block):
        t_ns, imu = _imu()
        t_ns[k] = t_ns[k - 1]
        core, valid, out = _run(t_ns, imu, block, with_temp)
        c = core.counters
        assert c.rejected_duplicate == 1 and c.resets_gap == 0 and c.resets_backwards == 0, k
        assert not valid[k] and valid[k - 50:k].all() and valid[k + 1:].all(), k
        _same_without(k, t_ns, imu, with_temp, valid, out)
        _same_as_blocks_of_one(t_ns, imu, block, with_temp, valid, out)


@pytest.mark.parametrize(("bad", "with_temp"), [("nan", False), ("nan", True),
                                                ("implausible", False)])
@pytest.mark.parametrize("block", BLOCKS)
@pytest.mark.parametrize("channel", range(6), ids=CHANNELS)
def test_one_bad_value_is_refused_on_every_channel_at_any_offset(
        channel: int, block: int, bad: str, with_temp: bool) -> None:
    """A NaN, or a reading beyond plausible_accel_m_s2 / plausible_rate_rad_s (150 m/s², 15
    rad/s against the defaults 100 and 10), on one channel of one sample."""
    value = np.nan if bad == "nan" else (150.0 if channel < 3 else 15.0)
    for k in _offsets(block):
        t_ns, imu = _imu()
        imu[k, channel] = value
        core, valid, out = _run(t_ns, imu, block, with_temp)
        c = core.counters
        assert (c.rejected_nonfinite, c.rejected_implausible) == (
            (1, 0) if bad == "nan" else (0, 1)), k
        assert not valid[k] and valid[k - 50:k].all() and valid[k + 1:].all(), k
        assert np.isfinite(out[valid]).all(), k  # one bad sample does not poison the solution
        _same_without(k, t_ns, imu, with_temp, valid, out)
        _same_as_blocks_of_one(t_ns, imu, block, with_temp, valid, out)


@pytest.mark.parametrize("block", (1, 6))
@pytest.mark.parametrize("channel", range(6), ids=CHANNELS)
def test_a_reading_exactly_at_the_plausible_limit_is_navigated(channel: int, block: int) -> None:
    """A reading of exactly plausible_accel_m_s2 / plausible_rate_rad_s (100 m/s², 10 rad/s) is
    not 'beyond' the limit: it is navigated like one a hair below it, by the compiled loop and
    by the sample-by-sample path alike (a loop that stopped at the limit handed the sample to a
    path that counted it navigated without integrating it)."""
    limit = 100.0 if channel < 3 else 10.0
    k = _offsets(block)[-1]
    runs = []
    for value in (limit, np.nextafter(limit, 0.0)):
        t_ns, imu = _imu()
        imu[k, channel] = value
        core, valid, out = _run(t_ns, imu, block, False)
        assert core.counters.rejected_implausible == 0 and valid[k:].all()
        runs.append(out)
    assert np.abs(runs[0][k:] - runs[1][k:]).max() <= 1e-6


# ---------------------------------------------------------------- temperature timeout
TIMEOUT_S = 0.7  # temperature_timeout_s (not the default 2 s)
PER_C = 0.003  # rad/s (and m/s²) per °C: a correction of several 1e-3 after 1–2 °C
STOP0 = N_INIT + 360  # the temperature stops 1.2 s into the navigation (1 °C above T_ref)
N_TIMEOUT = STOP0 + 30 + round(TIMEOUT_S * RATE_HZ) + 90


@cache
def _timeout_data() -> ImuData:
    return sim_board_imu("gyrating", N_TIMEOUT / RATE_HZ, seed=12, rest_s=1.5)


def _stale(t_ns: np.ndarray, stop: int) -> np.ndarray:
    """Samples whose last temperature (stamped at sample ``stop``) is older than the timeout,
    by the rule of the interface (|t − t_temp| > temperature_timeout_s)."""
    return (np.arange(len(t_ns)) > stop) & (np.abs(t_ns - t_ns[stop]) * 1e-9 > TIMEOUT_S)


def _timeout_case(block: int, stop: int) -> None:
    """Temperatures on every sample, rising 0.9 °C/s after the initialisation, until sample
    ``stop``; then the stream stops. Righting off, so the published rate is ω − b − k exactly
    (and the published specific force f − b − k)."""
    d = _timeout_data()
    t_ns, imu = d.t_ns.copy(), np.hstack([d.accel, d.rate])
    cfg = make_config(init_duration_s=INIT_S, compensation=True, righting=False,
                      temperature_timeout_s=TIMEOUT_S)
    core = NavCore(cfg, _linear_model(PER_C))
    t_s = t_ns * 1e-9
    temps = [(int(t_ns[i]), 25.0 + 0.9 * max(0.0, t_s[i] - 0.6)) for i in range(stop + 1)]
    valid, out = _feed(core, t_ns, imu, block, temps)
    assert valid[N_INIT + 1:].all() and core.compensating
    assert core.last_init is not None and core.last_init.temperature_ref_c == 25.0
    gb = np.array(core.gyro_bias_rad_s)
    ab = np.array(core.accel_bias_m_s2)
    raw_rate = imu[:, 3:6] - gb  # what is published without compensation (righting off)
    raw_acc = imu[:, 0:3] - ab
    stale = _stale(t_ns, stop)
    fresh = (np.arange(len(t_ns)) >= stop) & ~stale
    assert fresh.sum() >= 0.6 * RATE_HZ and stale.sum() > block
    # still compensated while fresh: k = PER_C · (T_last − T_ref) ≠ 0 on every channel
    k = PER_C * (temps[-1][1] - 25.0)
    assert k > 2e-3
    # (about k: the model's correction relative to the reference; how exactly it weighs the
    # mean temperature is the compensation tests' business)
    assert (np.abs(raw_rate[fresh] - out[fresh, 16:19] - k) <= 0.1 * k).all()
    assert (np.abs(raw_acc[fresh] - out[fresh, 19:22] - k) <= 0.1 * k).all()
    # the fallback: no correction from the first sample past the timeout on
    assert np.abs(raw_rate[stale] - out[stale, 16:19]).max() <= SAME
    assert np.abs(raw_acc[stale] - out[stale, 19:22]).max() <= SAME


@pytest.mark.parametrize("block", BLOCKS)
def test_temperature_timeout_drops_a_nonzero_compensation_at_any_offset(block: int) -> None:
    """The last temperature moved over a block length of samples: the first sample past the
    timeout falls at every offset inside a block."""
    t_ns = _timeout_data().t_ns
    crossings = set()
    for stop in range(STOP0, STOP0 + block):
        first_stale = int(np.argmax(_stale(t_ns, stop)))
        crossings.add(first_stale % block)
        _timeout_case(block, stop)
    assert len(crossings) == block
