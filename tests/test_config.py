"""config/ is the single copy of every default: YAML keys and declared parameters agree, every
key is documented, and the contract's defaults (INTERFACE.md) hold."""

from __future__ import annotations

import importlib
import re

import pytest

from harness import repo_root
from ins_common.config import load_node_params

NODES = [
    ("ins_daq_driver.daq_node", "daq_node.yaml"),
    ("ins_gps_bridge.gps_node", "gps_node.yaml"),
    ("ins_nav_core.strapdown_node", "strapdown_node.yaml"),
]

CONTRACT = {
    "daq_node.yaml": {"backend": "sim", "rate_hz": 300.0, "frame_id": "imu_link",
                      "sim_scenario": "static_level", "sim_seed": 0},
    "gps_node.yaml": {"baud": 9600, "frame_id": "gps"},
    "strapdown_node.yaml": {"mechanisation": "euler", "righting": True, "auto_initialize": True,
                            "init_duration_s": 5.0, "init_mode": "assume_level",
                            "initial_heading_deg": 90.0, "gravity": 9.80665},
}


@pytest.mark.parametrize(("module", "filename"), NODES)
def test_yaml_and_declared_parameters_agree(module: str, filename: str) -> None:
    mod = importlib.import_module(module)
    declared = {p.name: p for p in mod.PARAMS}
    values = load_node_params(repo_root() / "config" / filename)
    assert set(values) == set(declared)
    for name, spec in declared.items():
        assert spec.description.strip(), f"{name} has no description"
        # The default itself passes the declared type and range.
        from ins_common.ros.params import validate_value

        validate_value(spec, values[name])


@pytest.mark.parametrize(("module", "filename"), NODES)
def test_every_key_is_commented(module: str, filename: str) -> None:
    lines = (repo_root() / "config" / filename).read_text().splitlines()
    values = load_node_params(repo_root() / "config" / filename)
    for key in values:
        idx = next(i for i, line in enumerate(lines) if re.match(rf"\s+{key}:", line))
        inline = "#" in lines[idx].split(":", 1)[1]
        above = idx > 0 and lines[idx - 1].strip().startswith("#")
        assert inline or above, f"{filename}: key '{key}' has no comment"


@pytest.mark.parametrize("filename", sorted(CONTRACT))
def test_contract_defaults(filename: str) -> None:
    values = load_node_params(repo_root() / "config" / filename)
    for key, expected in CONTRACT[filename].items():
        assert values[key] == expected, f"{filename}: {key}"
        assert type(values[key]) is type(expected), f"{filename}: {key} type"


def test_installed_config_is_the_repository_config() -> None:
    """Each package's config/ only links to the top-level files (one copy of each default)."""
    for link in (repo_root() / "src").glob("*/config/*.yaml"):
        assert link.is_symlink(), f"{link} must be a symlink into config/"
        assert link.resolve().parent == (repo_root() / "config").resolve()
