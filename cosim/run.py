"""One run of a scenario: the job behind `python -m cosim run`."""
from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import json
import sys
import time
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import tomli_w

from controller import load_settings
from interface.config import ConfigError, decode_text, parse_toml
from interface.resources import scenario_path
from interface.scenario import Scenario, heightmap_inline, scenario_from_dict
from interface.vehicle import vehicle_mass
from interface.signals import COMMAND_NAMES, DIAGNOSTIC_NAMES, GROUND_TRUTH_NAMES, SENSOR_NAMES, mode_name
from interface.variants import CONTROLLERS, DEFAULT_CONTROLLER, DEFAULT_PLANT, PLANTS, variant

from .master.interrupts import Interrupted, deferred
from .outcome import OutcomeMonitor
from .master.cli import EXIT_FAULT, EXIT_OK, parse_fmu_overrides
from .master.progress import ProgressLine
from .master.outdir import OutputError, OwnedFolder, write_json
from .standalone import ALGORITHMS, DEFAULT_ALGORITHM
from .master.trajectory import TrajectoryWriter, read_trajectory

COLUMNS = (*SENSOR_NAMES, *COMMAND_NAMES, *GROUND_TRUTH_NAMES, *DIAGNOSTIC_NAMES)
COUPLINGS = ("cosim", "standalone")
# Exit codes of a run beside the master's EXIT_OK and EXIT_FAULT (a fault or bad input): it did
# not reach its expected end (timeout, tipped over).
EXIT_NOT_REACHED = 1
SUCCESS = ("completed", "emergency_stop")
# What a run writes into its folder (and `cosim compare` beside it): an earlier run's are
# refused, or removed with overwrite=True.
RUN_FILES = ("trajectory.csv", "summary.json", "filmstrip.png", "signals.png", "ssp", "cosim", "compare")


