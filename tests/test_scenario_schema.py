"""The scenario schema beyond the paper (docs/formats.md section 1): obstacles, sensors and their
keyframe paths, the robot's radius, the planner's method and length budget, the schedule and
replanning, regions clipped to E, the description and file-size caps; and the Sensor record's
pose interpolation (docs/method.md section 10).

Bad input goes through `dubious-sim validate`, as in test_bad_input.py: each case pins the one
line on stderr, exit status 2, nothing on stdout and nothing written (docs/formats.md section 5).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from test_bad_input import assert_fails

from dubious_sim.errors import ScenarioError
from dubious_sim.observers.visibility import sees_everything
from dubious_sim.world.scenario import (
    MAX_DESCRIPTION_LENGTH,
    MAX_KEYFRAMES,
    MAX_OBSTACLES,
    Keyframe,
    Polygon,
    Scenario,
    Sensor,
)
from dubious_sim.world.scenario_file import MAX_FILE_BYTES, loads

BOUNDS = "[-8.0, -6.0, 8.0, 6.0]"
TOP = 'description = "A valid scenario; each bad-input test breaks it in one place."\n'
GREEN_BOX = "box = [-3.0, -5.0, 1.0, 5.0]"
RED_REGION = "region = [[-1.0, -4.0], [3.0, -4.0], [3.0, 4.0], [-1.0, 4.0]]"
LAST_LINE = "max_jerk = [10.0, 10.0]\n"
STRATEGY = 'strategy = "decoy"\n'
SEED = "seed = 0\n"
WALL = '[[obstacles]]\nname = "wall"\nbox = [-2.0, 1.0, 2.0, 1.5]\n'
NEITHER_OBSTACLE = ("expected exactly one of box = [xmin, ymin, xmax, ymax] or polygon = "
                    "[[x, y], ...]")
NEITHER_OBSERVER = ("expected exactly one of box = [xmin, ymin, xmax, ymax], region = [[x, y], "
                    "...] or sensor = {position, heading_deg, fov_deg, range}")
CONE = "heading_deg = -90.0, fov_deg = 120.0, range = 6.0"
IN_THE_OPEN = "a sensor must stand in the open"


def obstacles(*tables: str) -> tuple[str, str]:
    """An edit appending [[obstacles]] tables after the base scenario's last line."""
    return (LAST_LINE, LAST_LINE + "".join(f"\n{t}" for t in tables))


def obstacle(key: str, value: str, name: str = "wall", extra: str = "") -> str:
    return f'[[obstacles]]\nname = "{name}"\n{key} = {value}\n{extra}'


def sensor(fields: str) -> tuple[str, str]:
    """An edit turning observers[0] (green, +1) into a sensor observer."""
    return (GREEN_BOX, f"sensor = {{ {fields} }}")


def task(lines: str) -> tuple[str, str]:
    return (STRATEGY, STRATEGY + lines)


def planner(lines: str) -> tuple[str, str]:
    return (SEED, SEED + lines)


def free(where: str, point: str, name: str, gap: str) -> str:
    return (f"{where} = {point}: inside obstacles[0] ({name}) grown by robot.radius = 0.15 m; "
            f"expected a point in free space (it is {gap} m from the obstacle)")


