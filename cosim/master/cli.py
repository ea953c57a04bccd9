"""The master's command line: `python -m cosim simulate SSP_DIR ...` (registered by cosim/cli.py;
imports nothing of the vehicle)."""
from __future__ import annotations

import argparse
import json
import sys

from .algorithm import ALGORITHMS
from .errors import CosimError
from .execution import simulate_ssp

EXIT_OK, EXIT_FAULT = 0, 2


def add_simulate_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser("simulate", help="run an SSP directory of FMI 2.0 co-simulation FMUs",
                                   description=simulate_ssp.__doc__)
    parser.add_argument("ssp_dir", help="SSP directory (SystemStructure.ssd, resources/*.fmu)")
    parser.add_argument("--stop-time", type=float, help="end of the run [s] (default: the DefaultExperiment's)")
    parser.add_argument("--step", type=float, help="macro step [s] (default: the DefaultExperiment's)")
    parser.add_argument("--algorithm", choices=ALGORITHMS, default="jacobi")
    parser.add_argument("--out", required=True, help="output folder for trajectory.csv and summary.json")
    parser.add_argument("--fmu", action="append", default=[], metavar="NAME=PATH",
                        help="use the FMU at PATH for component NAME (repeatable)")
    parser.set_defaults(handler=main_simulate)
    return parser


def parse_fmu_overrides(pairs: list[str]) -> dict[str, str]:
    """--fmu NAME=PATH arguments as {component name: FMU path}."""
    overrides = {}
    for item in pairs:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise CosimError(f"--fmu expects NAME=PATH, got {item!r}")
        overrides[name] = path
    return overrides


def main_simulate(args: argparse.Namespace) -> int:
    try:
        overrides = parse_fmu_overrides(args.fmu)
        summary = simulate_ssp(args.ssp_dir, stop_time=args.stop_time, step_size=args.step,
                               algorithm=args.algorithm, out_dir=args.out, fmu_overrides=overrides,
                               progress=sys.stderr.isatty())
    except CosimError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_FAULT
    print(json.dumps({k: summary[k] for k in ("ssp", "outcome", "sim_time", "steps", "wall_time")}, indent=2))
    if summary["outcome"] != "completed":
        print(f"fault: {summary['reason']}", file=sys.stderr)
        return EXIT_FAULT
    return EXIT_OK