def run_scenario(scenario: str | Path | Mapping[str, Any], coupling: str = "cosim", out_dir: str | Path | None = None,
                 controller: str = DEFAULT_CONTROLLER, plant: str = DEFAULT_PLANT, progress: bool = False, plots: bool = True,
                 fmu_overrides: Mapping[str, str | Path] | None = None,
                 algorithm: str = DEFAULT_ALGORITHM, overwrite: bool = False) -> dict[str, Any]:
    """Run one scenario (a file, or a dict as a scenario file holds it) and write trajectory.csv,
    summary.json and the pictures to `out_dir` (default results/runs/<name>-<timestamp>/).
    `fmu_overrides` (cosim only) puts other FMU files in place of the components "plant" and
    "controller". `algorithm` is the order of the exchange, in either coupling: "gauss-seidel"
    (the controller acts on the sensors of the same step) or "jacobi" (one step later).
    Returns the summary.

    Bad input raises ConfigError before anything runs, and so does a folder that another run
    holds or that holds an earlier run (unless `overwrite`: its files are removed first). A
    fault during the run is recorded in the summary (outcome "fault") with everything simulated
    until then kept; so is an interrupt (outcome "interrupted"), which is then raised again
    (Interrupted). A summary that cannot be written raises OutputError and leaves none."""
    if coupling not in COUPLINGS:
        raise ConfigError("run", "coupling", f"expected one of {', '.join(COUPLINGS)}, got {coupling!r}")
    variant("controller", controller)  # an unknown name fails here
    if coupling == "standalone" and variant("plant", plant).implementation is None:
        raise ConfigError("run", "plant", f"the plant {plant!r} exists only as an FMU (use the cosim coupling)")
    if algorithm not in ALGORITHMS:
        raise ConfigError("run", "algorithm", f"expected one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    text, source, digest = scenario_text(scenario)
    data = parse_toml(text, source)
    scn = scenario_from_dict(data, source=source)
    inline = heightmap_inline(data, scn)
    if inline is not None:  # the FMUs get the scenario's text alone, without its folder
        text = tomli_w.dumps(inline)
    # read before anything runs: a bad [controller] table fails here, naming the scenario
    settings = controller_settings(scn)
    out = Path(out_dir) if out_dir is not None else default_out_dir(scn.name)
    with OwnedFolder(out, RUN_FILES, overwrite):
        summary = _run_in(out, scn, text, digest, coupling, controller, plant, settings, progress, plots,
                          fmu_overrides, algorithm)
    summary["out_dir"] = str(out)
    return summary


def _run_in(out: Path, scn, text: str, digest: str, coupling: str, controller: str, plant: str, settings,
            progress: bool, plots: bool, fmu_overrides, algorithm: str) -> dict[str, Any]:
    monitor = OutcomeMonitor(goal_x=scn.goal_x, end_time=scn.end_time)
    bar = ProgressLine(scn.end_time, enabled=progress)
    reason, extra, interrupt = None, {}, None
    last = {"t": 0.0, "x_rear": float("nan")}
    wall_start = time.perf_counter()
    with TrajectoryWriter(out / "trajectory.csv", COLUMNS) as writer:
        def on_row(t: float, row: Mapping[str, float]) -> None:
            with deferred:  # a signal between the row and its bookkeeping would part them
                writer.write(t, row)
                last["t"], last["x_rear"] = t, row["x_rear"]
            monitor.update(t, row)
            bar.update(t, lambda: f"x_rear = {row['x_rear']:6.2f} m  {mode_name(row['mode'])}")

        def should_stop() -> bool:
            return monitor.outcome is not None

        try:
            if coupling == "standalone":
                from .standalone import simulate_standalone
                simulate_standalone(scn, variant("controller", controller).load()(settings), settings.period, on_row,
                                    should_stop, algorithm=algorithm)
            else:
                from .cosim_run import simulate_cosim
                master = simulate_cosim(text, scn.end_time, settings.period, plant, controller, out, on_row, should_stop,
                                        fmu_overrides, algorithm=algorithm)
                extra = {"ssp": master["ssp"], "fmus": master["components"]}
        except Interrupted as error:  # every whole row is kept; the summary says where it stopped
            interrupt, reason = error, str(error)
        except (ArithmeticError, RuntimeError, ValueError, OSError, OutputError) as error:  # a fault mid-run: keep what we have
            reason = f"{type(error).__name__}: {error}"
        finally:
            bar.close()
    wall = time.perf_counter() - wall_start

    summary = {
        "scenario": scn.name,
        "scenario_file": scn.source,
        "scenario_sha256": digest,
        "coupling": coupling,
        "algorithm": algorithm,
        "controller": controller,
        "plant": plant,
        "outcome": "interrupted" if interrupt else "fault" if reason else (monitor.outcome or "timeout"),
        "reason": reason,
        "sim_time": last["t"],
        "wall_time": wall,
        "real_time_factor": last["t"] / wall if wall > 0 else None,
        "final_x": last["x_rear"],
        **monitor.summary(),
        "friction": scn.friction,
        "vehicle_mass": vehicle_mass(scn.params["vehicle"]),
        "goal_x": scn.goal_x,
        "versions": versions(),
        **extra,
    }
    try:
        write_json(out / "summary.json", summary)
    except OutputError as error:
        raise OutputError(error.path, error.error, note=reason) from None
    if interrupt is not None:
        interrupt.note = f"the run stopped at t = {last['t']:.2f} s, every row until then in {out}"
        raise interrupt
    if plots and writer.rows > 1:
        try:
            from .plots import filmstrip, signal_plot  # matplotlib: a third of a second, only when drawing

            traj = read_trajectory(out / "trajectory.csv")
            title = f"{scn.name}: {summary['outcome']} ({coupling}, friction {scn.friction})"
            filmstrip(out / "filmstrip.png", traj, scn.profile, scn.params["vehicle"], title=title, relief=scn.relief)
            signal_plot(out / "signals.png", traj, title=title)
        except Interrupted as error:  # the run is whole, its pictures are not
            summary.update(outcome="interrupted", reason=f"{error} while drawing the plots")
            write_json(out / "summary.json", summary)
            raise
    return summary


def controller_settings(scn: Scenario):
    """The controller's settings with the scenario's [controller] table applied; an error in the
    table names its key as the scenario file holds it (controller.KEY)."""
    try:
        return load_settings(scn.params, scn.speed, overrides=scn.controller, overrides_source=scn.source)
    except ConfigError as error:
        if error.source != scn.source:  # the controller's own settings file
            raise
        raise ConfigError(error.source, f"controller.{error.key}" if error.key else "controller",
                          error.problem) from None


def scenario_text(scenario: str | Path | Mapping[str, Any]) -> tuple[str, str, str]:
    """The scenario as TOML text (what the FMUs are given), the name of its source and the
    SHA-256 of the file (of the text for a dict): a reference made from it holds the same."""
    if isinstance(scenario, Mapping):
        text = tomli_w.dumps(dict(scenario))
        return text, "<scenario>", hashlib.sha256(text.encode()).hexdigest()
    path = scenario_path(scenario)
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        raise ConfigError(path, None, "is a folder, expected a scenario file") from None
    except OSError as error:
        raise ConfigError(path, None, f"cannot be read: {error.strerror}") from None
    return decode_text(data, path), str(path), hashlib.sha256(data).hexdigest()


def versions() -> dict[str, str]:
    found = {}
    for package in ("sixwheel", "exudyn", "fmpy", "pythonfmu", "numpy"):
        try:
            found[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            found[package] = "not installed"
    return found


def default_out_dir(name: str) -> Path:
    """A new folder ./results/runs/<name>-<timestamp>, with -2, -3, ... when runs of that name
    start within a second (made here, so that two runs cannot both take one name)."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path.cwd() / "results" / "runs" / f"{name}-{stamp}"
    folder, number = base, 1
    while True:
        try:
            folder.mkdir(parents=True)
            return folder
        except FileExistsError:
            number += 1
            folder = base.with_name(f"{base.name}-{number}")
        except OSError as error:
            raise ConfigError(f"output folder {folder}", None, f"cannot be created: {error.strerror}") from None


def add_run_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    run = subparsers.add_parser("run", help="run one scenario file", description=run_scenario.__doc__)
    run.add_argument("scenario", help="scenario TOML file, or the name of a bundled scenario (e.g. standard_course)")
    run.add_argument("--standalone", action="store_true", help="plant and controller in one process, no FMUs")
    run.add_argument("--out", help="output folder (default ./results/runs/<name>-<timestamp>/)")
    run.add_argument("--controller", choices=CONTROLLERS, default=DEFAULT_CONTROLLER,
                     help="; ".join(f"{v.name}: {v.description}" for v in CONTROLLERS.values()))
    run.add_argument("--plant", choices=PLANTS, default=DEFAULT_PLANT,
                     help="; ".join(f"{v.name}: {v.description}" for v in PLANTS.values()))
    run.add_argument("--algorithm", choices=ALGORITHMS, default=DEFAULT_ALGORITHM,
                     help="exchange order: gauss-seidel (the controller acts on the sensors of the same step) "
                          "or jacobi (one step of latency, as libcosim)")
    run.add_argument("--overwrite", action="store_true",
                     help="replace the files of an earlier run in --out (without it such a folder is refused)")
    run.add_argument("--no-plots", action="store_true", help="skip the filmstrip and the signal plot")
    run.add_argument("--fmu", action="append", default=[], metavar="NAME=PATH",
                     help="cosim: put another FMU in place of component NAME (plant or controller); repeatable")
    run.set_defaults(handler=main_run)
    return run


def main_run(args: argparse.Namespace) -> int:
    if args.standalone and args.fmu:
        raise ConfigError("command line", "--fmu", "swapping FMUs needs the cosim coupling (drop --standalone)")
    summary = run_scenario(args.scenario, coupling="standalone" if args.standalone else "cosim", out_dir=args.out,
                           controller=args.controller, plant=args.plant, progress=sys.stderr.isatty(), plots=not args.no_plots,
                           fmu_overrides=parse_fmu_overrides(args.fmu), algorithm=args.algorithm,
                           overwrite=args.overwrite)
    shown = {k: summary[k] for k in ("scenario", "coupling", "algorithm", "outcome", "sim_time", "real_time_factor",
                                     "final_x", "modes_visited", "out_dir")}
    print(json.dumps(shown, indent=2))
    if summary["reason"]:
        print(f"fault: {summary['reason']}", file=sys.stderr)
    if summary["outcome"] in SUCCESS:
        return EXIT_OK
    return EXIT_FAULT if summary["outcome"] == "fault" else EXIT_NOT_REACHED
