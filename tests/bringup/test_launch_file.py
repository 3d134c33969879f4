"""launch/ins.launch.py (for full ROS installs; `launch` is not installable here) is valid
Python and names only executables, parameter files and parameters that exist."""

from __future__ import annotations

import ast
import re

from harness import repo_root
from ins_common.config import load_node_params

LAUNCH = repo_root() / "src" / "ins_bringup" / "launch" / "ins.launch.py"


def _calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and isinstance(n.func, ast.Name) and n.func.id == name]


def _kw(call: ast.Call, key: str) -> ast.expr | None:
    return next((k.value for k in call.keywords if k.arg == key), None)


def test_launch_file_names_only_what_exists() -> None:
    tree = ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description"
               for n in tree.body)
    nodes = _calls(tree, "Node")
    assert len(nodes) == 3
    seen = set()
    for call in nodes:
        pkg = ast.literal_eval(_kw(call, "package"))  # type: ignore[arg-type]
        exe = ast.literal_eval(_kw(call, "executable"))  # type: ignore[arg-type]
        setup = (repo_root() / "src" / pkg / "setup.py").read_text()
        # console scripts go through ins_common.ros.entry (signals handled from the first moment)
        assert re.search(rf'"{exe} = [\w.]+:\w+"', setup), f"{pkg} has no executable {exe}"
        seen.add(exe)
        params = _kw(call, "parameters")
        assert isinstance(params, ast.List)
        cfg_call, overrides = params.elts
        assert isinstance(cfg_call, ast.Call)
        cfg_pkg, cfg_file = (ast.literal_eval(a) for a in cfg_call.args)
        path = repo_root() / "src" / cfg_pkg / "config" / cfg_file
        assert path.is_file(), path
        declared = set(load_node_params(path))
        assert isinstance(overrides, ast.Dict)
        for key in overrides.keys:
            assert isinstance(key, ast.Constant)
            assert key.value in declared, f"{exe}: unknown parameter {key.value}"
    assert seen == {"daq_node", "gps_node", "strapdown_node"}
    # The recorder is the `ins` program of this package.
    setup = (repo_root() / "src" / "ins_bringup" / "setup.py").read_text()
    assert '"ins = ins_common.ros.entry:ins"' in setup  # which runs ins_bringup.cli
    assert "share/\" + PACKAGE + \"/launch\"" in setup
