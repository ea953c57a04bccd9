"""Scenario and vehicle files: good ones load, each bad one fails naming its file and key."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from interface.config import REPO_ROOT, ConfigError, load_toml
from interface.scenario import heightmap_inline, load_scenario, scenario_from_dict

GOOD = """
name = "t"
end_time = 10.0
goal_x = 4.0
[terrain]
friction = 0.5
obstacles = [{ type = "step", x = 2.5, height = 0.25 }]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


def test_every_shipped_scenario_loads():
    files = sorted((REPO_ROOT / "scenarios").glob("*.toml"))
    assert len(files) >= 10
    for path in files:
        scenario = load_scenario(path)
        assert scenario.profile[0, 0] < 0 < scenario.goal_x < scenario.profile[-1, 0]


def test_obstacles_build_the_profile(tmp_path):
    text = GOOD.replace('obstacles = [{ type = "step", x = 2.5, height = 0.25 }]',
                        'obstacles = [{ type = "ditch", x = 2.5, width = 0.5, depth = 0.6 },'
                        ' { type = "descent", x = 5.0, depth = 0.3 }]')
    profile = load_scenario(write(tmp_path, text)).profile
    np.testing.assert_allclose(profile[1:-1], [[2.5, 0], [2.5, -0.6], [3.0, -0.6], [3.0, 0], [5.0, 0], [5.0, -0.3]])
    assert profile[-1, 1] == -0.3


def test_ramps_build_slopes_and_a_step_may_stand_where_a_ramp_ends(tmp_path):
    obstacles = ('[{ type = "ramp", x = 2.5, length = 1.0, rise = 0.1 }, { type = "step", x = 3.5, height = 0.2 }, '
                 '{ type = "ramp", x = 3.5, length = 1.0, rise = 0.1 }, { type = "ramp", x = 5.0, length = 2.0, '
                 'rise = -0.5 }]')
    text = GOOD.replace('[{ type = "step", x = 2.5, height = 0.25 }]', obstacles)
    profile = load_scenario(write(tmp_path, text)).profile
    np.testing.assert_allclose(profile[1:-1], [[2.5, 0], [3.5, 0.1], [3.5, 0.3], [4.5, 0.4], [5.0, 0.4], [7.0, -0.1]])
    assert profile[-1, 1] == pytest.approx(-0.1)


RAMP = GOOD.replace('[{ type = "step", x = 2.5, height = 0.25 }]', '[{ type = "ramp", x = 2.5, length = 1.0, rise = 0.1 }]')


@pytest.mark.parametrize("label, replace, key, message", [
    ("too steep", ("rise = 0.1", "rise = -0.6"), "terrain.obstacles[0].rise", "at most 30 deg"),
    ("level", ("rise = 0.1", "rise = 0"), "terrain.obstacles[0].rise", "must rise"),
    ("no length", ("length = 1.0, ", ""), "terrain.obstacles[0].length", "missing required key"),
    ("a step inside it", ("}]", '}, { type = "step", x = 3.0, height = 0.2 }]'), "terrain.obstacles[1].x", "overlap"),
    ("two steps at one x", ('[{ type = "ramp", x = 2.5, length = 1.0, rise = 0.1 }]',
                            '[{ type = "step", x = 2.5, height = 0.1 }, { type = "step", x = 2.5, height = 0.1 }]'),
     "terrain.obstacles[1].x", "overlap"),
])
def test_bad_ramps_name_the_obstacle(tmp_path, label, replace, key, message):
    with pytest.raises(ConfigError) as caught:
        load_scenario(write(tmp_path, RAMP.replace(*replace)))
    assert caught.value.key == key and message in str(caught.value)


def test_overrides_reach_the_vehicle_tables(tmp_path):
    scenario = load_scenario(write(tmp_path, GOOD + "[vehicle]\nwheel_radius = 0.21\n[solver]\nstep_size = 0.005\n"))
    assert scenario.params["vehicle"]["wheel_radius"] == 0.21
    assert scenario.params["solver"]["step_size"] == 0.005
    assert scenario.params["vehicle"]["axle_spacing"] == 0.6


