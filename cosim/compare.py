"""A run against a reference: each signal must stay inside a tube around the reference.

Tubes come from fmpy.util.validate_signal. A tolerance per signal, `{time = s, value = unit}`,
widens the tube by `time` seconds to either side (a shift in time) and by `value` in the
signal's own unit above and below. The signals compared are those the tolerances name.
"""
from __future__ import annotations

import argparse
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from fmpy.util import validate_signal

from interface.config import REPO_ROOT, ConfigError, check_range, coerce_like
from interface.signals import ALL_SIGNALS

from .master.trajectory import read_trajectory

REFERENCE_DIR = REPO_ROOT / "results" / "reference"
TOLERANCE_KEYS = ("time", "value")


def check_tolerances(tolerances: Any, source: str | Path, prefix: str = "tolerances") -> dict[str, dict[str, float]]:
    """{signal: {time, value}} with every signal a known interface signal and both widths >= 0."""
    if not isinstance(tolerances, Mapping) or not tolerances:
        raise ConfigError(source, prefix, "expected a table: signal = {time = s, value = ...}")
    checked = {}
    for name, tolerance in tolerances.items():
        key = f"{prefix}.{name}"
        if name not in ALL_SIGNALS:
            raise ConfigError(source, key, "not a signal of interface/signals.py")
        if not isinstance(tolerance, Mapping) or set(tolerance) != set(TOLERANCE_KEYS):
            raise ConfigError(source, key, f"expected {{time = s, value = {ALL_SIGNALS[name].unit}}}, got {tolerance!r}")
        entry = {}
        for part in TOLERANCE_KEYS:
            entry[part] = coerce_like(0.0, tolerance[part], source, f"{key}.{part}")
            check_range(entry[part], 0.0, None, source, f"{key}.{part}")
        checked[name] = entry
    return checked


@dataclass(frozen=True)
class SignalResult:
    name: str
    tolerance: Mapping[str, float]
    samples_out: int
    first_out: float | None          # time the run first left the tube [s]
    last_out: float | None
    worst_time: float | None         # where it was farthest outside
    worst_excess: float              # how far outside the tube, in the signal's unit
    worst_run: float | None          # the run's value there
    worst_reference: float | None    # the reference there
    tube: tuple[np.ndarray, np.ndarray, np.ndarray]   # (t, lower, upper)

    @property
    def inside(self) -> bool:
        return self.samples_out == 0

    def describe(self) -> str:
        unit = ALL_SIGNALS[self.name].unit
        def amount(value: float) -> str:  # unit "1" is a count (the mode): no unit shown
            return f"{value:.4g}" if unit == "1" else f"{value:.4g} {unit}"
        widths = f"tube +-{amount(self.tolerance['value'])}, +-{self.tolerance['time']:g} s"
        if self.inside:
            return f"{self.name:<12} inside ({widths})"
        return (f"{self.name:<12} LEFT ITS TUBE from t = {self.first_out:.2f} s to {self.last_out:.2f} s "
                f"({self.samples_out} samples); worst at t = {self.worst_time:.2f} s: {amount(self.worst_excess)} "
                f"outside (run {self.worst_run:.4g}, reference {self.worst_reference:.4g}; {widths})")


@dataclass(frozen=True)
class Comparison:
    run: Path
    reference: Path
    signals: tuple[SignalResult, ...]
    problems: tuple[str, ...]        # what makes the comparison fail besides tubes (a short run)
    warnings: tuple[str, ...]        # what the reader should know (a stale reference)

    @property
    def passed(self) -> bool:
        return not self.problems and all(s.inside for s in self.signals)

    def report(self) -> str:
        lines = [f"run       {self.run}", f"reference {self.reference}"]
        lines += [f"warning: {w}" for w in self.warnings]
        lines += ["  " + s.describe() for s in self.signals]
        lines += [f"FAIL: {p}" for p in self.problems]
        failed = [s.name for s in self.signals if not s.inside]
        if self.passed:
            lines.append(f"PASS: all {len(self.signals)} signals inside their tubes")
        elif failed:
            lines.append(f"FAIL: {len(failed)} of {len(self.signals)} signals left their tubes: {', '.join(failed)}")
        return "\n".join(lines)


def compare_signal(name: str, t: np.ndarray, y: np.ndarray, t_ref: np.ndarray, y_ref: np.ndarray,
                   tolerance: Mapping[str, float]) -> SignalResult:
    integer = ALL_SIGNALS[name].type == "Integer"
    if integer:  # validate_signal holds integer signals piecewise constant
        y, y_ref = np.rint(y).astype(np.int64), np.rint(y_ref).astype(np.int64)
    num = len(t_ref)
    sample = (t_ref[-1] - t_ref[0]) / max(num - 1, 1)
    dx = 2 * int(round(tolerance["time"] / sample)) + 1 if sample > 0 else 1
    span = float(np.ptp(y_ref))
    # validate_signal's vertical width is relative: to the reference's range, or to its value
    # when it is constant; a constant zero (width fixed at 0.5) is lifted to one first.
    lift = 1 if span == 0 and y_ref[0] == 0 else 0
    scale = span if span > 0 else abs(float(y_ref[0]) + lift)
    t_band, low, high, out = validate_signal(t=t, y=y + lift, t_ref=t_ref.copy(), y_ref=y_ref + lift, num=num,
                                             dx=dx, dy=tolerance["value"] / scale)
    low, high = low - lift, high - lift
    low_at, high_at = np.interp(t, t_band, low), np.interp(t, t_band, high)
    excess = np.where(out, np.maximum(y - high_at, low_at - y), 0.0)
    tube = (t_band, low, high)
    if not out.any():
        return SignalResult(name, tolerance, 0, None, None, None, 0.0, None, None, tube)
    worst = int(np.argmax(excess))
    reference_there = float(np.interp(t[worst], t_ref, y_ref))
    times = t[out]
    return SignalResult(name, tolerance, int(out.sum()), float(times[0]), float(times[-1]), float(t[worst]),
                        float(excess[worst]), float(y[worst]), reference_there, tube)


