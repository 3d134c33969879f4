"""Finding and reading the project's YAML configuration (pure; no rclpy).

Node parameter files use the ROS 2 parameter-file layout, with the wildcard node key so that a
file applies to its node in any namespace and under any name::

    /**:
      ros__parameters:
        rate_hz: 300.0

The files in the repository's ``config/`` directory are the single copy of every default; each
package installs the files it uses under ``share/<package>/config``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from ins_common.errors import ConfigError

__all__ = ["config_path", "load_node_params", "load_yaml", "share_dir"]


def share_dir(package: str) -> Path:
    """The installed ``share/<package>`` directory.

    Uses the ament index (``AMENT_PREFIX_PATH``) like ``ros2 run`` does; when the index is not
    set up (e.g. tests importing from the source tree), the repository's layout is used: the
    source tree's ``config/`` holds the same files.
    """
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if not prefix:
            continue
        candidate = Path(prefix) / "share" / package
        if (candidate / "package.xml").is_file():
            return candidate
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidate = parent / "src" / package
        if (candidate / "package.xml").is_file():
            return candidate
    raise ConfigError(
        f"cannot find the share directory of package '{package}': build the workspace "
        "(bash scripts/setup.sh) and source scripts/env.sh"
    )


def config_path(package: str, filename: str) -> Path:
    """Path of an installed configuration file ``share/<package>/config/<filename>``."""
    path = share_dir(package) / "config" / filename
    if not path.is_file():
        raise ConfigError(f"configuration file not found: {path}")
    return path


def load_yaml(path: str | os.PathLike[str]) -> Any:
    """Read a YAML file; a missing or malformed file is a :class:`ConfigError`."""
    p = Path(path)
    try:
        with p.open("r", encoding="utf-8") as fh:
            return yaml.safe_load(fh)
    except FileNotFoundError:
        raise ConfigError(f"configuration file not found: {p}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"malformed YAML in {p}: {exc}".replace("\n", " ")) from None


def load_node_params(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``ros__parameters`` mapping of a node parameter file (wildcard or named node key)."""
    data = load_yaml(path)
    if not isinstance(data, dict) or len(data) != 1:
        raise ConfigError(f"{path}: expected one node key with 'ros__parameters'")
    (body,) = data.values()
    if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
        raise ConfigError(f"{path}: expected '<node>: ros__parameters: {{...}}'")
    params: dict[str, Any] = body["ros__parameters"]
    return params