BAD = [
    ("broken", GOOD.replace("friction = 0.5", "friction = = 0.5"), None, "not valid TOML"),
    ("unknown top key", "colour = 'red'\n" + GOOD, "colour", "unknown key"),
    ("unknown vehicle key", GOOD + "[vehicle]\nwheel_radus = 0.2\n", "vehicle.wheel_radus", "unknown key"),
    ("unknown obstacle key", GOOD.replace("height = 0.25", "height = 0.25, hight = 1"),
     "terrain.obstacles[0].hight", "unknown key"),
    ("unknown obstacle type", GOOD.replace('"step"', '"wall"'), "terrain.obstacles[0].type", "expected one of"),
    ("backwards profile", GOOD.replace('obstacles = [{ type = "step", x = 2.5, height = 0.25 }]',
                                       "profile = [[-4, 0], [3, 0], [2, 0.1], [8, 0.1]]"),
     "terrain.profile[2]", "x runs backwards"),
    ("repeated point", GOOD.replace('obstacles = [{ type = "step", x = 2.5, height = 0.25 }]',
                                    "profile = [[-4, 0], [3, 0], [3, 0], [8, 0.1]]"),
     "terrain.profile[2]", "same point twice"),
    ("friction out of range", GOOD.replace("friction = 0.5", "friction = 1.5"), "terrain.friction", "out of range"),
    ("negative height", GOOD.replace("height = 0.25", "height = -0.25"), "terrain.obstacles[0].height",
     "out of range"),
    ("wrong type", GOOD.replace("end_time = 10.0", 'end_time = "long"'), "end_time", "expected a number"),
    ("missing key", GOOD.replace("goal_x = 4.0", ""), "goal_x", "missing required key"),
    ("start not flat", GOOD.replace("x = 2.5", "x = 1.0"), "terrain", "not on flat ground"),
    ("bad integrator", GOOD + '[solver]\nintegrator = "Euler"\n', "solver.integrator", "expected one of"),
    ("latency between exchange steps", GOOD + "[sensors]\nlatency = 0.015\n", "sensors.latency",
     "whole multiple of the exchange step 0.01 s"),
    ("latency too long", GOOD + "[sensors]\nlatency = 0.06\n", "sensors.latency", "out of range"),
    ("negative latency", GOOD + "[sensors]\nlatency = -0.01\n", "sensors.latency", "out of range"),
    ("latency not a number", GOOD + '[sensors]\nlatency = "10 ms"\n', "sensors.latency", "expected a number"),
]




def test_profile_and_obstacles_together_are_refused(tmp_path):
    text = GOOD.replace("friction = 0.5", "friction = 0.5\nprofile = [[-4, 0], [8, 0]]")
    with pytest.raises(ConfigError, match="exactly one of 'profile' or 'obstacles'"):
        load_scenario(write(tmp_path, text))


@pytest.mark.parametrize("label, text, key, message", [BAD[2], BAD[5]], ids=[BAD[2][0], BAD[5][0]])
def test_command_line_reports_bad_scenario_without_traceback(tmp_path, label, text, key, message):
    path = write(tmp_path, text)
    result = subprocess.run([sys.executable, "-m", "cosim", "run", str(path), "--standalone",
                             "--out", str(tmp_path / "out")], capture_output=True, text=True, cwd=REPO_ROOT)
    assert result.returncode != 0
    assert "Traceback" not in result.stderr
    assert str(path) in result.stderr and key in result.stderr and message in result.stderr
    assert not (tmp_path / "out").exists()


