"""``ros2msg`` schema text as rosbag2 writes it into MCAP files (pure; no rclpy).

rosbag2 stores, per message type, the *complete* message definition: the type's own ``.msg``
file verbatim, then every type it depends on, recursively and each once, each preceded by a
two-line delimiter::

    <text of pkg/msg/Root.msg>
    ================================================================================
    MSG: dep_pkg/Dep
    <text of dep_pkg/msg/Dep.msg>

Dependencies of one definition are the non-primitive field types of its lines (a field line is
``TYPE[array] name``; a type without a package is in the package of the definition that uses
it), visited in sorted order, depth first; a type already emitted anywhere in the text is not
emitted again. Before each delimiter a newline is appended to the text so far (so a file that ends
with a newline gives one empty line before the delimiter). The ``.msg`` files are found in the
``share/<pkg>/msg`` directories of the ament prefixes (``AMENT_PREFIX_PATH`` and the Python
environment's own prefix, where the ROS wheels install them).

Type names: ``pkg/msg/Type`` is the ROS 2 name (the MCAP schema name, as rosbag2 writes it);
``pkg/Type`` is the short form used inside definitions. :func:`normalize_type` accepts both.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

from ins_bag.errors import SchemaNotFoundError

__all__ = [
    "DELIMITER",
    "PRIMITIVE_TYPES",
    "find_definition_file",
    "has_header",
    "message_definition",
    "normalize_type",
    "share_dirs",
    "short_type",
    "type_hash",
]

DELIMITER = "=" * 80 + "\n"

# Field types that are not messages (rosbag2's list; bounded strings never match the regex).
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string",
})

# A field line: optional leading whitespace, the type (with package), optional array suffix,
# whitespace. Comment lines start with '#' and never match.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_2 = re.compile(rf"^({_NAME})/({_NAME})$")
_TYPE_3 = re.compile(rf"^({_NAME})/({_NAME})/({_NAME})$")


def normalize_type(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``; other names are an error."""
    if m := _TYPE_3.match(type_name):
        return type_name
    if m := _TYPE_2.match(type_name):
        return f"{m.group(1)}/msg/{m.group(2)}"
    raise SchemaNotFoundError(f"message type name not understood: {type_name!r}")


def short_type(type_name: str) -> str:
    """``pkg/msg/Type`` -> ``pkg/Type`` (the form used inside definitions)."""
    pkg, ns, name = normalize_type(type_name).split("/")
    return f"{pkg}/{name}" if ns == "msg" else f"{pkg}/{ns}/{name}"


def share_dirs() -> list[Path]:
    """``share`` directories searched for definitions, in order of precedence."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix, sys.base_prefix]
    seen: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / "share"
        if share.is_dir() and share not in seen:
            seen.append(share)
    return seen


@functools.lru_cache(maxsize=512)
def find_definition_file(type_name: str, extension: str = ".msg") -> Path:
    """The installed ``share/<pkg>/<ns>/<Type><extension>`` of a type."""
    pkg, ns, name = normalize_type(type_name).split("/")
    for share in share_dirs():
        candidate = share / pkg / ns / f"{name}{extension}"
        if candidate.is_file():
            return candidate
    raise SchemaNotFoundError(
        f"no installed definition {pkg}/{ns}/{name}{extension} (searched the share directories "
        "of AMENT_PREFIX_PATH and the Python environment): install the message package"
    )


def _dependencies(text: str, package: str) -> list[str]:
    deps: set[str] = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in PRIMITIVE_TYPES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


@functools.lru_cache(maxsize=256)
def message_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition text of ``type_name``, as rosbag2 writes it."""
    root = short_type(type_name)
    seen: set[str] = set()

    def append(t: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaNotFoundError(f"definition of {type_name} nests too deeply")
        path = find_definition_file(t)
        text = path.read_bytes().decode("utf-8")
        out = text
        for dep in _dependencies(text, t.split("/")[0]):
            if dep in seen:
                continue
            seen.add(dep)
            out += "\n" + DELIMITER + f"MSG: {dep}\n" + append(dep, depth - 1)
        return out

    return append(root, 50)


@functools.lru_cache(maxsize=256)
def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` from its installed ``.json`` type description.

    Returns ``""`` when the description is not installed (rosbag2 writes an empty hash then).
    """
    full = normalize_type(type_name)
    try:
        path = find_definition_file(full, ".json")
        data = json.loads(path.read_text(encoding="utf-8"))
    except (SchemaNotFoundError, OSError, ValueError):
        return ""
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""


@functools.lru_cache(maxsize=256)
def has_header(type_name: str) -> bool:
    """True when the first field of the type is a ``std_msgs/Header`` (then CDR bytes 4..12 are
    the header stamp)."""
    text = find_definition_file(short_type(type_name)).read_text(encoding="utf-8")
    pkg = normalize_type(type_name).split("/")[0]
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if "=" in line:
            continue  # a constant
        field_type = line.split()[0]
        if "/" not in field_type:
            field_type = f"{pkg}/{field_type}"
        return field_type in ("std_msgs/Header", "std_msgs/msg/Header")
    return False
