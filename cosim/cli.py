"""The command line: `python -m cosim COMMAND ...`."""
from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from interface.config import ConfigError

from .batch import add_batch_command
from .compare import add_compare_command
from .course import add_course_command
from .master import CosimError, add_simulate_command, parse_fmu_overrides
from .reference import add_reference_command
from .run import CONTROLLERS, SUCCESS, run_scenario
from .standalone import ALGORITHMS

# Exit codes: the run reached its expected end; it did not (timeout, tipped over); it faulted or
# its input was bad.
EXIT_OK, EXIT_NOT_REACHED, EXIT_FAULT = 0, 1, 2


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cosim", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="run one scenario file")
    run.add_argument("scenario", help="scenario TOML file")
    run.add_argument("--standalone", action="store_true", help="plant and controller in one process, no FMUs")
    run.add_argument("--out", help="output folder (default results/runs/<name>-<timestamp>/)")
    run.add_argument("--controller", choices=CONTROLLERS, default="situational")
    run.add_argument("--algorithm", choices=ALGORITHMS, default="gauss-seidel",
                     help="exchange order: gauss-seidel (the controller acts on the sensors of the same step) "
                          "or jacobi (one step of latency, as libcosim)")
    run.add_argument("--no-plots", action="store_true", help="skip the filmstrip and the signal plot")
    run.add_argument("--fmu", action="append", default=[], metavar="NAME=PATH",
                     help="cosim: put another FMU in place of component NAME (plant or controller); repeatable")
    run.set_defaults(handler=_run)

    add_simulate_command(commands)
    add_batch_command(commands)
    add_course_command(commands)
    add_compare_command(commands)
    add_reference_command(commands)

    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except (ConfigError, CosimError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_FAULT


def _run(args: argparse.Namespace) -> int:
    if args.standalone and args.fmu:
        raise ConfigError("command line", "--fmu", "swapping FMUs needs the cosim coupling (drop --standalone)")
    summary = run_scenario(args.scenario, coupling="standalone" if args.standalone else "cosim", out_dir=args.out,
                           controller=args.controller, progress=sys.stderr.isatty(), plots=not args.no_plots,
                           fmu_overrides=parse_fmu_overrides(args.fmu), algorithm=args.algorithm)
    shown = {k: summary[k] for k in ("scenario", "coupling", "algorithm", "outcome", "sim_time", "real_time_factor", "final_x",
                                     "modes_visited", "out_dir")}
    print(json.dumps(shown, indent=2))
    if summary["reason"]:
        print(f"fault: {summary['reason']}", file=sys.stderr)
    if summary["outcome"] in SUCCESS:
        return EXIT_OK
    return EXIT_FAULT if summary["outcome"] == "fault" else EXIT_NOT_REACHED