# (edits to the base scenario, message after "s.toml: ")
CASES = [
    # obstacles
    pytest.param([obstacles(obstacle("box", "[2.0, 1.0, 2.0, 1.5]"))],
                 "obstacles[0].box = [2.0, 1.0, 2.0, 1.5]: expected xmin < xmax and ymin < ymax "
                 "(a box with area)", id="obstacle-flat-box"),
    pytest.param([obstacles(obstacle("polygon",
                                     "[[0.0, 0.0], [1.0, 1.0], [0.0, 1.0], [1.0, 0.0]]"))],
                 "obstacles[0].polygon = [[0.0, 0.0], [1.0, 1.0], [0.0, 1.0], [1.0, 0.0]]: "
                 "self-intersecting; expected a simple polygon", id="obstacle-bow-tie"),
    pytest.param([obstacles(obstacle("polygon", "[[0.0, 0.0], [1.0, 0.0]]"))],
                 "obstacles[0].polygon = [[0.0, 0.0], [1.0, 0.0]]: expected at least 3 distinct "
                 "vertices", id="obstacle-two-vertices"),
    pytest.param([obstacles(obstacle("box", "[-9.0, 1.0, 2.0, 1.5]"))],
                 f"obstacles[0].box = [-9.0, 1.0, 2.0, 1.5]: must lie inside environment.bounds "
                 f"{BOUNDS}", id="obstacle-box-outside"),
    pytest.param([obstacles(obstacle("polygon", "[[-9.0, 1.0], [2.0, 1.5], [0.0, 3.0]]"))],
                 "obstacles[0].polygon = [[-9.0, 1.0], [2.0, 1.5], [0.0, 3.0]]: must lie inside "
                 f"environment.bounds {BOUNDS}", id="obstacle-polygon-outside"),
    pytest.param([obstacles(WALL, WALL)],
                 "obstacles[1].name = 'wall': duplicate of obstacles[0].name",
                 id="obstacle-duplicate-name"),
    pytest.param([obstacles(obstacle("box", "[-2.0, 1.0, 2.0, 1.5]",
                                     extra="polygon = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]\n"))],
                 f"obstacles[0]: {NEITHER_OBSTACLE}", id="obstacle-box-and-polygon"),
    pytest.param([obstacles('[[obstacles]]\nname = "wall"\n')],
                 f"obstacles[0]: {NEITHER_OBSTACLE}", id="obstacle-neither"),
    pytest.param([obstacles('[[obstacles]]\nbox = [-2.0, 1.0, 2.0, 1.5]\n')],
                 "obstacles[0].name: missing; expected a string", id="obstacle-no-name"),
    pytest.param([obstacles(WALL + "blocks_view = 1\n")],
                 "obstacles[0].blocks_view = 1: expected true or false",
                 id="obstacle-blocks-view-number"),
    pytest.param([obstacles(WALL + "height = 1.0\n")],
                 "unknown key 'obstacles[0].height' (valid keys: name, box, polygon, blocks_view)",
                 id="obstacle-unknown-key"),
    pytest.param([(TOP, TOP + "obstacles = 5\n")],
                 "obstacles = 5: expected zero or more [[obstacles]] tables",
                 id="obstacles-number"),
    pytest.param([(TOP, TOP + "obstacles = [1]\n")], "obstacles[0] = 1: expected a table",
                 id="obstacle-number"),
    # start and goals in free space: E minus every obstacle grown by robot.radius
    pytest.param([obstacles(obstacle("box", "[-6.1, -0.1, -5.9, 0.1]", name="post"))],
                 free("environment.start", "[-6.0, 0.0]", "post", "0"), id="start-in-obstacle"),
    pytest.param([obstacles(obstacle("box", "[-5.9, -0.1, -5.8, 0.1]", name="post"))],
                 free("environment.start", "[-6.0, 0.0]", "post", "0.1"),
                 id="start-in-inflated-obstacle"),
    pytest.param([obstacles(obstacle("box", "[3.0, 3.0, 3.9, 5.0]", name="shelf"))],
                 free("goals[0].position", "[4.0, 4.0]", "shelf", "0.1"),
                 id="goal-in-inflated-obstacle"),
    pytest.param([obstacles(obstacle("polygon", "[[3.0, -5.0], [5.0, -5.0], [4.0, -3.0]]",
                                     name="cone"))],
                 free("goals[2].position", "[4.0, -4.0]", "cone", "0"),
                 id="true-goal-in-polygon-obstacle"),
    pytest.param([obstacles(obstacle("box", "[-5.7, -0.1, -5.6, 0.1]", name="post")),
                  (LAST_LINE, LAST_LINE + "radius = 0.5\n")],
                 "environment.start = [-6.0, 0.0]: inside obstacles[0] (post) grown by "
                 "robot.radius = 0.5 m; expected a point in free space (it is 0.3 m from the "
                 "obstacle)", id="start-in-obstacle-grown-by-a-larger-radius"),
    pytest.param([(LAST_LINE, LAST_LINE + "radius = 0\n")], "robot.radius = 0: must be > 0",
                 id="radius-0"),
    pytest.param([(LAST_LINE, LAST_LINE + 'radius = "0.2"\n')],
                 "robot.radius = '0.2': expected a number", id="radius-text"),
    # sensors
    pytest.param([sensor("position = [2.0, 3.0], heading_deg = 0.0, fov_deg = 0.0, range = 6.0")],
                 "observers[0].sensor.fov_deg = 0.0: must lie in (0, 360]", id="fov-0"),
    pytest.param([sensor("position = [2.0, 3.0], heading_deg = 0.0, fov_deg = -10, range = 6.0")],
                 "observers[0].sensor.fov_deg = -10: must lie in (0, 360]", id="fov-negative"),
    pytest.param([sensor("position = [2.0, 3.0], heading_deg = 0.0, fov_deg = 360.5, range = 6")],
                 "observers[0].sensor.fov_deg = 360.5: must lie in (0, 360]", id="fov-above-360"),
    pytest.param([sensor("position = [2.0, 3.0], heading_deg = 0.0, fov_deg = nan, range = 6")],
                 "observers[0].sensor.fov_deg = nan: expected a finite number", id="fov-nan"),
    pytest.param([sensor("position = [2.0, 3.0], heading_deg = 0.0, fov_deg = 90, range = 0")],
                 "observers[0].sensor.range = 0: must be > 0", id="range-0"),
    pytest.param([sensor("position = [2.0, 3.0], heading_deg = 0.0, fov_deg = 90, range = -1.5")],
                 "observers[0].sensor.range = -1.5: must be > 0", id="range-negative"),
    pytest.param([sensor("position = [2.0, 3.0], heading_deg = 0.0, range = 6.0")],
                 "observers[0].sensor.fov_deg: missing; expected a number in (0, 360]",
                 id="sensor-no-fov"),
    pytest.param([sensor("position = [2.0, 3.0], heading_deg = 0.0, fov_deg = 90")],
                 "observers[0].sensor.range: missing; expected a number > 0 [m]",
                 id="sensor-no-range"),
    pytest.param([sensor(CONE)],
                 "observers[0].sensor.position: missing; expected a list of 2 numbers",
                 id="sensor-no-position"),
    pytest.param([sensor("position = [2.0, 3.0], fov_deg = 120.0, range = 6.0")],
                 "observers[0].sensor.heading_deg: missing; expected a number [deg]",
                 id="sensor-no-heading"),
    pytest.param([sensor("position = [2.0, 3.0], heading_deg = inf, fov_deg = 90, range = 6")],
                 "observers[0].sensor.heading_deg = inf: expected a finite number",
                 id="sensor-heading-inf"),
    pytest.param([sensor(f"position = [9.0, 3.0], {CONE}")],
                 f"observers[0].sensor.position = [9.0, 3.0]: must lie inside environment.bounds "
                 f"{BOUNDS}", id="sensor-outside"),
    pytest.param([sensor(f"position = [0.0, 1.2], {CONE}"), obstacles(WALL)],
                 f"observers[0].sensor.position = [0.0, 1.2]: inside obstacles[0] (wall); "
                 f"{IN_THE_OPEN}", id="sensor-in-obstacle"),
    pytest.param([sensor(f"position = [2.0, 3.0], {CONE}, fov = 90")],
                 "unknown key 'observers[0].sensor.fov' (valid keys: position, heading_deg, "
                 "fov_deg, range, path, react)", id="sensor-unknown-key"),
    pytest.param([(GREEN_BOX, "sensor = 5")], "observers[0].sensor = 5: expected a table",
                 id="sensor-number"),
    pytest.param([(GREEN_BOX, GREEN_BOX + f"\nsensor = {{ position = [2.0, 3.0], {CONE} }}")],
                 f"observers[0]: {NEITHER_OBSERVER}", id="box-and-sensor"),
    pytest.param([(RED_REGION, RED_REGION + f"\nsensor = {{ position = [2.0, 3.0], {CONE} }}")],
                 f"observers[1]: {NEITHER_OBSERVER}", id="region-and-sensor"),
    pytest.param([(GREEN_BOX, GREEN_BOX + "\nregion = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]\n"
                   f"sensor = {{ position = [2.0, 3.0], {CONE} }}")],
                 f"observers[0]: {NEITHER_OBSERVER}", id="box-region-and-sensor"),
    # keyframe paths of moving sensors
    pytest.param([sensor("path = [[0.5, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 90.0]], fov_deg = 90, "
                         "range = 2")],
                 "observers[0].sensor.path[0][0] = 0.5: the first keyframe must be at t = 0",
                 id="keyframes-not-from-0"),
    pytest.param([sensor("path = [[0, 0, 0, 0], [2, 1, 1, 90], [2, 2, 2, 0]], fov_deg = 90, "
                         "range = 2")],
                 "observers[0].sensor.path[2][0] = 2: must be later than the previous "
                 "keyframe's t = 2 (strictly increasing)", id="keyframes-repeated-t"),
    pytest.param([sensor("path = [[0, 0, 0, 0], [2, 1, 1, 90], [1.5, 2, 2, 0]], fov_deg = 90, "
                         "range = 2")],
                 "observers[0].sensor.path[2][0] = 1.5: must be later than the previous "
                 "keyframe's t = 2 (strictly increasing)", id="keyframes-decreasing-t"),
    pytest.param([sensor("path = [[0, 0, 0, 0], [1, 1, nan, 90]], fov_deg = 90, range = 2")],
                 "observers[0].sensor.path[1][2] = nan: expected a finite number",
                 id="keyframe-nan-position"),
    pytest.param([sensor("path = [[0, 0, 0, 0], [inf, 1, 1, 90]], fov_deg = 90, range = 2")],
                 "observers[0].sensor.path[1][0] = inf: expected a finite number",
                 id="keyframe-inf-time"),
    pytest.param([sensor("path = [[0, 0, 0, 0], [1, 1, 1, -inf]], fov_deg = 90, range = 2")],
                 "observers[0].sensor.path[1][3] = -inf: expected a finite number",
                 id="keyframe-inf-heading"),
    pytest.param([sensor("path = [[0, 0, 0, 0], [1, 1, 90]], fov_deg = 90, range = 2")],
                 "observers[0].sensor.path[1] = [1, 1, 90]: expected [t, x, y, heading_deg]",
                 id="keyframe-three-numbers"),
    pytest.param([sensor("path = [[0, 0, 0, 0], 5], fov_deg = 90, range = 2")],
                 "observers[0].sensor.path[1] = 5: expected [t, x, y, heading_deg]",
                 id="keyframe-number"),
    pytest.param([sensor("path = [[0, 0, 0, 0], [1, 1, '1', 0]], fov_deg = 90, range = 2")],
                 "observers[0].sensor.path[1][2] = '1': expected a number", id="keyframe-text"),
    pytest.param([sensor("path = [], fov_deg = 90, range = 2")],
                 "observers[0].sensor.path = []: expected a list of [t, x, y, heading_deg] "
                 "keyframes", id="keyframes-empty"),
    pytest.param([sensor("path = [0, 0, 0, 0], fov_deg = 90, range = 2")],
                 "observers[0].sensor.path[0] = 0: expected [t, x, y, heading_deg]",
                 id="keyframes-flat-list"),
    pytest.param([sensor("path = [[0, 0, 0, 0]], position = [0.0, 0.0], fov_deg = 90, "
                         "range = 2")],
                 "observers[0].sensor.position: not allowed with observers[0].sensor.path (its "
                 "first keyframe is the start pose)", id="path-and-position"),
    pytest.param([sensor("path = [[0, 0, 0, 0]], heading_deg = 0.0, fov_deg = 90, range = 2")],
                 "observers[0].sensor.heading_deg: not allowed with observers[0].sensor.path "
                 "(its first keyframe is the start pose)", id="path-and-heading"),
    pytest.param([sensor("path = [[0, 0, 0, 0], [1, 0, 9, 90]], fov_deg = 90, range = 2")],
                 "observers[0].sensor.path[1] = [1, 0, 9, 90]: must lie inside "
                 f"environment.bounds {BOUNDS}", id="keyframe-outside"),
    pytest.param([sensor("path = [[0, 0, 0, 0], [1, 0, 1.2, 90]], fov_deg = 90, range = 2"),
                  obstacles(WALL)],
                 f"observers[0].sensor.path[1] = [1, 0, 1.2, 90]: inside obstacles[0] (wall); "
                 f"{IN_THE_OPEN}", id="keyframe-in-obstacle"),
    pytest.param([sensor("path = [[0, 0, 0, 0], [1, 0, 3, 90]], fov_deg = 90, range = 2"),
                  obstacles(WALL)],
                 "observers[0].sensor.path[1] = [1, 0, 3, 90]: the way from "
                 f"observers[0].sensor.path[0] crosses obstacles[0] (wall); {IN_THE_OPEN}",
                 id="keyframes-through-obstacle"),
    # the schedule and replanning
    pytest.param([task("duration = 0\n")], "task.duration = 0: must be > 0", id="duration-0"),
    pytest.param([task("duration = -3.5\n")], "task.duration = -3.5: must be > 0",
                 id="duration-negative"),
    pytest.param([task("duration = nan\n")], "task.duration = nan: expected a finite number",
                 id="duration-nan"),
    pytest.param([task('duration = "10 s"\n')], "task.duration = '10 s': expected a number",
                 id="duration-text"),
    pytest.param([task("replan_period = 0.0\n")], "task.replan_period = 0.0: must be > 0",
                 id="replan-0"),
    pytest.param([task("replan_period = -1\n")], "task.replan_period = -1: must be > 0",
                 id="replan-negative"),
    pytest.param([task('observer_knowledge = "past"\n')],
                 "task.observer_knowledge = 'past': expected one of full, current, forecast",
                 id="knowledge-unknown"),
    pytest.param([sensor(CONE + ", position = [0.0, -3.0], react = { turn_rate_deg_s = 30, "
                         "after_s = 0 }")],
                 "observers[0].sensor.react: needs observers[0].sensor.path (two keyframes or "
                 "more): a reactive sensor goes back to its path when it loses the robot",
                 id="react-without-path"),
    pytest.param([sensor("path = [[0, 0.0, -3.0, 90], [4, 1.0, -3.0, 90]], fov_deg = 90, "
                         "range = 4, react = { turn_rate_deg_s = 0, after_s = 0 }")],
                 "observers[0].sensor.react.turn_rate_deg_s = 0: must lie in (0, 3600] [deg/s]",
                 id="react-turn-rate"),
    pytest.param([sensor("path = [[0, 0.0, -3.0, 90], [4, 1.0, -3.0, 90]], fov_deg = 90, "
                         "range = 4, react = { turn_rate_deg_s = 30 }")],
                 "observers[0].sensor.react.after_s: missing; expected a number",
                 id="react-after-missing"),
    pytest.param([task("observer_knowledge = true\n")],
                 "task.observer_knowledge = true: expected a string", id="knowledge-bool"),
    # the planner's method and length budget
    pytest.param([planner('method = "cem"\n')],
                 "planner.method = 'cem': expected one of dubious, direct, pi_d1, pi_d2, "
                 "pi_d3, pi_d4", id="method-unknown"),
    pytest.param([planner("method = 1\n")], "planner.method = 1: expected a string",
                 id="method-number"),
    pytest.param([planner("max_length_ratio = 1.0\n")],
                 "planner.max_length_ratio = 1.0: must be > 1", id="length-ratio-1"),
    pytest.param([planner("max_length_ratio = 1\n")],
                 "planner.max_length_ratio = 1: must be > 1", id="length-ratio-integer-1"),
    pytest.param([planner("max_length_ratio = 0.5\n")],
                 "planner.max_length_ratio = 0.5: must be > 1", id="length-ratio-below-1"),
    pytest.param([planner("max_length_ratio = nan\n")],
                 "planner.max_length_ratio = nan: expected a finite number",
                 id="length-ratio-nan"),
    pytest.param([planner("max_length_ratio = inf\n")],
                 "planner.max_length_ratio = inf: expected a finite number",
                 id="length-ratio-inf"),
    pytest.param([planner('max_length_ratio = "1.6"\n')],
                 "planner.max_length_ratio = '1.6': expected a number", id="length-ratio-text"),
    # regions are clipped to E; one that covers nothing of E is an error
    pytest.param([(GREEN_BOX, "box = [-12.0, -5.0, -9.0, 5.0]")],
                 f"observers[0].box = [-12.0, -5.0, -9.0, 5.0]: covers no part of "
                 f"environment.bounds {BOUNDS}; an observer must see some of the map",
                 id="box-entirely-outside"),
    pytest.param([(GREEN_BOX, "box = [-12.0, -5.0, -8.0, 5.0]")],
                 f"observers[0].box = [-12.0, -5.0, -8.0, 5.0]: covers no part of "
                 f"environment.bounds {BOUNDS}; an observer must see some of the map",
                 id="box-touching-e-along-an-edge"),
    pytest.param([(RED_REGION, "region = [[9.0, 0.0], [12.0, 0.0], [10.0, 3.0]]")],
                 f"observers[1].region = [[9.0, 0.0], [12.0, 0.0], [10.0, 3.0]]: covers no part "
                 f"of environment.bounds {BOUNDS}; an observer must see some of the map",
                 id="region-entirely-outside"),
    # the description cap
    pytest.param([(TOP, 'description = "' + "d" * (MAX_DESCRIPTION_LENGTH + 1) + '"\n')],
                 f"description: {MAX_DESCRIPTION_LENGTH + 1} characters; at most "
                 f"{MAX_DESCRIPTION_LENGTH} (hard cap)", id="description-too-long"),
]


