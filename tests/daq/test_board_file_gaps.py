"""Board-file cases the mutation run of ``ins_daq_driver.board`` found untested
(docs/mutation.md): the channel-index constants against the file's channel order, the
temperature-sensor section read, and the error that names the expected board axis."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

from ins_common.errors import ConfigError
from ins_daq_driver.board import (
    ACCEL_CHANNELS,
    CHANNEL_NAMES,
    RATE_CHANNELS,
    TEMP_CHANNEL,
    load_board,
    parse_board,
)

BOARD_YAML = Path(__file__).resolve().parents[2] / "config" / "board_eth2000.yaml"


def test_channel_index_constants_match_the_board() -> None:
    board = load_board(BOARD_YAML)
    assert [board.channels[i].quantity for i in ACCEL_CHANNELS] == ["accel"] * 3
    assert [board.channels[i].quantity for i in RATE_CHANNELS] == ["rate"] * 3
    assert board.channels[TEMP_CHANNEL].quantity == "temperature"
    assert [CHANNEL_NAMES[i] for i in (*ACCEL_CHANNELS, *RATE_CHANNELS, TEMP_CHANNEL)] == [
        "ax", "ay", "az", "wx", "wy", "wz", "T"]


def test_the_temperature_sensor_section_is_read() -> None:
    board = load_board(BOARD_YAML)
    ad780 = board.temperature_sensors["ad780"]
    assert (ad780.noise_c, ad780.offset_c) == (0.02, 0.0)


@pytest.mark.parametrize(("name", "wrong", "expected"), [("az", "x", "z"), ("wz", "y", "z"),
                                                         ("wy", "x", "y")])
def test_a_board_axis_out_of_channel_order_names_the_expected_one(name: str, wrong: str,
                                                                   expected: str) -> None:
    data = copy.deepcopy(yaml.safe_load(BOARD_YAML.read_text()))
    data["channels"][name]["board_axis"] = wrong
    with pytest.raises(ConfigError) as info:
        parse_board(data)
    assert f"'channels.{name}.board_axis' must be {expected} (channel order)" in str(info.value)


@pytest.mark.parametrize(("bits", "ok"), [(7, False), (8, True), (12, True), (24, True),
                                          (25, False), (True, False), (12.0, False)])
def test_adc_bits_are_an_integer_from_8_to_24(bits: object, ok: bool) -> None:
    """Both ends of the documented range, and what is not an integer (YAML's true, 12.0)."""
    data = yaml.safe_load(BOARD_YAML.read_text())
    data["adc"]["bits"] = bits
    if ok:
        assert parse_board(copy.deepcopy(data)).bits == bits
    else:
        with pytest.raises(ConfigError, match=r"'adc.bits' must be an integer 8…24"):
            parse_board(data)


@pytest.mark.parametrize("v_max", [0.0, -1.0])
def test_adc_v_max_must_exceed_v_min(v_max: float) -> None:
    """Equal or below v_min (0 V in the file): refused, whatever the YAML objects are."""
    data = yaml.safe_load(BOARD_YAML.read_text())
    data["adc"]["v_max"] = v_max
    with pytest.raises(ConfigError, match=r"'adc.v_max' must be greater than 'adc.v_min'"):
        parse_board(data)
