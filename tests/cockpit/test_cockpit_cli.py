"""``ins cockpit`` as a command: config/cockpit.yaml agrees with the node's parameters and is
commented; another address than loopback is one line and a non-zero exit; --allow-remote
prints the token the requests then need."""

from __future__ import annotations

import re
import subprocess
import time
import urllib.error
import urllib.request

import pytest

from harness import ProcessManager, repo_root, workspace_env
from ins_cockpit.cockpit_node import PARAMS
from ins_common.config import load_node_params
from ins_common.ros.params import validate_value

INS = repo_root() / "ros2_ws" / "install" / "ins_bringup" / "lib" / "ins_bringup" / "ins"


def test_config_keys_are_the_parameters_and_commented() -> None:
    path = repo_root() / "config" / "cockpit.yaml"
    values = load_node_params(path)
    declared = {p.name: p for p in PARAMS}
    assert set(values) == set(declared)
    lines = path.read_text().splitlines()
    for key, spec in declared.items():
        validate_value(spec, values[key])
        idx = next(i for i, line in enumerate(lines) if re.match(rf"\s+{key}:", line))
        assert "#" in lines[idx].split(":", 1)[1] or lines[idx - 1].strip().startswith("#"), key


def test_a_non_loopback_host_is_one_line_and_refused() -> None:
    res = subprocess.run([str(INS), "cockpit", "--host", "0.0.0.0", "--port", "0"],
                         capture_output=True, text=True, env=workspace_env(), timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0 and "--allow-remote" in res.stderr


@pytest.mark.integration
def test_allow_remote_prints_the_token_every_request_needs(procs: ProcessManager) -> None:
    proc = procs.start("ins_bringup", "ins", ["cockpit", "--port", "0", "--allow-remote"],
                       name="cockpit")
    deadline = time.monotonic() + 30
    while not re.search(r"access token (\S+)", proc.output()) and time.monotonic() < deadline:
        assert proc.running(), proc.output()
        time.sleep(0.05)
    token = re.search(r"access token (\S+)", proc.output())
    url = re.search(r"ins cockpit: (http://\S+)", proc.output())
    assert token and url and f"token={token.group(1)}" in url.group(1)
    base = url.group(1).split("?")[0]
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(base + "api/state", timeout=10)
    assert err.value.code == 403
    req = urllib.request.Request(base + "api/state", headers={"X-Cockpit-Token": token.group(1)})
    with urllib.request.urlopen(req, timeout=10) as r:
        assert r.status == 200
    assert procs.stop(proc) == 0
    assert re.search(r"served \d+ updates over 0 connection\(s\); 0 service call", proc.output())