@pytest.mark.parametrize("edits, message", CASES)
def test_a_bad_new_field_fails_validate(run_cli, scenario_file, edits, message) -> None:
    assert_fails(run_cli("validate", scenario_file(*edits)), f"s.toml: {message}")


# --- the caps that need a generated file ------------------------------------------------------


def boxes(count: int) -> str:
    """`count` small box obstacles in a row along y = -5.5, clear of start and goals."""
    return "".join(obstacle("box", f"[{-7.9 + 0.2 * k:.1f}, -5.8, {-7.85 + 0.2 * k:.2f}, -5.6]",
                            name=f"o{k}") + "\n" for k in range(count))


def test_too_many_obstacles(run_cli, scenario_file) -> None:
    assert run_cli("validate", scenario_file(obstacles(boxes(MAX_OBSTACLES))))[0] == 0
    assert_fails(run_cli("validate", scenario_file(obstacles(boxes(MAX_OBSTACLES + 1)))),
                 f"s.toml: obstacles: {MAX_OBSTACLES + 1} given; at most {MAX_OBSTACLES} "
                 "(hard cap)")


def keyframes(count: int) -> str:
    return "[" + ", ".join(f"[{k}, 2.0, {-3.0 + 6.0 * k / count:.6f}, 0]"
                           for k in range(count)) + "]"


