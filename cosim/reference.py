"""Reference trajectories: results/reference/<name>.csv with <name>.json beside it.

The references are listed in results/reference/cases.toml (name -> scenario, coupling,
tolerances), so adding one needs no code: add a [cases.NAME] table, then
`python -m cosim reference update NAME`.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from interface.config import REPO_ROOT, ConfigError, coerce_like, load_toml, require
from interface.signals import ALL_SIGNALS

from .batch import COUPLINGS, code_version
from .compare import REFERENCE_DIR, check_tolerances, file_sha256
from .master.trajectory import read_trajectory

CASES_FILE = REFERENCE_DIR / "cases.toml"
CASE_KEYS = {"scenario", "coupling", "tolerances"}
# A reference made from a run that faulted would pin the fault: refused.
REFUSED_OUTCOMES = ("fault",)


def default_tolerances(cases_file: str | Path = CASES_FILE) -> dict[str, dict[str, float]]:
    return check_tolerances(require(load_toml(cases_file), "tolerances", cases_file), cases_file)


def load_cases(cases_file: str | Path = CASES_FILE) -> dict[str, dict[str, Any]]:
    """name -> {scenario (path in the repo), coupling, tolerances (defaults with the case's own)}."""
    cases_file = Path(cases_file)
    raw = load_toml(cases_file)
    for key in raw:
        if key not in ("tolerances", "cases"):
            raise ConfigError(cases_file, key, "unknown key (expected tolerances, cases)")
    defaults = check_tolerances(require(raw, "tolerances", cases_file), cases_file)
    cases = {}
    for name, case in require(raw, "cases", cases_file).items():
        prefix = f"cases.{name}"
        if not isinstance(case, Mapping):
            raise ConfigError(cases_file, prefix, "expected a table (scenario, coupling, tolerances)")
        for key in case:
            if key not in CASE_KEYS:
                raise ConfigError(cases_file, f"{prefix}.{key}", f"unknown key (expected {', '.join(sorted(CASE_KEYS))})")
        scenario = coerce_like("", require(case, "scenario", cases_file, prefix + "."), cases_file, f"{prefix}.scenario")
        if not (REPO_ROOT / scenario).is_file():
            raise ConfigError(cases_file, f"{prefix}.scenario", f"no scenario file {scenario} in the repository")
        coupling = coerce_like("", require(case, "coupling", cases_file, prefix + "."), cases_file, f"{prefix}.coupling")
        if coupling not in COUPLINGS:
            raise ConfigError(cases_file, f"{prefix}.coupling", f"expected one of {', '.join(COUPLINGS)}, got {coupling!r}")
        own = check_tolerances(case["tolerances"], cases_file, f"{prefix}.tolerances") if "tolerances" in case else {}
        cases[name] = {"scenario": scenario, "coupling": coupling, "tolerances": {**defaults, **own}}
    return cases


def update_references(names: Sequence[str] | None = None, cases_file: str | Path = CASES_FILE,
                      out_dir: str | Path = REFERENCE_DIR) -> tuple[dict[str, dict[str, Any]], dict[str, str]]:
    """Run each case (all when `names` is empty) and write its CSV and JSON. Returns
    (name -> the JSON written, name -> why a case was refused; its old reference is kept)."""
    from .run import run_scenario

    cases = load_cases(cases_file)
    unknown = [n for n in names or () if n not in cases]
    if unknown:
        raise ConfigError(cases_file, f"cases.{unknown[0]}", f"no such case (known: {', '.join(cases)})")
    out_dir = Path(out_dir)
    written, refused = {}, {}
    for name in names or list(cases):
        case = cases[name]
        with tempfile.TemporaryDirectory(prefix=f"reference-{name}-") as tmp:
            summary = run_scenario(REPO_ROOT / case["scenario"], coupling=case["coupling"], out_dir=tmp, plots=False)
            if summary["outcome"] in REFUSED_OUTCOMES:
                refused[name] = f"the run ended in {summary['outcome']} ({summary.get('reason')})"
                continue
            write_reference_csv(Path(tmp) / "trajectory.csv", out_dir / f"{name}.csv", case["tolerances"])
        meta = {
            "name": name,
            "scenario": case["scenario"],
            "scenario_sha256": file_sha256(REPO_ROOT / case["scenario"]),
            "coupling": case["coupling"],
            "outcome": summary["outcome"],
            "sim_time": summary["sim_time"],
            "versions": {**summary.get("versions", {}), "code": code_version()},
            "command": f"python -m cosim reference update {name}",
            "tolerances": case["tolerances"],
        }
        (out_dir / f"{name}.json").write_text(json.dumps(meta, indent=2) + "\n")
        written[name] = meta
    return written, refused


def write_reference_csv(trajectory: Path, out: Path, tolerances: Mapping[str, Any]) -> None:
    """The run's time and compared signals only: references stay small in the repository."""
    data = read_trajectory(trajectory)
    columns = ["time", *tolerances]
    with out.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for row in data:
            writer.writerow([str(int(np.rint(row[c]))) if c != "time" and ALL_SIGNALS[c].type == "Integer"
                             else repr(float(row[c])) for c in columns])


def add_reference_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser("reference", help="reference trajectories (results/reference/cases.toml)")
    actions = parser.add_subparsers(dest="action", required=True)
    update = actions.add_parser("update", help="regenerate references by running their scenarios")
    update.add_argument("names", nargs="*", help="case names (default: all of cases.toml)")
    update.add_argument("--cases", default=str(CASES_FILE), help="the cases file")
    update.set_defaults(handler=reference_update_command)
    listing = actions.add_parser("list", help="list the cases and whether their reference exists and is current")
    listing.add_argument("--cases", default=str(CASES_FILE), help="the cases file")
    listing.set_defaults(handler=reference_list_command)
    return parser


def reference_update_command(args: argparse.Namespace) -> int:
    """Exit 1 when a case was refused (its run faulted)."""
    cases_file = Path(args.cases)
    written, refused = update_references(args.names, cases_file, out_dir=cases_file.parent)
    for name, meta in written.items():
        print(f"{name}: {meta['outcome']} after {meta['sim_time']:.2f} s -> {cases_file.parent / name}.csv")
    for name, why in refused.items():
        print(f"{name}: not updated, {why}; the old reference is kept", file=sys.stderr)
    return 1 if refused else 0


def reference_list_command(args: argparse.Namespace) -> int:
    cases_file = Path(args.cases)
    for name, case in load_cases(cases_file).items():
        meta_path = cases_file.parent / f"{name}.json"
        if not meta_path.is_file():
            state = "missing"
        elif json.loads(meta_path.read_text())["scenario_sha256"] != file_sha256(REPO_ROOT / case["scenario"]):
            state = "stale (scenario changed)"
        else:
            state = "current"
        print(f"{name:<20} {case['coupling']:<10} {case['scenario']:<34} {state}")
    return 0
