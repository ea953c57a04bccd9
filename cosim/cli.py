"""The command line: `python -m cosim COMMAND ...`. Each command's module is imported only when
that command runs, so `python -m cosim simulate`, the generic master, loads nothing of the vehicle."""
from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from interface.config import ConfigError

from .master import CosimError
from .master.cli import EXIT_FAULT

# name -> (module, the function that adds its parser, one line of help)
COMMANDS = {
    "run": ("cosim.run", "add_run_command", "run one scenario file"),
    "simulate": ("cosim.master.cli", "add_simulate_command", "run an SSP directory of FMI 2.0 co-simulation FMUs"),
    "batch": ("cosim.batch", "add_batch_command", "run a sweep of scenarios (grids, random draws, courses)"),
    "course": ("cosim.course", "add_course_command", "write a random obstacle course as a scenario file"),
    "compare": ("cosim.compare", "add_compare_command", "compare a run with a reference trajectory"),
    "reference": ("cosim.reference", "add_reference_command", "regenerate or list the reference trajectories"),
}


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="python -m cosim", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, add_command, help_text) in COMMANDS.items():
        if argv and argv[0] == name:
            getattr(importlib.import_module(module), add_command)(commands)
        else:
            commands.add_parser(name, help=help_text)
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except (ConfigError, CosimError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_FAULT