def test_too_many_keyframes(run_cli, scenario_file) -> None:
    fields = "fov_deg = 90, range = 2"
    assert run_cli("validate", scenario_file(sensor(f"path = {keyframes(MAX_KEYFRAMES)}, "
                                                    f"{fields}")))[0] == 0
    assert_fails(run_cli("validate", scenario_file(sensor(f"path = "
                                                          f"{keyframes(MAX_KEYFRAMES + 1)}, "
                                                          f"{fields}"))),
                 f"s.toml: observers[0].sensor.path: {MAX_KEYFRAMES + 1} keyframes given; at "
                 f"most {MAX_KEYFRAMES} (hard cap)")


def test_the_description_cap(edited) -> None:
    text = edited((TOP, 'description = "' + "d" * MAX_DESCRIPTION_LENGTH + '"\n'))
    assert len(loads(text).description) == MAX_DESCRIPTION_LENGTH


def test_the_file_size_cap(run_cli, workdir, base_toml) -> None:
    """Checked on the bytes before parsing: a file one byte over is refused whatever it holds."""
    padding = MAX_FILE_BYTES - len(base_toml.encode("utf-8")) - 2
    (workdir / "s.toml").write_text(base_toml + "#" + "p" * padding + "\n", encoding="utf-8")
    assert (workdir / "s.toml").stat().st_size == MAX_FILE_BYTES
    assert run_cli("validate", "s.toml") == (0, "s.toml: ok (3 goals, 2 observers, strategy "
                                             "decoy)\n", "")
    with open(workdir / "s.toml", "a", encoding="utf-8") as handle:
        handle.write("#")
    assert_fails(run_cli("validate", "s.toml"),
                 f"s.toml: {MAX_FILE_BYTES + 1} bytes; a scenario file may hold at most "
                 f"{MAX_FILE_BYTES} bytes (hard cap)")


