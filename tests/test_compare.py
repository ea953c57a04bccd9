"""Comparison with references: identical data passes, a perturbed signal fails with the right
signal, time and amount; references and cases files are checked on load."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from cosim.compare import add_compare_command, check_tolerances, compare_files, compare_run, plot_failures
from cosim.reference import CASES_FILE, default_tolerances, load_cases, write_reference_csv
from cosim.master.trajectory import TrajectoryWriter, read_trajectory
from interface.config import REPO_ROOT, ConfigError
from interface.signals import ALL_SIGNALS

TOLERANCES = default_tolerances()
SIGNALS = tuple(TOLERANCES)
DT = 0.01
REPO_ROOT_SCENARIO = REPO_ROOT / "sweeps" / "bench_base.toml"
MODE_SWITCH = (3.0, 6.0)   # the reference is in mode 1 between these times


def trajectory(end=10.0, ext_rear_bump=None, mode_switch=MODE_SWITCH, pitch_shift=0.0):
    """A drive over a step, smooth signals: column -> array, with optional perturbations."""
    t = np.round(np.arange(0.0, end + DT / 2, DT), 6)
    rows = {
        "x": 0.3 * t,
        "z": 0.2 + 0.05 * np.sin(0.5 * t),
        "pitch": 0.3 * np.sin(np.clip(t - 1.0 - pitch_shift, 0.0, None)),  # level for the first second
        "bend_angle": 0.4 * np.sin(0.7 * t),
        "ext_front": 0.1 * (1 - np.cos(0.3 * t)),
        "ext_rear": np.full_like(t, 0.2),
        "mode": ((t >= mode_switch[0]) & (t < mode_switch[1])).astype(int),
    }
    if ext_rear_bump is not None:
        start, stop, amount = ext_rear_bump
        rows["ext_rear"] = rows["ext_rear"] + np.where((t >= start) & (t <= stop), amount, 0.0)
    return t, rows


def write_run(folder: Path, t, rows) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    with TrajectoryWriter(folder / "trajectory.csv", list(rows)) as writer:
        for i, ti in enumerate(t):
            writer.write(float(ti), {k: (int(v[i]) if ALL_SIGNALS[k].type == "Integer" else float(v[i]))
                                     for k, v in rows.items()})
    return folder / "trajectory.csv"


@pytest.fixture
def reference(tmp_path):
    run_csv = write_run(tmp_path / "ref_run", *trajectory())
    ref_csv = tmp_path / "refs" / "bump.csv"
    ref_csv.parent.mkdir()
    write_reference_csv(run_csv, ref_csv, TOLERANCES)
    return ref_csv


def test_the_default_tolerances_name_interface_signals_the_brief_asks_for():
    assert set(SIGNALS) == {"x", "z", "pitch", "bend_angle", "ext_front", "ext_rear", "mode"}


def test_identical_data_is_inside_every_tube(tmp_path, reference):
    run_csv = write_run(tmp_path / "run", *trajectory())
    comparison = compare_files(run_csv, reference, TOLERANCES)
    assert comparison.passed, comparison.report()
    assert [s.name for s in comparison.signals] == list(SIGNALS)
    assert "PASS" in comparison.report()


def test_a_bump_fails_on_that_signal_only_with_its_time_and_amount(tmp_path, reference):
    run_csv = write_run(tmp_path / "run", *trajectory(ext_rear_bump=(4.0, 5.0, 0.05)))
    comparison = compare_files(run_csv, reference, TOLERANCES)
    assert not comparison.passed
    failing = [s for s in comparison.signals if not s.inside]
    assert [s.name for s in failing] == ["ext_rear"]
    bump = failing[0]
    assert bump.first_out == pytest.approx(4.0, abs=DT)
    assert bump.last_out == pytest.approx(5.0, abs=DT)
    assert bump.samples_out == pytest.approx(101, abs=2)
    # 0.05 m above a constant reference, tube 0.005 m wide: 0.045 m outside
    assert bump.worst_excess == pytest.approx(0.05 - TOLERANCES["ext_rear"]["value"], rel=1e-6)
    assert bump.worst_run == pytest.approx(0.25) and bump.worst_reference == pytest.approx(0.2)
    report = comparison.report()
    assert "ext_rear" in report and "t = 4.00 s" in report and "0.045 m outside" in report


def test_a_bump_smaller_than_the_tolerance_passes(tmp_path, reference):
    run_csv = write_run(tmp_path / "run", *trajectory(ext_rear_bump=(4.0, 5.0, 0.004)))
    assert compare_files(run_csv, reference, TOLERANCES).passed


def test_time_tolerance_absorbs_a_small_shift_and_not_a_large_one(tmp_path, reference):
    late = TOLERANCES["pitch"]["time"] / 2
    assert compare_files(write_run(tmp_path / "a", *trajectory(pitch_shift=late)), reference, TOLERANCES).passed
    comparison = compare_files(write_run(tmp_path / "b", *trajectory(pitch_shift=0.5)), reference, TOLERANCES)
    assert [s.name for s in comparison.signals if not s.inside] == ["pitch"]


def test_a_late_mode_switch_fails_at_the_switch(tmp_path, reference):
    ok = compare_files(write_run(tmp_path / "a", *trajectory(mode_switch=(3.1, 6.0))), reference, TOLERANCES)
    assert ok.passed, ok.report()
    late = compare_files(write_run(tmp_path / "b", *trajectory(mode_switch=(3.5, 6.0))), reference, TOLERANCES)
    mode = next(s for s in late.signals if s.name == "mode")
    assert not mode.inside
    # the tube allows mode 0 until 3.0 + 0.2 s; the run stays in 0 until 3.5 s
    assert mode.first_out == pytest.approx(3.0 + TOLERANCES["mode"]["time"], abs=2 * DT)
    assert mode.last_out == pytest.approx(3.5 - DT, abs=DT)
    assert mode.worst_excess == pytest.approx(1.0)


def test_a_run_that_stops_early_fails(tmp_path, reference):
    comparison = compare_files(write_run(tmp_path / "run", *trajectory(end=5.0)), reference, TOLERANCES)
    assert not comparison.passed
    assert any("ends at t = 5.00 s" in p for p in comparison.problems)


def test_overlay_plot_per_failing_signal(tmp_path, reference):
    run_csv = write_run(tmp_path / "run", *trajectory(ext_rear_bump=(4.0, 5.0, 0.05)))
    written = plot_failures(compare_files(run_csv, reference, TOLERANCES), tmp_path / "plots")
    assert [p.name for p in written] == ["compare_ext_rear.png"]
    assert written[0].stat().st_size > 10_000


def test_command_exit_codes_and_reference_json(tmp_path, reference):
    meta = {"scenario": "scenarios/flat.toml", "scenario_sha256": "0" * 64, "coupling": "standalone",
            "command": "python -m cosim reference update bump",
            "tolerances": {**TOLERANCES, "ext_rear": {"time": 0.2, "value": 0.06}}}
    reference.with_suffix(".json").write_text(json.dumps(meta))
    parser = argparse.ArgumentParser()
    add_compare_command(parser.add_subparsers())
    write_run(tmp_path / "same", *trajectory())
    write_run(tmp_path / "bumped", *trajectory(ext_rear_bump=(4.0, 5.0, 0.05)))
    write_run(tmp_path / "worse", *trajectory(ext_rear_bump=(4.0, 5.0, 0.08)))
    exits = {}
    for run in ("same", "bumped", "worse"):
        args = parser.parse_args(["compare", str(tmp_path / run), str(reference)])
        exits[run] = args.handler(args)
    # the JSON's wider ext_rear tolerance (0.06 m) takes the 0.05 m bump, not the 0.08 m one
    assert exits == {"same": 0, "bumped": 0, "worse": 1}
    assert (tmp_path / "worse" / "compare" / "compare_ext_rear.png").is_file()
    # the scenario's hash does not match the one recorded: the reference is stale
    assert any("changed since the reference" in w for w in compare_run(tmp_path / "same", reference).warnings)


def test_reference_csv_keeps_time_and_the_compared_signals(tmp_path, reference):
    data = read_trajectory(reference)
    assert data.dtype.names == ("time", *SIGNALS)
    assert set(np.unique(data["mode"])) == {0.0, 1.0}
    assert reference.read_text().splitlines()[1].endswith(",0")  # integers stay integers


def test_bad_tolerances_name_file_and_key():
    with pytest.raises(ConfigError, match=r"refs.json: tolerances.pich: not a signal"):
        check_tolerances({"pich": {"time": 0.1, "value": 0.1}}, "refs.json")
    with pytest.raises(ConfigError, match=r"tolerances.x.value: .*out of range"):
        check_tolerances({"x": {"time": 0.1, "value": -1.0}}, "refs.json")
    with pytest.raises(ConfigError, match=r"tolerances.x: expected \{time = s, value = m\}"):
        check_tolerances({"x": {"time": 0.1}}, "refs.json")


def test_shipped_cases_load_and_point_at_scenarios():
    cases = load_cases(CASES_FILE)
    assert {"flat", "flat_cosim"} <= set(cases)
    assert {c["coupling"] for c in cases.values()} == {"standalone", "cosim"}
    assert all(set(c["tolerances"]) >= set(SIGNALS) for c in cases.values())


def test_bad_case_names_file_and_key(tmp_path):
    cases = tmp_path / "cases.toml"
    cases.write_text('[tolerances]\nx = {time = 0.1, value = 0.01}\n'
                     '[cases.a]\nscenario = "scenarios/flat.toml"\ncoupling = "fmu"\n')
    with pytest.raises(ConfigError, match=r"cases.toml: cases.a.coupling: expected one of"):
        load_cases(cases)
    cases.write_text('[tolerances]\nx = {time = 0.1, value = 0.01}\n'
                     '[cases.a]\nscenario = "scenarios/none.toml"\ncoupling = "cosim"\n')
    with pytest.raises(ConfigError, match=r"cases.a.scenario: no scenario file"):
        load_cases(cases)


def test_reference_update_then_an_identical_run_passes(tmp_path):
    """A real standalone run becomes a reference; running it again stays inside every tube."""
    from cosim.reference import update_references
    from cosim.run import run_scenario

    cases = tmp_path / "cases.toml"
    cases.write_text(tomli_w.dumps({"tolerances": TOLERANCES})
                     + '[cases.short]\nscenario = "sweeps/bench_base.toml"\ncoupling = "standalone"\n'
                       '[cases.short.tolerances]\nx = {time = 0.1, value = 0.01}\n')
    written, refused = update_references(["short"], cases, out_dir=tmp_path)
    assert not refused
    meta = written["short"]
    assert meta["tolerances"]["x"] == {"time": 0.1, "value": 0.01} and meta["coupling"] == "standalone"
    assert meta["command"] == "python -m cosim reference update short"
    assert json.loads((tmp_path / "short.json").read_text()) == meta
    assert read_trajectory(tmp_path / "short.csv")["time"][-1] == pytest.approx(8.0)
    run_scenario(REPO_ROOT_SCENARIO, coupling="standalone", out_dir=tmp_path / "again", plots=False)
    comparison = compare_run(tmp_path / "again", tmp_path / "short.csv")
    assert comparison.passed and not comparison.warnings, comparison.report()