def compare_files(run_csv: str | Path, reference_csv: str | Path,
                  tolerances: Mapping[str, Mapping[str, float]], warnings: tuple[str, ...] = ()) -> Comparison:
    run_csv, reference_csv = Path(run_csv), Path(reference_csv)
    run, reference = read_trajectory(run_csv), read_trajectory(reference_csv)
    problems = []
    results = []
    for name in tolerances:
        missing = [str(path) for path, data in ((run_csv, run), (reference_csv, reference))
                   if name not in data.dtype.names]
        if missing:
            problems.append(f"{name}: no such column in {', '.join(missing)}")
            continue
        results.append(compare_signal(name, run["time"], run[name], reference["time"], reference[name],
                                      tolerances[name]))
    # validate_signal does not look past the run's last sample: a run that stopped early fails here.
    slack = max((t["time"] for t in tolerances.values()), default=0.0) + _sample(reference["time"])
    if run["time"][-1] < reference["time"][-1] - slack:
        problems.append(f"the run ends at t = {run['time'][-1]:.2f} s, the reference goes on to "
                        f"t = {reference['time'][-1]:.2f} s")
    return Comparison(run_csv, reference_csv, tuple(results), tuple(problems), warnings)


def _sample(t: np.ndarray) -> float:
    return float(np.median(np.diff(t))) if len(t) > 1 else 0.0


def plot_failures(comparison: Comparison, out_dir: str | Path) -> list[Path]:
    """Reference, run and tube, one PNG per signal that left its tube."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    failing = [s for s in comparison.signals if not s.inside]
    if not failing:
        return []
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    run, reference = read_trajectory(comparison.run), read_trajectory(comparison.reference)
    written = []
    for result in failing:
        fig, ax = plt.subplots(figsize=(9, 4.5))
        t_band, low, high = result.tube
        ax.fill_between(t_band, low, high, color="tab:blue", alpha=0.2, label="tube")
        drawstyle = "steps-post" if ALL_SIGNALS[result.name].type == "Integer" else "default"
        ax.plot(reference["time"], reference[result.name], color="tab:blue", drawstyle=drawstyle, label="reference")
        ax.plot(run["time"], run[result.name], color="tab:red", drawstyle=drawstyle, label="run")
        ax.axvspan(result.first_out, result.last_out, color="tab:red", alpha=0.08, label="outside the tube")
        ax.plot([result.worst_time], [result.worst_run], "kx", ms=10, label=f"worst: {result.worst_excess:.3g} out")
        ax.set(xlabel="time [s]", ylabel=f"{result.name} [{ALL_SIGNALS[result.name].unit}]",
               title=f"{result.name}: run against reference {comparison.reference.stem}")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        written.append(out_dir / f"compare_{result.name}.png")
        fig.savefig(written[-1], dpi=100, bbox_inches="tight")
        plt.close(fig)
    return written


def resolve_reference(ref: str | Path) -> tuple[Path, dict[str, Any] | None]:
    """A reference name under results/reference/ or a CSV path -> (CSV, its JSON or None)."""
    path = Path(ref)
    if path.suffix != ".csv":
        path = REFERENCE_DIR / f"{ref}.csv"
    if not path.is_file():
        raise ConfigError(ref, None, f"no reference CSV {path}")
    meta_path = path.with_suffix(".json")
    return path, (json.loads(meta_path.read_text()) if meta_path.is_file() else None)


def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def compare_run(run_dir: str | Path, ref: str | Path) -> Comparison:
    """A run folder (trajectory.csv, summary.json) against a reference (name or CSV path)."""
    run_dir = Path(run_dir)
    reference_csv, meta = resolve_reference(ref)
    warnings = []
    if meta is not None:
        tolerances = check_tolerances(meta.get("tolerances"), reference_csv.with_suffix(".json"))
        scenario = REPO_ROOT / meta["scenario"]
        if scenario.is_file() and file_sha256(scenario) != meta["scenario_sha256"]:
            warnings.append(f"{meta['scenario']} changed since the reference was made: regenerate it with "
                            f"`{meta['command']}` if the change is meant")
    else:
        from .reference import default_tolerances
        tolerances = default_tolerances()
        warnings.append(f"no {reference_csv.with_suffix('.json').name} beside the reference: default tolerances")
    summary_path = run_dir / "summary.json"
    if meta is not None and summary_path.is_file():
        summary = json.loads(summary_path.read_text())
        if summary.get("coupling") and summary["coupling"] != meta.get("coupling"):
            warnings.append(f"the run is {summary['coupling']}, the reference {meta.get('coupling')}")
    return compare_files(run_dir / "trajectory.csv", reference_csv, tolerances, tuple(warnings))


def add_compare_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser("compare", help="compare a run with a reference trajectory (exit 1 outside a tube)")
    parser.add_argument("run_dir", help="a run's output folder (holds trajectory.csv)")
    parser.add_argument("reference", help="a reference name under results/reference/, or a reference CSV")
    parser.add_argument("--plots", help="folder for the overlay plots of failing signals (default RUN_DIR/compare/)")
    parser.set_defaults(handler=compare_command)
    return parser


def compare_command(args: argparse.Namespace) -> int:
    comparison = compare_run(args.run_dir, args.reference)
    print(comparison.report())
    for path in plot_failures(comparison, args.plots or Path(args.run_dir) / "compare"):
        print(f"plot: {path}")
    return 0 if comparison.passed else 1