# --- what the new fields parse into -----------------------------------------------------------


def sensor_of(s: Scenario, index: int = 0) -> Sensor:
    found = s.observers[index].sensor
    assert found is not None, f"observers[{index}] is not a sensor"
    return found


def region_of(s: Scenario, index: int) -> Polygon:
    found = s.observers[index].region
    assert found is not None, f"observers[{index}] is not a region observer"
    return found


def test_obstacles_parse_in_file_order(edited) -> None:
    s = loads(edited(obstacles(
        WALL,
        obstacle("polygon", "[[5.0, -2.0], [6.0, -2.0], [5.5, -1.0], [5.0, -2.0]]",
                 name="rock", extra="blocks_view = false\n"))))
    wall, rock = s.obstacles
    assert (wall.name, wall.blocks_view) == ("wall", True)  # view-blocking by default
    assert wall.polygon == ((-2.0, 1.0), (2.0, 1.0), (2.0, 1.5), (-2.0, 1.5))
    assert (rock.name, rock.blocks_view) == ("rock", False)
    assert rock.polygon == ((5.0, -2.0), (6.0, -2.0), (5.5, -1.0))  # closing vertex dropped
    assert rock.array.shape == (3, 2)
    assert loads(edited()).obstacles == ()


def test_an_obstacle_may_touch_the_bounds(edited) -> None:
    s = loads(edited(obstacles(obstacle("box", "[-8.0, 5.0, 8.0, 6.0]"))))
    assert s.obstacles[0].polygon == ((-8.0, 5.0), (8.0, 5.0), (8.0, 6.0), (-8.0, 6.0))


