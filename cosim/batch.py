"""Batch runs: a sweep file expands into many scenario runs, executed on dask.distributed.

A sweep file (TOML) holds `name`, `base` (a scenario file, relative to the sweep file),
`coupling`, and any of `[grid]` (dotted scenario key -> list of values, all combinations),
`[random]` (`count`, `seed`, dotted key -> {min, max} or {choice = [values]}; `[random.course]`
draws a whole course per run, see cosim/course.py), `wall_limit` (seconds per run), `run_plots`,
and `[plots]`. The key `algorithm` (the run's exchange order, gauss-seidel or jacobi) may be
swept in [grid] or drawn in [random] like a scenario key.
Every run is checked (keys exist, the scenario validates) before any of them runs.

Each run executes in a child process of a dask worker, so a run that hangs past its wall limit
or crashes its process is recorded as a fault and the others go on. Only plain data crosses
between processes. A run's id hashes its scenario, coupling and the code version: the same
sweep into the same folder skips the runs already complete.
"""
from __future__ import annotations

import argparse
import contextlib
import copy
import csv
import ctypes
import faulthandler
import hashlib
import importlib
import importlib.util
import itertools
import json
import logging
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from interface.config import ConfigError, check_name, check_range, coerce_like, load_toml, require
from interface.resources import files_digest, package_dir
from interface.scenario import load_scenario, obstacle_end, scenario_from_dict
from interface.vehicle import SECTIONS as VEHICLE_SECTIONS, load_vehicle

from .master.interrupts import Interrupted, deferred, stopped_by_signals
from .master.outdir import OwnedFolder, write_json
from .master.trajectory import last_time
from .course import DEFAULT_SETTINGS as DEFAULT_COURSE_SETTINGS, generate_course, load_course_settings
from .run import ALGORITHMS, COUPLINGS, DEFAULT_ALGORITHM, controller_settings

SWEEP_KEYS = {"name", "base", "coupling", "grid", "random", "wall_limit", "run_plots", "plots"}
RANDOM_KEYS = {"count", "seed", "course"}
PLOT_KEYS = {"success_map", "size"}
# Not a scenario key: the order of the run's exchange (cosim.run.run_scenario's `algorithm`).
ALGORITHM_KEY = "algorithm"
DEFAULT_RUNNER = "cosim.run:run_scenario"
DEFAULT_WALL_LIMIT = 900.0
# What a run writes into its folder besides run_scenario's own files.
JOB_FILE, RESULT_FILE, RECORD_FILE, STDERR_FILE = "batch_job.json", "batch_result.json", "batch.json", "batch_stderr.txt"
# The columns of summary.csv after the run id and the swept values.
RESULT_COLUMNS = ("outcome", "sim_time", "wall_time", "final_x", "max_abs_pitch",
                  "crossing_time", "obstacle_type", "obstacle_size", "cpu_time", "peak_rss_mb", "error")
PR_SET_PDEATHSIG = 1  # prctl option (linux/prctl.h)
# Seconds to wait for a dask scheduler to answer; for a run past its wall limit to end after
# SIGTERM (it writes its summary) before it is killed.
SCHEDULER_TIMEOUT = 10
TERMINATE_GRACE = 3.0
# How often a run that was waiting on a worker that died is submitted again.
RESUBMITS = 3
# Runs whose outcome is this did not produce a result (crashed, hung, bad code): redone on resume.
FAULT = "fault"
# The parts whose code decides a run's result; the batch tooling itself does not.
CODE_PARTS = ("interface", "plant", "controller", "controllers", "fmu", "cosim", "vehicles")
TOOLING = {"batch.py", "course.py", "compare.py", "reference.py", "envelope.py"}
VERSIONED_PACKAGES = ("exudyn", "fmpy", "pythonfmu", "numpy", "scipy")
# The dimension that says how big an obstacle is, for the plots.
SIZE_OF = {"step": "height", "descent": "depth", "ditch": "width", "ramp": "rise"}


@dataclass(frozen=True)
class Sweep:
    name: str
    source: Path
    base_path: Path
    base: dict[str, Any]
    coupling: str
    grid: dict[str, list[Any]]
    random_count: int = 0
    random_seed: int = 0
    random_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    random_choices: dict[str, list[Any]] = field(default_factory=dict)
    course_settings: dict[str, Any] | None = None
    wall_limit: float = DEFAULT_WALL_LIMIT
    run_plots: bool = True
    success_map: tuple[str, str] | None = None
    size_key: str | None = "obstacle_size"   # x of the time-to-cross plot; None: no such plot


