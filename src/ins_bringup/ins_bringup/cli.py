"""The ``ins`` command: one program with subcommands (see INTERFACE.md, "Command line").

Each subcommand lives in the package that owns its work and exposes two functions,
``add_arguments(parser)`` and ``run(args) -> int``; this module only dispatches. Modules are
imported lazily so ``ins info`` does not pay for rclpy, and a user-facing error
(:class:`ins_common.errors.InsError`) is printed as one line with a non-zero exit code.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from ins_common.errors import InsError
from ins_common.ros.signals import exit_on_signals_while_starting

__all__ = ["COMMANDS", "main"]

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("ins_bringup.demo", "run the whole graph on the simulated board, record, summarise"),
    "report": ("ins_bringup.report", "drift table and plot of a recorded run"),
    "bringup": ("ins_bringup.bringup", "start the whole graph (simulation or hardware)"),
    "record": ("ins_bag.recorder", "record topics to a rosbag2-compatible MCAP bag"),
    "play": ("ins_bag.player", "play a bag back onto the graph with its original timing"),
    "info": ("ins_bag.info", "topics, types, counts, rates, duration of a bag"),
    "recover": ("ins_bag.recover", "rewrite a bag cut short as a clean, indexed file"),
    "replay": ("ins_nav_core.replay", "run the navigation offline over a bag, write its outputs"),
    "calibrate": ("ins_calib.calibrate", "calibrate accelerometers, gyros, temperature from a bag"),
    "allan": ("ins_calib.allan_cli", "Allan deviation and noise terms of a static recording"),
    "simulate": ("ins_calib.simulate", "write a recording of the simulated board offline"),
    "cockpit": ("ins_cockpit.cli", "the live cockpit page: horizon, compass, track, buttons"),
    "foxglove": ("ins_cockpit.foxglove_live", "the graph's topics live in Foxglove (WebSocket)"),
}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ins", description="Low-cost strapdown INS (ROS 2 Jazzy): demo, record, replay, bags."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        # Subcommand arguments are added on demand (see main) to keep start-up cheap.
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # Localhost-only DDS discovery unless the user chose otherwise (INTERFACE.md).
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    args_list = list(sys.argv[1:] if argv is None else argv)
    parser = _parser()
    if args_list and args_list[0] in COMMANDS:
        name = args_list[0]
        # A stop signal while the subcommand's modules load (rclpy, numpy: a second or more)
        # ends ``ins`` at once with exit code 0 (nothing is open yet); the subcommand then
        # installs its own handling (StopSignals) or runs with the process's dispositions.
        startup = exit_on_signals_while_starting()
        try:
            module = importlib.import_module(COMMANDS[name][0])
            sub = argparse.ArgumentParser(prog=f"ins {name}", description=COMMANDS[name][1])
            module.add_arguments(sub)
            args = sub.parse_args(args_list[1:])
        finally:
            startup.end()
        try:
            code: int = module.run(args)
            sys.stdout.flush()
        except InsError as exc:
            print(f"ins {name}: error: {exc}", file=sys.stderr)
            return exc.exit_code
        except KeyboardInterrupt:
            return 130
        except BrokenPipeError:
            # the reader went away (``ins info BAG | head``): stop quietly
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
        return code
    parser.parse_args(args_list)  # prints usage / errors for unknown commands
    return 2


if __name__ == "__main__":
    sys.exit(main())