def test_free_space_is_closed_and_uses_the_robot_radius(edited) -> None:
    """A start exactly robot.radius from an obstacle is in free space; the radius defaults to
    0.15 m and a larger one grows every obstacle by it."""
    post = obstacles(obstacle("box", "[-5.85, -0.1, -5.75, 0.1]", name="post"))
    s = loads(edited(post))
    assert s.robot.radius == 0.15
    assert math.isclose(shapely.Polygon(s.obstacles[0].polygon).distance(shapely.Point(s.start)),
                        s.robot.radius)
    assert loads(edited(post, (LAST_LINE, LAST_LINE + "radius = 0.1\n"))).robot.radius == 0.1
    with pytest.raises(ScenarioError, match=r"grown by robot\.radius = 0\.2 m"):
        loads(edited(post, (LAST_LINE, LAST_LINE + "radius = 0.2\n")))


def test_a_static_sensor_parses(edited) -> None:
    s = loads(edited(sensor(f"position = [2, 3], {CONE}")))
    guard = s.observers[0]
    assert guard.region is None and not guard.moving and not s.moving_observers
    assert sensor_of(s) == Sensor(position=(2.0, 3.0), heading_deg=-90.0, fov_deg=120.0,
                                  range=6.0)
    assert isinstance(sensor_of(s).position[0], float)
    with pytest.raises(ValueError, match="is a sensor"):
        guard.region_array  # noqa: B018 - the property raises
    assert not sees_everything(guard, s.bounds)  # a sensor never counts as seeing all of E


def test_a_sensor_may_stand_on_an_obstacle_edge_and_see_all_around(edited) -> None:
    s = loads(edited(sensor("position = [0.0, 1.0], heading_deg = 90.0, fov_deg = 360, "
                            "range = 3"), obstacles(WALL)))
    assert sensor_of(s).fov_deg == 360.0


def test_a_moving_sensor_parses(edited) -> None:
    s = loads(edited(sensor("path = [[0, -2.0, 3.0, 0], [5.0, 2.0, 3.0, 180.0]], "
                            "fov_deg = 90, range = 4"), obstacles(WALL)))
    guard = s.observers[0]
    assert guard.moving and s.moving_observers
    assert sensor_of(s).path == (Keyframe(0.0, (-2.0, 3.0), 0.0),
                                 Keyframe(5.0, (2.0, 3.0), 180.0))
    # the first keyframe is the start pose
    assert (sensor_of(s).position, sensor_of(s).heading_deg) == ((-2.0, 3.0), 0.0)


def test_a_moving_sensor_may_move_along_an_obstacle_edge(edited) -> None:
    s = loads(edited(sensor("path = [[0, -2.0, 1.5, 90], [4, 2.0, 1.5, 90]], fov_deg = 90, "
                            "range = 4"), obstacles(WALL)))
    assert len(sensor_of(s).path) == 2