@dataclass(frozen=True)
class Run:
    index: int
    run_id: str
    values: dict[str, Any]            # swept dotted key -> value for this run
    scenario: dict[str, Any]          # the scenario dict as a scenario file holds it
    algorithm: str                    # the exchange order of the run
    obstacles: tuple[dict[str, Any], ...]
    wheel_radius: float


def load_sweep(path: str | Path) -> Sweep:
    """A sweep file, checked: unknown keys, a missing base, bad ranges raise ConfigError."""
    path = Path(path)
    raw = load_toml(path)
    for key in raw:
        if key not in SWEEP_KEYS:
            raise ConfigError(path, key, f"unknown key (expected {', '.join(sorted(SWEEP_KEYS))})")
    name = check_name(coerce_like("", require(raw, "name", path), path, "name"), path)
    base_path = (path.parent / coerce_like("", require(raw, "base", path), path, "base")).resolve()
    if not base_path.is_file():
        raise ConfigError(path, "base", f"scenario file {base_path} not found")
    load_scenario(base_path)  # a broken base is the base file's error
    base = load_toml(base_path)
    coupling = coerce_like("", raw.get("coupling", "standalone"), path, "coupling")
    if coupling not in COUPLINGS:
        raise ConfigError(path, "coupling", f"expected one of {', '.join(COUPLINGS)}, got {coupling!r}")

    grid = raw.get("grid", {})
    if not isinstance(grid, Mapping):
        raise ConfigError(path, "grid", "expected a table of dotted key = [values]")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(path, f"grid.{key}", "expected a non-empty list of values")
        if key == ALGORITHM_KEY:
            _check_algorithms(values, path, f"grid.{key}")

    random = raw.get("random", {})
    if not isinstance(random, Mapping):
        raise ConfigError(path, "random", "expected a table")
    ranges: dict[str, tuple[float, float]] = {}
    choices: dict[str, list[Any]] = {}
    course_settings = None
    count = seed = 0
    if random:
        count = coerce_like(0, require(random, "count", path, "random."), path, "random.count")
        check_range(count, 1, 100000, path, "random.count")
        seed = coerce_like(0, require(random, "seed", path, "random."), path, "random.seed")
        check_range(seed, 0, None, path, "random.seed")
        for key, span in random.items():
            if key in RANDOM_KEYS:
                continue
            dotted = f"random.{key}"
            if isinstance(span, Mapping) and set(span) == {"choice"}:
                if not isinstance(span["choice"], list) or not span["choice"]:
                    raise ConfigError(path, dotted + ".choice", "expected a non-empty list of values")
                if key == ALGORITHM_KEY:
                    _check_algorithms(span["choice"], path, dotted + ".choice")
                choices[key] = list(span["choice"])
                continue
            if not isinstance(span, Mapping) or set(span) != {"min", "max"}:
                raise ConfigError(path, dotted, f"expected {{min = ..., max = ...}} or {{choice = [...]}}, got {span!r}")
            if key == ALGORITHM_KEY:
                raise ConfigError(path, dotted, f"expected {{choice = [...]}} of {', '.join(ALGORITHMS)}")
            low = coerce_like(0.0, span["min"], path, dotted + ".min")
            high = coerce_like(0.0, span["max"], path, dotted + ".max")
            if low > high:
                raise ConfigError(path, dotted, f"min {low} is above max {high}")
            ranges[key] = (low, high)
        if "course" in random:
            course = random["course"]
            if not isinstance(course, Mapping):
                raise ConfigError(path, "random.course", "expected a table (settings = FILE, overrides)")
            overrides = {k: v for k, v in course.items() if k != "settings"}
            settings_path = (path.parent / coerce_like("", course["settings"], path, "random.course.settings")
                             if "settings" in course else DEFAULT_COURSE_SETTINGS)
            course_settings = load_course_settings(settings_path, overrides, overrides_source=f"{path}: random.course")
        if not ranges and not choices and course_settings is None:
            raise ConfigError(path, "random", "nothing to draw: give key = {min, max} ranges, key = {choice = [...]} "
                                              "or [random.course]")
    overlap = set(grid) & (set(ranges) | set(choices))
    if overlap:
        raise ConfigError(path, sorted(overlap)[0], "swept in both [grid] and [random]")

    wall_limit = coerce_like(0.0, raw.get("wall_limit", DEFAULT_WALL_LIMIT), path, "wall_limit")
    check_range(wall_limit, 1.0, None, path, "wall_limit")
    run_plots = coerce_like(True, raw.get("run_plots", True), path, "run_plots")
    plots = raw.get("plots", {})
    if not isinstance(plots, Mapping):
        raise ConfigError(path, "plots", f"expected a table (success_map, size), got {plots!r}")
    for key in plots:
        if key not in PLOT_KEYS:
            raise ConfigError(path, f"plots.{key}", f"unknown key (expected {', '.join(sorted(PLOT_KEYS))})")
    success_map = plots.get("success_map")
    if success_map is not None and (not isinstance(success_map, list) or len(success_map) != 2):
        raise ConfigError(path, "plots.success_map", "expected two column names [x, y]")
    # A course's first obstacle does not speak for the course: no size plot unless asked for.
    default_size = None if course_settings is not None else "obstacle_size"
    size_key = coerce_like("", plots["size"], path, "plots.size") if "size" in plots else default_size
    return Sweep(name=name, source=path, base_path=base_path, base=base, coupling=coupling, grid=dict(grid),
                 random_count=count, random_seed=seed, random_ranges=ranges, random_choices=choices,
                 course_settings=course_settings,
                 wall_limit=wall_limit, run_plots=run_plots,
                 success_map=tuple(success_map) if success_map else None, size_key=size_key)


