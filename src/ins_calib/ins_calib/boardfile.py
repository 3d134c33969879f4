"""Calibration results written into a board file (``--write-board``; pure).

The board file's calibration part converts each channel as
``value = zero_value + (v − zero_v) / (gain · sensitivity)``. A fitted per-axis model
``m = s·f + b`` of data converted with that file (imu_link, SI) is absorbed by

    sensitivity_v_per_unit ← s · sensitivity_v_per_unit,    zero_v ← zero_v + b · (V per SI)

on the board channel behind each imu_link axis (``axis_map``: imu axis i = sign · board axis j,
so the board channel's bias is sign · b_i; the scale factor has no sign). Data converted with
the new file then reads f on every axis. Cross-axis terms have no place in a board file and are
left out (the command says so). Only the two numbers of each channel's entry change: the rest of
the text — comments, the simulation truth — is kept as it is, and the result is validated with
``ins_daq_driver.board.parse_board``.
"""

from __future__ import annotations

import re

import numpy as np
import yaml
from numpy.typing import NDArray

from ins_calib.errors import CalibError

__all__ = ["updated_board_text"]

Array = NDArray[np.float64]


def _entry_span(text: str, name: str) -> tuple[int, int]:
    """Start and end (after the closing brace) of the flow mapping of channel ``name``."""
    m = re.search(rf"^\s+{re.escape(name)}:\s*\{{", text, flags=re.MULTILINE)
    if m is None:
        raise CalibError(f"board file: channel '{name}' is not a one-entry flow mapping "
                         "(name: {...}); edit the file by hand")
    end = text.index("}", m.end())
    return m.end(), end


def _set_number(body: str, key: str, value: float, name: str) -> str:
    pat = re.compile(rf"(\b{key}:\s*)([-+0-9.eE]+)")
    if len(pat.findall(body)) != 1:
        raise CalibError(f"board file: channel '{name}' has no single '{key}' to update")
    return pat.sub(lambda m: f"{m.group(1)}{value:.6g}", body)


def updated_board_text(board_text: str, quantity: str, scale: Array, bias_si: Array) -> str:
    """The board file text with the accel (``quantity='accel'``) or rate channels recalibrated."""
    from ins_daq_driver.board import parse_board

    try:
        board = parse_board(yaml.safe_load(board_text), source_text=board_text)
    except Exception as exc:  # a board file that does not parse: one line
        raise CalibError(f"cannot read the board file: {exc}".replace("\n", " ")) from None
    first = 0 if quantity == "accel" else 3
    v_per_si = board.v_per_si()
    R = board.imu_from_board
    text = board_text
    new_sens: dict[str, float] = {}
    new_zero: dict[str, float] = {}
    for i in range(3):
        j = int(np.flatnonzero(R[i])[0])
        sign = float(R[i, j])
        ch = board.channels[first + j]
        if not (np.isfinite(scale[i]) and np.isfinite(bias_si[i]) and scale[i] > 0):
            continue
        new_sens[ch.name] = ch.sensitivity_v_per_unit * float(scale[i])
        new_zero[ch.name] = ch.zero_v + sign * float(bias_si[i]) * float(v_per_si[first + j])
        a, b = _entry_span(text, ch.name)
        body = _set_number(text[a:b], "sensitivity_v_per_unit", new_sens[ch.name], ch.name)
        body = _set_number(body, "zero_v", new_zero[ch.name], ch.name)
        text = text[:a] + body + text[b:]
    check = parse_board(yaml.safe_load(text), source_text=text)
    for ch in check.channels:
        if ch.name in new_sens and not (
                np.isclose(ch.sensitivity_v_per_unit, new_sens[ch.name], rtol=1e-5)
                and np.isclose(ch.zero_v, new_zero[ch.name], atol=1e-5)):
            raise CalibError(f"board file: updating channel '{ch.name}' failed; edit by hand")
    return text
