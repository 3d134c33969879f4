"""``ins simulate SCENARIO -o BAG``: a recording of the simulated board, written offline.

The simulated board (``daq_node``'s ``backend: sim``, :mod:`ins_daq_driver.sim_source`) on an
``ins_sim`` scenario, as fast as the machine allows, into a bag with ``/imu/data_raw``,
``/imu/temperature`` and ``/imu/board_calibration`` — the demo input of ``ins calibrate`` and
``ins allan`` (:mod:`ins_calib.simbag`). ``--temperature chamber`` runs the climate-chamber
profile (its length is the recording's unless ``--duration`` is given).
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

from ins_calib.errors import CalibError

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ins_sim.trajectory import SCENARIOS

    p.add_argument("scenario", choices=SCENARIOS, help="truth scenario (ins_sim)")
    p.add_argument("-o", "--output", required=True, metavar="BAG.mcap", help="bag to write")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="length, s (default: the scenario's or the chamber profile's; "
                        "60 s for a static scenario)")
    p.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="sample rate, Hz")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated board")
    p.add_argument("--board", default=None, metavar="BOARD.yaml",
                   help="board file (default: the installed board_eth2000.yaml)")
    p.add_argument("--temperature", choices=("constant", "warmup", "chamber"),
                   default="constant", help="board air temperature profile")
    p.add_argument("--temp-start", type=float, default=None, metavar="C",
                   help="constant value / warm-up start / first chamber level, °C "
                        "(default 25; chamber 40)")
    p.add_argument("--temp-end", type=float, default=None, metavar="C",
                   help="warm-up end / last chamber level, °C (default: warm-up 40, chamber 20)")
    p.add_argument("--chamber-step", type=float, default=10.0, metavar="C",
                   help="chamber step between levels, °C")
    p.add_argument("--chamber-hold", type=float, default=250.0, metavar="S",
                   help="chamber hold at each level, s")
    p.add_argument("--chamber-ramp", type=float, default=2.0, metavar="C_PER_MIN",
                   help="chamber ramp rate, °C/min")
    p.add_argument("--no-quantise", action="store_true",
                   help="an ideal ADC (no 12-bit quantisation): sensor noise below one ADC "
                        "step becomes visible to ins allan")
    p.add_argument("--namespace", default="", help="topic namespace, e.g. /robot1")


def _chamber_length_s(profile: object) -> float:
    lv = profile.levels()  # type: ignore[attr-defined]
    ramps = sum(abs(b - a) for a, b in itertools.pairwise(lv)) / \
        profile.ramp_c_per_min * 60.0  # type: ignore[attr-defined]
    return float(len(lv) * profile.hold_s + ramps)  # type: ignore[attr-defined]


def run(args: argparse.Namespace) -> int:
    from ins_calib.simbag import simulate, write_bag
    from ins_daq_driver.board import load_board
    from ins_daq_driver.sim_source import TemperatureProfile
    from ins_sim.trajectory import make_trajectory

    if not 10.0 <= args.rate <= 2000.0:
        raise CalibError("--rate must be 10 … 2000 Hz")
    if args.seed < 0:
        raise CalibError("--seed must be ≥ 0")
    start = args.temp_start if args.temp_start is not None else (
        40.0 if args.temperature == "chamber" else 25.0)
    end = args.temp_end if args.temp_end is not None else (
        20.0 if args.temperature == "chamber" else 40.0)
    profile = TemperatureProfile(kind=args.temperature, start_c=start, end_c=end,
                                 step_c=args.chamber_step, hold_s=args.chamber_hold,
                                 ramp_c_per_min=args.chamber_ramp)
    duration = args.duration
    if duration is None:
        if args.temperature == "chamber":
            duration = _chamber_length_s(profile)
        elif args.scenario.startswith("static"):
            duration = 60.0
        else:
            duration = make_trajectory(args.scenario).duration_s
    if not 1.0 <= duration <= 48 * 3600.0:
        raise CalibError("--duration must be 1 s … 48 h")
    board = load_board(args.board) if args.board else None
    rec = simulate(args.scenario, duration, args.rate, args.seed, board=board,
                   temperature=profile, quantise=not args.no_quantise)
    out = Path(args.output)
    if out.parent and not out.parent.exists():
        raise CalibError(f"directory {out.parent} does not exist")

    def progress(done: int, total: int) -> None:
        if sys.stderr.isatty():
            print(f"\r  writing {done}/{total} samples", end="", file=sys.stderr, flush=True)

    write_bag(out, rec, namespace=args.namespace, progress=progress)
    if sys.stderr.isatty():
        print(file=sys.stderr)
    print(f"ins simulate: {args.scenario}, {duration:.0f} s at {args.rate:g} Hz, seed "
          f"{args.seed}, temperature {args.temperature}"
          f"{', no quantisation' if args.no_quantise else ''} → {out} ({len(rec.t_ns)} samples)")
    return 0