def expand_runs(sweep: Sweep, runner: str = DEFAULT_RUNNER) -> list[Run]:
    """Every run of `sweep`: grid combinations, each with every random draw; each scenario
    is the base with the values applied, validated before anything runs."""
    grid_keys = list(sweep.grid)
    combos = [dict(zip(grid_keys, values)) for values in itertools.product(*sweep.grid.values())]
    draws: list[dict[str, Any]] = [{}]
    if sweep.random_count:
        rng = np.random.default_rng(sweep.random_seed)
        draws = []
        for _ in range(sweep.random_count):
            draw: dict[str, Any] = {}
            if sweep.course_settings is not None:
                draw["course.seed"] = int(rng.integers(0, 2**31 - 1))
            for key, (low, high) in sorted(sweep.random_ranges.items()):
                draw[key] = round(float(rng.uniform(low, high)), 6)
            for key, options in sorted(sweep.random_choices.items()):  # after the ranges: their draws stay
                draw[key] = options[int(rng.integers(len(options)))]
            draws.append(draw)
    vehicle_defaults = load_vehicle()
    code = code_version()
    runs = []
    for index, (combo, draw) in enumerate(itertools.product(combos, draws)):
        values = {**combo, **draw}
        scenario = copy.deepcopy(sweep.base)
        obstacles = None
        if "course.seed" in values:
            course = generate_course(values["course.seed"], sweep.course_settings,
                                     load_vehicle(overrides=scenario, overrides_source=sweep.base_path)["vehicle"])
            scenario = course.apply(scenario)
            obstacles = course.obstacles
        algorithm = values.get(ALGORITHM_KEY, DEFAULT_ALGORITHM)
        for key, value in values.items():
            if key not in ("course.seed", ALGORITHM_KEY):
                section = "grid" if key in combo else "random"
                set_dotted(scenario, key, value, vehicle_defaults, sweep.source, f"{section}.{key}")
        source = f"{sweep.source} (run {index}: {_describe(values)})"
        scn = scenario_from_dict(scenario, source=source)
        _check_controller(scn)
        run_id = hashlib.sha256(json.dumps({"scenario": scenario, "coupling": sweep.coupling, "algorithm": algorithm,
                                            "code": code, "runner": runner}, sort_keys=True).encode()).hexdigest()[:12]
        runs.append(Run(index=index, run_id=run_id, values=values, scenario=scenario, algorithm=algorithm,
                        obstacles=tuple(obstacles if obstacles is not None else scn.obstacles),
                        wheel_radius=scn.params["vehicle"]["wheel_radius"]))
    return runs


def _check_algorithms(values: list[Any], source: Path, key: str) -> None:
    for value in values:
        if value not in ALGORITHMS:
            raise ConfigError(source, key, f"expected {' or '.join(ALGORITHMS)}, got {value!r}")