def test_the_task_fields_default_to_an_open_loop_with_full_knowledge(edited) -> None:
    s = loads(edited())
    assert (s.duration, s.observer_knowledge, s.replan_period) == (None, "full", None)
    s = loads(edited(task('duration = 39\nobserver_knowledge = "current"\nreplan_period = 2\n')))
    assert (s.duration, s.observer_knowledge, s.replan_period) == (39.0, "current", 2.0)
    s = loads(edited(task('observer_knowledge = "forecast"\n')))
    assert s.observer_knowledge == "forecast"


def test_a_replan_period_of_exactly_one_waypoint_step_is_accepted(edited) -> None:
    s = loads(edited(task("duration = 39.0\nreplan_period = 1.0\n")))  # 39 s / 39 steps
    assert s.replan_period == 1.0
    # without a duration, the step is known only once the initial path is timed
    assert loads(edited(task("replan_period = 0.001\n"))).replan_period == 0.001


def test_the_planner_method_and_length_budget(edited) -> None:
    s = loads(edited())
    assert (s.planner.method, s.planner.max_length_ratio) == ("dubious", 1.6)
    s = loads(edited(planner('method = "direct"\nmax_length_ratio = 2\n')))
    assert (s.planner.method, s.planner.max_length_ratio) == ("direct", 2.0)
    assert isinstance(s.planner.max_length_ratio, float)
    assert loads(edited(planner("max_length_ratio = 1.0001\n"))).planner.max_length_ratio == 1.0001


def area_of(polygon: tuple[tuple[float, float], ...]) -> float:
    return float(shapely.Polygon(polygon).area)


def test_a_box_partly_outside_e_is_clipped_to_e(edited) -> None:
    s = loads(edited((GREEN_BOX, "box = [-10.0, -5.0, 1.0, 5.0]")))
    clipped = region_of(s, 0)
    assert set(clipped) == {(-8.0, -5.0), (1.0, -5.0), (1.0, 5.0), (-8.0, 5.0)}
    assert len(clipped) == 4 and area_of(clipped) == 90.0


def test_a_polygon_partly_outside_e_is_clipped_to_e(edited) -> None:
    raw = [(-10.0, -4.0), (3.0, -4.0), (3.0, 4.0)]
    s = loads(edited((RED_REGION, "region = [[-10.0, -4.0], [3.0, -4.0], [3.0, 4.0]]")))
    clipped = shapely.Polygon(region_of(s, 1))
    expected = shapely.Polygon(raw).intersection(shapely.box(-8.0, -6.0, 8.0, 6.0))
    assert clipped.is_valid and clipped.covered_by(shapely.box(-8.0, -6.0, 8.0, 6.0))
    assert clipped.symmetric_difference(expected).area < 1e-12


def test_a_region_covering_e_becomes_e(edited) -> None:
    s = loads(edited((GREEN_BOX, "box = [-9.0, -7.0, 9.0, 7.0]")))
    assert set(region_of(s, 0)) == {(-8.0, -6.0), (8.0, -6.0), (8.0, 6.0), (-8.0, 6.0)}
    assert sees_everything(s.observers[0], s.bounds)


def test_a_region_inside_e_is_kept_exactly_as_given(edited) -> None:
    s = loads(edited((RED_REGION, "region = [[-1.0, -4.0], [3.0, -4.0], [8.0, 6.0]]")))
    assert region_of(s, 1) == ((-1.0, -4.0), (3.0, -4.0), (8.0, 6.0))


def test_a_region_that_e_cuts_into_parts_is_kept_as_given(edited) -> None:
    """A U whose base lies below E: E cuts it into two arms. One polygon cannot hold both, and
    the region as given sees exactly the same points of E."""
    u = "[[-4.0, -9.0], [4.0, -9.0], [4.0, 2.0], [2.0, 2.0], [2.0, -7.0], [-2.0, -7.0], " \
        "[-2.0, 2.0], [-4.0, 2.0]]"
    s = loads(edited((RED_REGION, f"region = {u}")))
    assert region_of(s, 1) == ((-4.0, -9.0), (4.0, -9.0), (4.0, 2.0), (2.0, 2.0),
                                     (2.0, -7.0), (-2.0, -7.0), (-2.0, 2.0), (-4.0, 2.0))


def test_validate_accepts_a_world_with_every_new_field(run_cli, scenario_file) -> None:
    name = scenario_file(
        sensor("path = [[0, -2.0, 3.0, -90], [10, 2.0, 3.0, -90]], fov_deg = 120, range = 6"),
        obstacles(WALL + "blocks_view = true\n"),
        (LAST_LINE, LAST_LINE + "radius = 0.2\n"),
        task('duration = 20.0\nobserver_knowledge = "current"\nreplan_period = 1.0\n'),
        planner('method = "direct"\nmax_length_ratio = 1.8\n'))
    status, out, err = run_cli("validate", name)
    assert (status, out, err) == (0, "s.toml: ok (3 goals, 2 observers, strategy decoy)\n", "")


