"""Every `ins …` command line shown in the README parses with the real argument parser (the
commands themselves run in the CLI tests of each area), and the two set-up commands exist."""

from __future__ import annotations

import argparse
import importlib
import re
import shlex

from harness import repo_root
from ins_bringup.cli import COMMANDS

README = repo_root() / "README.md"


def _command_lines() -> list[str]:
    """`ins …` lines of code blocks and `ins …` spans of the prose (not the usage tables with
    placeholders in brackets)."""
    text = README.read_text()
    candidates: list[str] = []
    in_block = False
    for raw in text.splitlines():
        if raw.strip().startswith("```"):
            in_block = not in_block
            continue
        if in_block or raw.startswith("    "):
            candidates.append(raw.strip().split("  #")[0].strip())
        elif not raw.lstrip().startswith("|"):
            candidates += re.findall(r"`(ins [^`]+)`", raw)
    return [c for c in candidates
            if re.match(r"^ins [a-z]+( |$)", c) and "…" not in c and "[" not in c
            and "BAG" not in c and "IN.mcap" not in c and len(c.split()) > 2]


def test_readme_commands_parse() -> None:
    lines = _command_lines()
    assert len(lines) >= 8, lines
    seen = set()
    for line in lines:
        argv = shlex.split(line)[1:]
        name = argv[0]
        assert name in COMMANDS, f"README shows an unknown command: {line}"
        module = importlib.import_module(COMMANDS[name][0])
        parser = argparse.ArgumentParser(prog=f"ins {name}", exit_on_error=False)
        module.add_arguments(parser)
        try:
            parser.parse_args(argv[1:])
        except (argparse.ArgumentError, SystemExit) as exc:
            raise AssertionError(f"README command does not parse: {line}: {exc}") from None
        seen.add(name)
    # Every subcommand appears in the README.
    assert set(COMMANDS) <= {w for line in README.read_text().splitlines()
                             for w in re.findall(r"`ins ([a-z]+)", line)} | seen


def test_readme_setup_commands_exist() -> None:
    text = README.read_text()
    assert "bash scripts/demo.sh" in text and "bash scripts/test.sh" in text
    assert (repo_root() / "scripts" / "demo.sh").is_file()
    assert "scripts/test.sh" in (repo_root() / ".ci" / "run").read_text()