def set_dotted(scenario: dict[str, Any], key: str, value: Any, vehicle_defaults: Mapping[str, Any],
               source: str | Path, shown_key: str) -> None:
    """Set `key` ("terrain.obstacles.0.height") in `scenario`. The key must exist in the scenario,
    or, for the vehicle, sensors and solver tables, in the vehicle file it overrides; controller
    keys are checked by the controller's own settings loader."""
    parts = key.split(".")
    head = parts[0]
    if head in VEHICLE_SECTIONS:
        if len(parts) != 2:
            raise ConfigError(source, shown_key, f"expected {head}.KEY: the vehicle file's [{head}] table holds "
                                                 f"plain values{', not tables' if len(parts) > 2 else ''}")
        if parts[1] not in vehicle_defaults[head]:
            raise ConfigError(source, shown_key, f"no such key in the vehicle file's [{head}] table")
        scenario.setdefault(head, {})[parts[1]] = value
        return
    if head == "controller" and len(parts) >= 2:
        table = scenario.setdefault("controller", {})
        for part in parts[1:-1]:
            table = table.setdefault(part, {})
        table[parts[-1]] = value
        return
    node: Any = scenario
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ConfigError(source, shown_key, f"the base scenario has no item {part!r} in "
                                                     f"{'.'.join(parts[:depth])} ({len(node)} items)")
            index = int(part)
            if last:
                node[index] = value
            node = node[index]
        elif isinstance(node, dict):
            if part not in node:
                raise ConfigError(source, shown_key, f"the base scenario has no key {'.'.join(parts[:depth + 1])!r}")
            if last:
                node[part] = value
            node = node[part]
        else:
            raise ConfigError(source, shown_key, f"{'.'.join(parts[:depth])} is a value, not a table or list")


def _check_controller(scn) -> None:
    """The controller overrides of a run, checked by the controller's settings loader."""
    if scn.controller:
        controller_settings(scn)