# --- the Sensor record: poses over time -------------------------------------------------------


def moving(*frames: tuple[float, float, float, float]) -> Sensor:
    path = tuple(Keyframe(t, (x, y), h) for t, x, y, h in frames)
    return Sensor(position=path[0].position, heading_deg=path[0].heading_deg, fov_deg=90.0,
                  range=3.0, path=path)


def degrees_mod_360(radians: np.ndarray) -> np.ndarray:
    return np.mod(np.degrees(radians), 360.0)


def test_a_static_sensor_holds_its_pose() -> None:
    s = Sensor(position=(1.0, -2.0), heading_deg=30.0, fov_deg=90.0, range=3.0)
    xy, heading = s.poses(np.array([0.0, 2.5, 1e6]))
    assert xy.shape == (3, 2) and heading.shape == (3,)
    np.testing.assert_array_equal(xy, [[1.0, -2.0]] * 3)
    np.testing.assert_allclose(heading, [math.radians(30.0)] * 3)


def test_a_single_keyframe_is_a_fixed_pose() -> None:
    s = moving((0.0, 1.0, -2.0, 30.0))
    assert not s.moving
    xy, heading = s.poses(np.array([0.0, 7.0]))
    np.testing.assert_array_equal(xy, [[1.0, -2.0]] * 2)
    np.testing.assert_allclose(heading, [math.radians(30.0)] * 2)


def test_a_moving_sensor_interpolates_its_position_linearly_in_time() -> None:
    s = moving((0.0, 0.0, 0.0, 0.0), (2.0, 4.0, 2.0, 0.0), (6.0, 4.0, -6.0, 0.0))
    xy, _ = s.poses(np.array([0.0, 0.5, 2.0, 3.0, 6.0]))
    np.testing.assert_allclose(xy, [[0.0, 0.0], [1.0, 0.5], [4.0, 2.0], [4.0, 0.0],
                                    [4.0, -6.0]])


@pytest.mark.parametrize("start, end, middle", [
    (350.0, 10.0, 0.0),       # across 0, not back through 180
    (10.0, 350.0, 0.0),
    (-170.0, 170.0, 180.0),   # across 180, not through 0
    (0.0, 270.0, 315.0),      # 270 is -90: the quarter turn clockwise
    (90.0, 90.0 + 720.0, 90.0),  # whole turns are no turn
], ids=["350-to-10", "10-to-350", "minus-170-to-170", "0-to-270", "whole-turns"])
def test_the_heading_turns_along_the_shorter_arc(start, end, middle) -> None:
    s = moving((0.0, 0.0, 0.0, start), (4.0, 0.0, 0.0, end))
    _, heading = s.poses(np.array([0.0, 1.0, 2.0, 4.0]))
    turn = (end - start + 180.0) % 360.0 - 180.0  # signed shorter arc, degrees
    np.testing.assert_allclose(degrees_mod_360(heading[2]), middle % 360.0, atol=1e-9)
    np.testing.assert_allclose(np.degrees(heading[1] - heading[0]), turn / 4, atol=1e-9)
    assert abs(np.degrees(heading[3] - heading[0])) <= 180.0


def test_the_heading_never_takes_the_long_way_over_several_keyframes() -> None:
    s = moving((0.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 170.0), (2.0, 0.0, 0.0, -170.0),
               (3.0, 0.0, 0.0, 100.0))
    _, heading = s.poses(np.linspace(0.0, 3.0, 301))
    # The fastest turn is 170 deg in 1 s: at most 1.7 deg between samples 0.01 s apart (the
    # long way round from 170 to -170 would be 340 deg/s).
    assert np.abs(np.degrees(np.diff(heading))).max() <= 1.7 + 1e-9
    np.testing.assert_allclose(degrees_mod_360(s.poses(np.array([1.5]))[1]), 180.0)


def test_the_pose_is_held_after_the_last_keyframe() -> None:
    s = moving((0.0, 0.0, 0.0, 0.0), (2.0, 1.0, 3.0, 45.0))
    xy, heading = s.poses(np.array([2.0, 2.5, 100.0]))
    np.testing.assert_array_equal(xy, [[1.0, 3.0]] * 3)
    np.testing.assert_allclose(degrees_mod_360(heading), [45.0] * 3)


def test_poses_of_a_parsed_moving_sensor(edited) -> None:
    s = loads(edited(sensor("path = [[0, -4.0, 3.0, 170], [8, 4.0, 3.0, -170]], fov_deg = 90, "
                            "range = 4")))
    xy, heading = sensor_of(s).poses(np.array([4.0, 9.0]))
    np.testing.assert_allclose(xy, [[0.0, 3.0], [4.0, 3.0]])
    np.testing.assert_allclose(degrees_mod_360(heading), [180.0, 190.0])
