"""The paper's modes as named presets (issue 17): files installed, applied by ins replay and
ins bringup before the user's own files, unknown names refused in one line."""

from __future__ import annotations

import argparse

import pytest

from ins_bringup.bringup import add_arguments, options_from_args
from ins_common.config import load_node_params
from ins_common.errors import ConfigError
from ins_nav_core.params import PRESETS, preset_path
from ins_nav_core.replay import load_params


def test_every_preset_is_installed_and_names_only_node_parameters() -> None:
    defaults = load_params(None, [])
    for name in PRESETS:
        values = load_node_params(preset_path(name))
        assert values and set(values) <= set(defaults), name


def test_replay_applies_the_preset_before_params_and_set() -> None:
    reg = load_params(None, [], "paper_regulated")
    unreg = load_params(None, [], "paper_unregulated")
    assert (reg["righting"], reg["righting_gate"], reg["zupt"], reg["gps_aiding"]) == (
        True, "accel", False, False)
    assert (unreg["righting"], unreg["righting_gate"], unreg["zupt"], unreg["gps_aiding"]) == (
        False, "accel", False, False)
    assert load_params(None, [], "paper") == reg
    # --set wins over the preset
    assert load_params(None, ["righting=true"], "paper_unregulated")["righting"] is True
    # the defaults are not a paper mode
    d = load_params(None, [])
    assert d["righting_gate"] == "innovation" and d["zupt"] is True


def test_an_unknown_preset_is_one_clear_error() -> None:
    with pytest.raises(ConfigError, match="unknown preset 'table4'; one of paper_regulated"):
        preset_path("table4")


def test_bringup_gives_the_preset_file_to_strapdown_node_first() -> None:
    p = argparse.ArgumentParser()
    add_arguments(p)
    opts = options_from_args(p.parse_args(["--preset", "paper_unregulated"]))
    assert opts.params_files["strapdown_node"][0] == preset_path("paper_unregulated")