def _describe(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{k} = {_cell(v)}" for k, v in values.items()) or "base"


def code_version() -> str:
    """A hash of the code and parameter files that decide a run's result, and the pinned packages."""
    versions = []
    for package in VERSIONED_PACKAGES:
        try:
            versions.append(f"{package}=={metadata.version(package)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{package} missing")
    return files_digest([package_dir(part) for part in CODE_PARTS], salt=" ".join(versions),
                        keep=lambda f: f.suffix in (".py", ".toml") and f.name not in TOOLING)[:16]


# ---------------------------------------------------------------------------------------------
# Execution of one run (in a dask worker: plain data in, plain data out)

def execute_run(job: Mapping[str, Any]) -> dict[str, Any]:
    """Run one job in a child process with a wall-time limit and return its record.
    `job`: run_id, index, values, scenario, coupling, algorithm, out_dir, wall_limit, runner, run_plots,
    obstacles, wheel_radius, attempt (the batch's mark)."""
    out = Path(job["out_dir"])
    record = {"run_id": job["run_id"], "index": job["index"], "values": job["values"],
              **{k: None for k in RESULT_COLUMNS}}
    if _started(job):  # dask runs again a task whose worker died: this run killed it, or died with it
        worker = json.loads((out / JOB_FILE).read_text())["worker_pid"]
        record.update(outcome=FAULT, sim_time=last_time(out / "trajectory.csv"),
                      error=f"its worker process (pid {worker}) died while running it; not run again")
        return record
    if out.exists():
        shutil.rmtree(out)  # what a faulted, killed or interrupted earlier attempt left
    out.mkdir(parents=True)
    write_json(out / JOB_FILE, {**job, "worker_pid": os.getpid()})
    start = time.perf_counter()
    with (out / STDERR_FILE).open("w") as stderr:
        child = subprocess.Popen([sys.executable, "-m", "cosim.batch", str(out / JOB_FILE)], stdout=subprocess.DEVNULL,
                                 stderr=stderr, start_new_session=True)
        try:
            status, usage = _wait(child, job["wall_limit"])
        except BaseException:  # the batch is interrupted (serial runs wait in its main thread)
            _stop(child)
            raise
    record["wall_time"] = time.perf_counter() - start
    record["cpu_time"] = round(usage.ru_utime + usage.ru_stime, 3)
    record["peak_rss_mb"] = round(usage.ru_maxrss / 1024, 1)  # Linux reports kB
    result_path = out / RESULT_FILE
    result = json.loads(result_path.read_text()) if status != "timeout" and result_path.is_file() else {}
    if status == "timeout":  # stopped with SIGTERM: its summary (if it got to write one) says how far it came
        summary_path = out / "summary.json"
        summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
        record.update(outcome="timeout", error=f"killed after the wall limit of {job['wall_limit']} s",
                      sim_time=summary.get("sim_time", last_time(out / "trajectory.csv")),
                      final_x=summary.get("final_x"), max_abs_pitch=summary.get("max_abs_pitch"))
    elif "summary" in result:
        summary = result["summary"]
        record.update({k: summary.get(k) for k in ("outcome", "sim_time", "final_x", "max_abs_pitch")})
        record["error"] = summary.get("reason")
        record["crossing_time"] = crossing_time(out / "trajectory.csv", job["obstacles"], job["wheel_radius"])
    elif "error" in result:
        record.update(outcome=FAULT, error=result["error"])
    else:
        text = (out / STDERR_FILE).read_text()
        fatal = text.rfind("Fatal Python error")  # faulthandler's report of a crash, with its Python stack
        tail = (text[fatal:fatal + 1500] if fatal >= 0 else text[-600:]).strip()
        record.update(outcome=FAULT, error=f"the run's process ended with {status} and no result: {tail}")
    if job["obstacles"]:
        first = job["obstacles"][0]
        record["obstacle_type"] = first["type"]
        record["obstacle_size"] = first[SIZE_OF[first["type"]]]
    if "summary" in result:  # the run gave its result: complete, whatever its outcome
        write_json(out / RECORD_FILE, record)
    return record


def _die_with_parent(parent: int) -> None:
    """In the run's process: the kernel kills it when its worker dies (Linux), so that a dead
    or stopped batch leaves no run behind."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the worker died before that took hold
        os._exit(1)


def _wait(child: subprocess.Popen, wall_limit: float) -> tuple[str, Any]:
    """Wait for `child` at most `wall_limit` s; stop its process group past that.
    Returns ("exit code N" | "signal NAME" | "timeout", the child's resource usage)."""
    deadline = time.monotonic() + wall_limit
    while True:
        pid, status, usage = os.wait4(child.pid, os.WNOHANG)
        if pid:
            child.returncode = os.waitstatus_to_exitcode(status)
            code = child.returncode
            text = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
            return text, usage
        if time.monotonic() > deadline:
            return "timeout", _stop(child)
        time.sleep(0.05)


def _stop(child: subprocess.Popen) -> Any:
    """SIGTERM to the run's own session (its process and any it started), so that it writes its
    summary; SIGKILL after TERMINATE_GRACE s. Returns the child's resource usage."""
    deadline = time.monotonic() + TERMINATE_GRACE
    with deferred:
        for signum in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(child.pid, signum)
            except ProcessLookupError:
                pass
            while time.monotonic() < deadline or signum == signal.SIGKILL:
                pid, status, usage = os.wait4(child.pid, os.WNOHANG)
                if pid:
                    child.returncode = os.waitstatus_to_exitcode(status)
                    return usage
                time.sleep(0.02)


def crossing_time(trajectory: Path, obstacles: Sequence[Mapping[str, Any]], wheel_radius: float) -> float | None:
    """Time from the front wheels reaching the first obstacle to the rear wheels leaving the last."""
    if not obstacles or not trajectory.is_file():
        return None
    data = np.genfromtxt(trajectory, delimiter=",", names=True, usecols=("time", "x_front", "x_rear"))
    data = np.atleast_1d(data)
    if data.size == 0:
        return None
    start_x = obstacles[0]["x"] - wheel_radius
    end_x = obstacle_end(obstacles[-1]) + wheel_radius
    reached = np.flatnonzero(data["x_front"] >= start_x)
    left = np.flatnonzero(data["x_rear"] >= end_x)
    if not reached.size or not left.size:
        return None
    return round(float(data["time"][left[0]] - data["time"][reached[0]]), 3)


def _run_job_file(job_path: str) -> int:
    """The child process: run the job's scenario with its runner, write the result file."""
    job_path = Path(job_path)
    job = json.loads(job_path.read_text())
    _die_with_parent(job["worker_pid"])
    faulthandler.enable()  # a crash in native code (Exudyn) leaves its Python stack in the stderr file
    result_path = job_path.parent / RESULT_FILE
    try:
        with stopped_by_signals():  # stopped past its wall limit: the run writes its summary first
            runner = load_runner(job["runner"])
            summary = runner(job["scenario"], coupling=job["coupling"], out_dir=job["out_dir"], progress=False,
                             plots=job["run_plots"], algorithm=job["algorithm"])
        result = {"summary": json.loads(json.dumps(summary, default=str))}
    except Interrupted as interrupt:
        return interrupt.exit_code
    except Exception as error:  # any failure of the run is the run's fault, recorded, not raised
        traceback.print_exc()
        result = {"error": f"{type(error).__name__}: {error}"}
    write_json(result_path, result)
    return 0


def load_runner(spec: str) -> Callable[..., Mapping[str, Any]]:
    """"package.module:function" or "/path/to/file.py:function"."""
    module_name, _, function = spec.rpartition(":")
    if module_name.endswith(".py"):
        module_spec = importlib.util.spec_from_file_location(Path(module_name).stem, module_name)
        module = importlib.util.module_from_spec(module_spec)
        module_spec.loader.exec_module(module)
    else:
        module = importlib.import_module(module_name)
    return getattr(module, function)


# ---------------------------------------------------------------------------------------------
# The batch

class BatchProgress:
    """One line: runs done, failed and left, and an estimate of the time left."""

    def __init__(self, total: int, skipped: int, stream=sys.stderr):
        self.total, self.skipped, self.stream = total, skipped, stream
        self.done = self.failed = 0
        self.start = time.perf_counter()
        self.tty = hasattr(stream, "isatty") and stream.isatty()

    def update(self, record: Mapping[str, Any]) -> None:
        self.done += 1
        self.failed += record["outcome"] == FAULT
        finished = self.skipped + self.done
        left = self.total - finished
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.done * left
        width = 30
        filled = round(width * finished / self.total) if self.total else width
        line = (f"[{'#' * filled}{'.' * (width - filled)}] {finished}/{self.total} done, {self.failed} failed, "
                f"{left} left, ETA {_duration(eta)}")
        self.stream.write(("\r" + line) if self.tty else (line + "\n"))
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}h{seconds // 60 % 60:02d}m" if seconds >= 3600 else f"{seconds // 60}m{seconds % 60:02d}s"


def run_batch(sweep: Sweep | str | Path, out_dir: str | Path | None = None, workers: int | None = None,
              scheduler: str | None = None, serial: bool = False, runner: str = DEFAULT_RUNNER,
              progress_stream=sys.stderr) -> list[dict[str, Any]]:
    """Run every run of `sweep` not yet complete in `out_dir` (default results/batch/<name>/),
    then write summary.csv and the plots. `workers` worker processes on a LocalCluster (default
    one per core), or the cluster at `scheduler`, or one after the other in this process
    (`serial`). Returns the records of all runs, in sweep order."""
    if workers is not None and workers < 1:
        raise ConfigError("command line", "--workers", f"expected at least 1 worker process, got {workers}")
    sweep = load_sweep(sweep) if not isinstance(sweep, Sweep) else sweep
    out = Path(out_dir) if out_dir is not None else Path.cwd() / "results" / "batch" / sweep.name
    runs = expand_runs(sweep, runner)
    with OwnedFolder(out, lock_name="batch.lock"):
        return _run_all(sweep, runs, out, workers, scheduler, serial, runner, progress_stream)


def _run_all(sweep: Sweep, runs: list[Run], out: Path, workers: int | None, scheduler: str | None, serial: bool,
             runner: str, progress_stream) -> list[dict[str, Any]]:
    records: dict[str, dict[str, Any]] = {}
    jobs = []
    # Marks the runs this batch starts: a run found marked was started by this batch already, and
    # its worker died under it (dask reschedules the tasks of a dead worker).
    attempt = uuid.uuid4().hex
    for run in runs:
        saved = _saved_record(out, run)
        if saved is not None:
            records[run.run_id] = saved
        else:
            jobs.append({"run_id": run.run_id, "index": run.index, "values": run.values, "scenario": run.scenario,
                         "coupling": sweep.coupling, "algorithm": run.algorithm, "out_dir": str(out / run.run_id),
                         "wall_limit": sweep.wall_limit,
                         "runner": runner, "run_plots": sweep.run_plots, "obstacles": list(run.obstacles),
                         "wheel_radius": run.wheel_radius, "attempt": attempt})
    if records:
        progress_stream.write(f"{len(records)} of {len(runs)} runs already complete in {out}: skipped\n")
    bar = BatchProgress(len(runs), skipped=len(records), stream=progress_stream)
    swept_keys = list(dict.fromkeys(k for run in runs for k in run.values))
    try:
        with contextlib.closing(_execute(jobs, workers, scheduler, serial)) as results:
            for record in results:
                records[record["run_id"]] = record
                bar.update(record)
    except Interrupted as interrupt:  # the runs are stopped; what finished is kept and listed
        bar.close()
        for run in runs:  # with those that finished while the cluster closed
            if run.run_id not in records and (saved := _saved_record(out, run)) is not None:
                records[run.run_id] = saved
        finished = [records[run.run_id] for run in runs if run.run_id in records]
        write_summary_csv(out / "summary.csv", finished, swept_keys)
        interrupt.note = (f"{len(finished)} of {len(runs)} runs finished, listed in {out / 'summary.csv'}; "
                          "the same command runs the rest")
        raise
    bar.close()
    ordered = [records[run.run_id] for run in runs]
    write_summary_csv(out / "summary.csv", ordered, swept_keys)
    plot_batch(out, ordered, sweep, swept_keys)
    return ordered


def _saved_record(out: Path, run: Run) -> dict[str, Any] | None:
    """The record of a run complete in `out`, or None."""
    saved = out / run.run_id / RECORD_FILE
    if not saved.is_file():
        return None
    return {**json.loads(saved.read_text()), "index": run.index, "values": run.values}


def _execute(jobs: list[dict[str, Any]], workers: int | None, scheduler: str | None,
             serial: bool) -> Iterator[dict[str, Any]]:
    if not jobs:
        return
    if serial:
        for job in jobs:
            yield execute_run(job)
        return
    import dask
    from dask.distributed import Client, LocalCluster, as_completed

    # A run that kills its worker is a fault, and only that run: a scheduler that allows no
    # failed attempts (ours) fails every task the dead worker held, so those that had not started
    # are submitted again; one that allows some (an external scheduler's default) runs the task
    # again, and execute_run, finding the run marked as started by this batch, records the
    # fault instead of running it. The workers' own profiler (a sample every 10 ms) and the 20 ms
    # event-loop ticks took CPU from the runs (benchmarks/bench_batch.py on 2 cores: speed-up
    # 1.57 with them, 1.67 to 1.79 without).
    with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                          "distributed.scheduler.worker-saturation": 1.0,
                          "distributed.worker.profile.enabled": False,
                          "distributed.admin.tick.interval": "1s"}):
        client = cluster = None
        try:
            if scheduler:
                try:
                    client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
                except ValueError as error:
                    raise ConfigError("command line", "--scheduler", f"expected an address such as "
                                      f"tcp://HOST:PORT ({error})") from None
                except (OSError, TimeoutError) as error:
                    raise ConfigError("command line", "--scheduler", f"no dask scheduler answers at {scheduler} "
                                      f"within {SCHEDULER_TIMEOUT} s ({error})") from None
            else:
                with _sigint_ignored():  # the workers leave Ctrl-C to the batch, which stops them
                    cluster = LocalCluster(n_workers=workers if workers is not None else os.cpu_count() or 1,
                                           threads_per_worker=1, processes=True, dashboard_address=None,
                                           silence_logs=logging.CRITICAL)
                client = Client(cluster)
            submitted = {}

            def submit(job: dict[str, Any], attempt: int) -> Any:
                future = client.submit(execute_run, job, key=f"run-{job['run_id']}-{attempt}", pure=False)
                submitted[future] = (job, attempt)
                return future

            running = as_completed([submit(job, 0) for job in jobs])
            for future in running:
                job, attempt = submitted.pop(future)
                try:
                    yield future.result()
                except Exception as error:  # the worker died under the run, or dask lost it
                    if not _started(job) and attempt < RESUBMITS:  # it was waiting on the dead worker
                        running.add(submit(job, attempt + 1))
                        continue
                    yield {"run_id": job["run_id"], "index": job["index"], "values": job["values"],
                           **{k: None for k in RESULT_COLUMNS}, "outcome": FAULT,
                           "error": f"{type(error).__name__}: {error}"}
        finally:
            with deferred:  # a second Ctrl-C waits for the cluster to close
                if client is not None:
                    client.close()
                if cluster is not None:
                    cluster.close()


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while processes are started: they inherit it (only the main thread can)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _started(job: Mapping[str, Any]) -> bool:
    """Whether this batch started the run (its mark is in the run's folder)."""
    try:
        return json.loads((Path(job["out_dir"]) / JOB_FILE).read_text()).get("attempt") == job["attempt"]
    except (OSError, ValueError):
        return False