# The terrain in 3D: (label, text, key, message, heightmap CSV text or None)
ANGLED = GOOD.replace("height = 0.25 }", "height = 0.25, angle_deg = 20 }")
HEIGHTMAP = GOOD + 'heightmap = { file = "relief.csv", spacing = 0.1, origin = [3.0, -0.5] }\n'
BAD_3D = [
    ("cross slope too steep", GOOD + "cross_slope_deg = 25.0\n", "terrain.cross_slope_deg", "out of range", None),
    ("angle too large", ANGLED.replace("angle_deg = 20", "angle_deg = 50"), "terrain.obstacles[0].angle_deg",
     "out of range", None),
    ("angle not a number", ANGLED.replace("angle_deg = 20", 'angle_deg = "steep"'),
     "terrain.obstacles[0].angle_deg", "expected a number", None),
    ("angled edge at the start", ANGLED.replace("x = 2.5", "x = 1.8").replace("angle_deg = 20", "angle_deg = 45"),
     "terrain.obstacles[0]", "reaches the start", None),
    ("heightmap file missing", HEIGHTMAP, "terrain.heightmap.file", "cannot be read", None),
    ("heightmap with a header", HEIGHTMAP, "terrain.heightmap.file", "not a CSV of numbers", "a,b\n0,0\n0,0\n"),
    ("heightmap of one row", HEIGHTMAP, "terrain.heightmap.file", "at least 2 rows", "0,0,0\n"),
    ("heightmap under the start", HEIGHTMAP.replace("origin = [3.0, -0.5]", "origin = [0.5, -0.05]"),
     "terrain.heightmap", "not zero under the start", "0.01,0.01\n0.01,0.01\n"),
    ("heightmap beyond the side", HEIGHTMAP.replace("origin = [3.0, -0.5]", "origin = [3.0, 1.95]"),
     "terrain.heightmap.origin", "reaches y = +-2", "0,0\n0,0\n"),
    ("heightmap unknown key", HEIGHTMAP.replace("spacing", "spcing"), "terrain.heightmap.spcing", "unknown key",
     "0,0\n0,0\n"),
    ("heightmap twice", HEIGHTMAP.replace("spacing", "heights = [[0, 0], [0, 0]], spacing"), "terrain.heightmap",
     "exactly one of 'file'", "0,0\n0,0\n"),
]


@pytest.mark.parametrize("label, text, key, message, csv", [(*bad, None) for bad in BAD] + BAD_3D,
                         ids=[b[0] for b in BAD + BAD_3D])
def test_bad_scenario_names_file_and_key(tmp_path, label, text, key, message, csv):
    """A broken scenario (a 3D terrain's heightmap CSV beside it, where given) names its file and key."""
    if csv is not None:
        (tmp_path / "relief.csv").write_text(csv)
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as caught:
        load_scenario(path)
    assert caught.value.source == str(path)
    assert caught.value.key == key
    assert message in str(caught.value)


def test_a_heightmap_is_read_next_to_its_scenario_and_adds_to_the_obstacles(tmp_path, monkeypatch):
    (tmp_path / "relief.csv").write_text("0,0.1,0\n0,0.2,0\n")  # rows per y, columns per x
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    monkeypatch.chdir(folder)
    scenario = load_scenario(write(tmp_path, HEIGHTMAP))
    relief = scenario.relief
    assert relief.heightmap.heights.shape == (2, 3)
    assert float(relief.height(3.1, -0.5)) == pytest.approx(0.25 + 0.1)  # on the step, at a node
    assert float(relief.height(3.1, -0.4)) == pytest.approx(0.25 + 0.2)
    assert float(relief.height(3.5, 0.0)) == pytest.approx(0.25)  # beyond the map
    assert load_scenario(write(tmp_path, GOOD)).relief is None  # extruded: the 2D terrain


def test_a_heightmap_file_is_written_inline_for_where_its_folder_is_not(tmp_path):
    """What the FMUs are given: the scenario's text alone, with the map's heights in it."""
    (tmp_path / "relief.csv").write_text("0,0.1,0\n0,0.2,0.05\n")
    path = write(tmp_path, HEIGHTMAP)
    data = load_toml(path)
    inline = heightmap_inline(data, load_scenario(path))
    assert "file" not in inline["terrain"]["heightmap"]
    moved = scenario_from_dict(inline, source="an FMU parameter")
    assert np.array_equal(moved.relief.heightmap.heights, load_scenario(path).relief.heightmap.heights)
    assert heightmap_inline(load_toml(write(tmp_path, GOOD)), load_scenario(write(tmp_path, GOOD))) is None
