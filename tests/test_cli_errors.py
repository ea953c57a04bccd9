"""Bad input on the command line: one line on stderr naming the file, key or option and what was
expected, exit 2, no traceback (a traceback would fail these tests: they call the command line's
main in this process)."""
from __future__ import annotations

import pytest

from cosim.cli import main
from interface.resources import data_file

from systems import oscillator

SCENARIO = 'name = "bad"\nend_time = 0.05\ngoal_x = 3.0\n[terrain]\nfriction = 0.5\nobstacles = []\n'
BASE = data_file("scenarios", "step_0.25.toml")


def one_line_error(capsys, argv: list[str], *expected: str) -> str:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and err.startswith("error: "), err
    for text in expected:
        assert text in err, err
    return err


@pytest.mark.parametrize("content, expected", [
    (b"name = \"caf\xe9\"\n", "is not UTF-8 text (byte 0xe9 at offset 11)"),
    (SCENARIO.encode().replace(b"bad", b"b\0d"), "holds a NUL character (at offset 9); expected TOML text"),
    (SCENARIO.encode() + b"[controller]\nnosuchkey = 1\n", "controller.nosuchkey: unknown key (known here: climb"),
    (SCENARIO.encode().replace(b"goal_x = 3.0", b"goal_x = 0"), "goal_x: the goal must lie ahead of the start"),
])
def test_a_broken_scenario_names_the_file_and_what_was_expected(tmp_path, capsys, content, expected):
    scenario = tmp_path / "bad.toml"
    scenario.write_bytes(content)
    one_line_error(capsys, ["run", scenario, "--standalone", "--out", tmp_path / "out"], f"error: {scenario}: ",
                   expected)
    assert not (tmp_path / "out").exists()


def test_a_byte_order_mark_is_read_past(tmp_path, capsys):
    scenario = tmp_path / "bom.toml"
    scenario.write_bytes(b"\xef\xbb\xbf" + SCENARIO.encode())
    assert main(["run", str(scenario), "--standalone", "--no-plots", "--out", str(tmp_path / "out")]) == 1  # timeout
    assert (tmp_path / "out" / "summary.json").is_file()


@pytest.mark.parametrize("text, expected", [
    ("plots = 5\n", "sweep.toml: plots: expected a table (success_map, size), got 5"),
    ("[random]\ncount = 2\nseed = 1\n[random.course]\nsettings = 5\n",
     "sweep.toml: random.course.settings: expected a string, got 5"),
    ('[random]\ncount = 2\nseed = -1\n"terrain.friction" = {min = 0.3, max = 0.7}\n',
     "sweep.toml: random.seed: -1 is out of range [0, inf]"),
    ('[grid]\n"vehicle.wheel_radius.x" = [0.1]\n',
     "grid.vehicle.wheel_radius.x: expected vehicle.KEY: the vehicle file's [vehicle] table holds plain values"),
])
def test_a_broken_sweep_names_the_file_and_key(tmp_path, capsys, text, expected):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'name = "s"\nbase = "{BASE}"\n' + text)
    one_line_error(capsys, ["batch", sweep, "--dry-run"], expected)


@pytest.mark.parametrize("options, expected", [
    (["--seed", "-1"], "command line: --seed: expected a seed of 0 or more, got -1"),
    (["--seed", "1", "--obstacles", "1000"], "the course drawn (nothing written to"),
])
def test_course_options_are_checked_before_anything_is_written(tmp_path, capsys, options, expected):
    out = tmp_path / "course.toml"
    one_line_error(capsys, ["course", *options, "--out", out], expected)
    assert not out.exists()


def test_course_out_that_is_a_folder(tmp_path, capsys):
    one_line_error(capsys, ["course", "--seed", "1", "--out", tmp_path],
                   f"command line: --out: {tmp_path} is a folder; expected the scenario file to write")


def test_a_stop_time_that_is_not_a_number(fmus, tmp_path, capsys):
    ssp = oscillator(fmus, tmp_path / "ssp")
    one_line_error(capsys, ["simulate", ssp, "--stop-time", "nan", "--out", tmp_path / "out"],
                   "stop time must be a finite number, got nan")


def test_an_fmu_override_that_is_a_folder(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text(SCENARIO)
    folder = tmp_path / "Controller.fmu"
    folder.mkdir()
    one_line_error(capsys, ["run", scenario, "--fmu", f"controller={folder}", "--out", tmp_path / "out"],
                   f"component 'controller': {folder} is a folder, expected an FMU file")