def write_summary_csv(path: Path, records: Sequence[Mapping[str, Any]], swept_keys: Sequence[str]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["run_id", *swept_keys, *RESULT_COLUMNS])
        for record in records:
            writer.writerow([record["run_id"], *(_cell(record["values"].get(k)) for k in swept_keys),
                             *(_cell(record.get(k)) for k in RESULT_COLUMNS)])


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, (dict, list)):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


# ---------------------------------------------------------------------------------------------
# Plots

OUTCOME_COLOURS = {"completed": "tab:green", "emergency_stop": "tab:orange", "timeout": "tab:gray",
                   "tipped_over": "tab:red", FAULT: "black"}


def _column(records: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
    """A numeric column of the records: a swept value or a result; NaN where there is none."""
    def number(record: Mapping[str, Any]) -> float:
        value = record["values"].get(key, record.get(key))
        return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan
    return np.array([number(r) for r in records])


def plot_batch(out: Path, records: Sequence[Mapping[str, Any]], sweep: Sweep, swept_keys: Sequence[str]) -> list[Path]:
    """success_map.png (outcome over two keys) and crossing_time.png (time to cross against
    obstacle size); a plot whose data is missing is left out."""
    from .plots import plt

    written = []
    numeric = [k for k in (*swept_keys, "obstacle_size") if np.isfinite(_column(records, k)).any()]
    keys = sweep.success_map or (tuple(numeric[:2]) if len(numeric) >= 2 else None)
    if keys:
        # One panel per obstacle type when they differ: their sizes are not on one scale.
        types = [str(r.get("obstacle_type") or "") for r in records]
        panels = list(dict.fromkeys(types))
        fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels) + 1, 4.5), squeeze=False, sharey=True,
                                 constrained_layout=True)
        xs, ys = _column(records, keys[0]), _column(records, keys[1])
        outcomes = [r["outcome"] or FAULT for r in records]
        for ax, panel in zip(axes[0], panels):
            for outcome in dict.fromkeys(outcomes):
                chosen = np.array([o == outcome and t == panel for o, t in zip(outcomes, types)])
                if chosen.any():
                    ax.scatter(xs[chosen], ys[chosen], s=80, label=f"{outcome} ({chosen.sum()})",
                               color=OUTCOME_COLOURS.get(outcome, "tab:purple"), edgecolors="k", alpha=0.8)
            ax.set(xlabel=keys[0], title=panel or None)
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
        axes[0][0].set_ylabel(keys[1])
        fig.suptitle(f"{sweep.name}: outcome of {len(records)} runs")
        written.append(out / "success_map.png")
        fig.savefig(written[-1], dpi=100, bbox_inches="tight")
        plt.close(fig)
    if sweep.size_key is None:
        return written
    sizes, times = _column(records, sweep.size_key), _column(records, "crossing_time")
    if np.isfinite(sizes).any():
        fig, ax = plt.subplots(figsize=(7, 5))
        types = [str(r.get("obstacle_type") or "") for r in records]
        for number, kind in enumerate(dict.fromkeys(types)):
            colour = f"C{number}"  # one colour per obstacle type, crossed or not
            chosen = np.array([t == kind for t in types])
            crossed = chosen & np.isfinite(times)
            ax.scatter(sizes[crossed], times[crossed], color=colour, label=f"{kind or 'obstacle'}: crossed", s=50)
            missed = chosen & ~np.isfinite(times)
            if missed.any():
                ax.scatter(sizes[missed], np.zeros(missed.sum()), color=colour, marker="x", s=60,
                           label=f"{kind or 'obstacle'}: not crossed (drawn at 0)")
        size_label = ("obstacle size [m]: step height, descent depth, ditch width, ramp rise"
                      if sweep.size_key == "obstacle_size" else sweep.size_key)
        ax.set(xlabel=size_label, ylabel="time to cross [s]",
               title=f"{sweep.name}: front wheels at the obstacle to rear wheels past it")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        written.append(out / "crossing_time.png")
        fig.savefig(written[-1], dpi=100, bbox_inches="tight")
        plt.close(fig)
    return written


