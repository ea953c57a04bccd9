"""Output stays in its folder and a run owns it: names are checked before anything is written; a
second run into a folder in use is refused, a finished one is refused or cleared by --overwrite;
a full disk or an unwritable folder is a one-line message with every row whole and summary.json
whole or absent (a real tmpfs mount of a few kB)."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cosim.batch import load_sweep
from interface.config import REPO_ROOT, ConfigError
from interface.scenario import scenario_from_dict

from processes import LONG_RUN, start, stop_with, wait_for_rows, whole_rows

SHORT_RUN = LONG_RUN.replace("end_time = 120.0", "end_time = 0.3")


def cosim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cosim", *map(str, args)], cwd=REPO_ROOT, capture_output=True,
                          text=True, timeout=300)


def one_line_error(result: subprocess.CompletedProcess, *words: str) -> str:
    """Exit 2 with one line on stderr that holds `words`, no traceback."""
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("name", ["../../../escaped", "/tmp/escaped-abs", "", "x" * 300, "a\nb", ".hidden", "a\\b"])
def test_a_name_that_would_leave_its_folder_is_refused_before_anything_is_written(tmp_path, name):
    scenario = tmp_path / "bad.toml"
    scenario.write_text(SHORT_RUN.replace('name = "long"', f"name = {json.dumps(name)}"))
    runs = REPO_ROOT / "results" / "runs"
    before = set(runs.iterdir()) if runs.is_dir() else set()
    one_line_error(cosim("run", scenario, "--standalone"), str(scenario), "name: expected a name of 1 to 100")
    assert (set(runs.iterdir()) if runs.is_dir() else set()) == before
    assert not [p for folder in (Path("/tmp"), *REPO_ROOT.parents) for p in folder.glob("escaped*")]
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'name = {json.dumps(name)}\nbase = "{REPO_ROOT / "scenarios" / "step_0.25.toml"}"\n')
    with pytest.raises(ConfigError) as error:
        load_sweep(sweep)
    assert error.value.key == "name"


def test_a_second_run_into_a_folder_in_use_is_refused_naming_it(tmp_path):
    scenario = tmp_path / "long.toml"
    scenario.write_text(LONG_RUN)
    out = tmp_path / "out"
    first = start(["-m", "cosim", "run", str(scenario), "--standalone", "--no-plots", "--out", str(out)])
    try:
        wait_for_rows(out / "trajectory.csv", 20, first)
        rows = len(whole_rows(out / "trajectory.csv"))
        line = one_line_error(cosim("run", scenario, "--standalone", "--out", out, "--overwrite"),
                              f"output folder {out}: is in use by another run (process {first.pid}")
        assert "--out" in line
        time.sleep(0.3)
        assert len(whole_rows(out / "trajectory.csv")) > rows   # the first run went on, untouched
    finally:
        stop_with(first, signal.SIGTERM)
    assert json.loads((out / "summary.json").read_text())["outcome"] == "interrupted"


def test_a_finished_folder_is_refused_or_cleared_of_the_earlier_runs_files(tmp_path):
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT_RUN)
    out = tmp_path / "out"
    assert cosim("run", scenario, "--out", out, "--no-plots").returncode == 1   # cosim: ssp/ and cosim/
    (out / "filmstrip.png").write_text("an earlier run's picture")
    (out / "notes.txt").write_text("the user's own file")
    line = one_line_error(cosim("run", scenario, "--standalone", "--out", out), f"output folder {out}: holds an "
                          "earlier run (trajectory.csv, summary.json, filmstrip.png, ssp, cosim)", "--overwrite")
    assert line
    assert (out / "ssp").is_dir()                                                # refused: nothing touched
    replaced = cosim("run", scenario, "--standalone", "--out", out, "--no-plots", "--overwrite")
    assert replaced.returncode == 1, replaced.stderr                              # timeout at 0.3 s
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "summary.json", "trajectory.csv"]
    assert json.loads((out / "summary.json").read_text())["coupling"] == "standalone"


@pytest.mark.parametrize("command", ["run", "simulate", "batch"])
def test_an_out_that_is_a_file_or_under_one_is_a_one_line_error(tmp_path, command):
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT_RUN)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'name = "s"\nbase = "{scenario}"\n[grid]\n"terrain.friction" = [0.5]\n')
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    given = {"run": ["run", scenario, "--standalone"], "simulate": ["simulate", tmp_path, "--stop-time", "1"],
             "batch": ["batch", sweep, "--workers", "1"]}[command]
    one_line_error(cosim(*given, "--out", a_file), f"output folder {a_file}: is a file, expected a folder")
    one_line_error(cosim(*given, "--out", a_file / "sub"), f"output folder {a_file / 'sub'}: lies under a file")


@pytest.fixture
def tmpfs(tmp_path):
    """Mounts a tmpfs of the given size (and options) at tmp_path/mnt; unmounts it after."""
    mounted = []

    def mount(size: str, options: str = "") -> Path:
        point = tmp_path / f"mnt{len(mounted)}"
        point.mkdir()
        result = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}{options}", "tmpfs", str(point)],
                                capture_output=True, text=True)
        if result.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here (needs root): {result.stderr.strip()}")
        mounted.append(point)
        return point

    yield mount
    for point in mounted:
        subprocess.run(["umount", str(point)], check=True)


def test_a_full_disk_is_a_message_with_every_row_whole_and_no_half_summary(tmpfs):
    disk = tmpfs("48k")
    scenario = disk.parent / "long.toml"
    scenario.write_text(LONG_RUN)
    out = disk / "run"
    result = cosim("run", scenario, "--standalone", "--no-plots", "--out", out)
    line = one_line_error(result, "No space left on device")
    assert f"cannot write {out}" in line
    rows = whole_rows(out / "trajectory.csv")
    assert 10 <= len(rows) < 100 and [float(r[0]) for r in rows] == pytest.approx([k * 0.01 for k in range(len(rows))])
    summary = out / "summary.json"
    assert not summary.exists() or json.loads(summary.read_text())["outcome"] == "fault"
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]                  # no temporary left


def test_a_read_only_folder_is_a_one_line_error(tmpfs):
    disk = tmpfs("1m", ",ro")
    scenario = disk.parent / "short.toml"
    scenario.write_text(SHORT_RUN)
    one_line_error(cosim("run", scenario, "--standalone", "--out", disk), f"output folder {disk}: cannot be written",
                   "Read-only file system")
    one_line_error(cosim("run", scenario, "--standalone", "--out", disk / "sub"),
                   f"output folder {disk / 'sub'}: cannot be created: Read-only file system")


def test_a_goal_not_ahead_of_the_start_is_refused():
    scenario = {"name": "g", "end_time": 1.0, "goal_x": 0.0, "terrain": {"friction": 0.5, "obstacles": []}}
    for goal in (0.0, -1.0):
        with pytest.raises(ConfigError) as error:
            scenario_from_dict({**scenario, "goal_x": goal})
        assert error.value.key == "goal_x" and "ahead of the start" in error.value.problem


def test_runs_of_one_scenario_started_together_get_default_folders_of_their_own(tmp_path):
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT_RUN.replace("end_time = 0.3", "end_time = 0.05"))
    runs = [subprocess.Popen([sys.executable, "-m", "cosim", "run", str(scenario), "--standalone", "--no-plots"],
                             cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(3)]
    for run in runs:
        _, stderr = run.communicate(timeout=120)
        assert run.returncode == 1, stderr                                  # each a timeout at 0.05 s
    folders = sorted((tmp_path / "results" / "runs").iterdir())
    assert len(folders) == 3 and all((f / "summary.json").is_file() for f in folders)
