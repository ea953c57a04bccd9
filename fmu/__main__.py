"""`python -m fmu build [--out DIR] [NAME ...]`: build the project's FMUs (reusing unchanged ones)."""
import argparse
import sys

from .build import DEFAULT_OUT_DIR, PROJECT_FMUS, FmuBuildError, build_fmus


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fmu", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    build = commands.add_parser("build", help="build the FMUs")
    build.add_argument("--out", default=str(DEFAULT_OUT_DIR), help=f"output folder (default {DEFAULT_OUT_DIR})")
    build.add_argument("names", nargs="*", metavar="NAME", help=f"which (default all: {', '.join(PROJECT_FMUS)})")
    args = parser.parse_args(argv)
    try:
        for name, path in build_fmus(args.out, args.names or None).items():
            print(f"{name}: {path}")
    except FmuBuildError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    return 0


raise SystemExit(main())