# ---------------------------------------------------------------------------------------------
# Command line

def add_batch_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser("batch", help="run a sweep of scenarios on dask.distributed")
    parser.add_argument("sweep", help="sweep TOML file")
    parser.add_argument("--workers", type=int, help="worker processes of the local cluster (default: one per core)")
    parser.add_argument("--scheduler", help="address of a running dask scheduler to submit to instead")
    parser.add_argument("--out", help="output folder (default results/batch/<name>/)")
    parser.add_argument("--dry-run", action="store_true", help="check and list the runs, run nothing")
    parser.set_defaults(handler=batch_command)
    return parser


def batch_command(args: argparse.Namespace) -> int:
    """Exit 0 when every run gave a result (whatever its outcome), 1 when a run faulted."""
    sweep = load_sweep(args.sweep)
    if args.dry_run:
        runs = expand_runs(sweep)
        for run in runs:
            print(f"{run.index:4d} {run.run_id}  {_describe(run.values)}")
        print(f"{len(runs)} runs, all valid")
        return 0
    records = run_batch(sweep, out_dir=args.out, workers=args.workers, scheduler=args.scheduler)
    faults = [r for r in records if r["outcome"] == FAULT]
    counts = {o: sum(r["outcome"] == o for r in records) for o in dict.fromkeys(r["outcome"] for r in records)}
    print(f"{len(records)} runs: " + ", ".join(f"{n} {o}" for o, n in counts.items()))
    for record in faults:
        print(f"fault in run {record['run_id']} ({_describe(record['values'])}): {record['error']}", file=sys.stderr)
    return 1 if faults else 0


if __name__ == "__main__":
    raise SystemExit(_run_job_file(sys.argv[1]))
