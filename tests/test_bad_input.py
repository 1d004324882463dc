"""The catalogue of bad input (docs/formats.md section 5), through the command line: each case pins
the exact one-line
message on stderr, exit status 2, nothing on stdout and no file or folder left behind."""

from __future__ import annotations

import json
import math
import os
import re
import tomllib

import pytest

from dubious_sim.world.scenario import (
    MAX_GOALS,
    MAX_OBSERVERS,
    MAX_REGION_VERTICES,
    MAX_ROLLOUT_CELLS,
)
from dubious_sim.world.scenario_file import shipped_ids

ENV = "[environment]\nbounds = [-8.0, -6.0, 8.0, 6.0]\nstart = [-6.0, 0.0]\n\n"
G1 = '[[goals]]\nname = "G1"\nposition = [4.0, 4.0]\n\n'
G2 = '[[goals]]\nname = "G2"\nposition = [4.0, 0.0]\n\n'
G3 = '[[goals]]\nname = "G3"\nposition = [4.0, -4.0]\n\n'
TASK = '[task]\ntrue_goal = "G3"\ndecoy_goal = "G1"\nstrategy = "decoy"\n\n'
GREEN = '[[observers]]\nname = "green"\nmotive = 1.0\nbox = [-3.0, -5.0, 1.0, 5.0]\n\n'
RED_REGION = "region = [[-1.0, -4.0], [3.0, -4.0], [3.0, 4.0], [-1.0, 4.0]]"
RED = f'[[observers]]\nname = "red"\nmotive = -1.0\n{RED_REGION}\n\n'
PLANNER_HEADER = "[planner]\n"
TOP = 'description = "A valid scenario; each bad-input test breaks it in one place."\n'
VALID_TOP = ("name, description, environment, goals, task, observers, obstacles, planner, "
             "robot, teams")
VALID_PLANNER = ("waypoints, iterations, rollouts, temperature, noise_divisor, weighting, "
                 "normalize, seed, tolerance, method, max_length_ratio, require_outcomes, "
                 "observer_models, robust, path_length_weight")
BOUNDS = "[-8.0, -6.0, 8.0, 6.0]"
ID_RULE = ("expected an id of letters, digits, '.', '_' and '-' (it names the output folder "
           "runs/<name>)")
NEITHER = ("expected exactly one of box = [xmin, ymin, xmax, ymax], region = [[x, y], ...] or "
           "sensor = {position, heading_deg, fov_deg, range}")


def assert_fails(result: tuple[int, str, str], message: str) -> None:
    """Exit 2, nothing on stdout, exactly `message` as the one line on stderr."""
    status, out, err = result
    assert "Traceback" not in err
    assert "\n" not in message
    assert err == message + "\n"
    assert (status, out) == (2, "")


def region(points: str) -> tuple[str, str]:
    return (RED_REGION, f"region = {points}")


# (edits to the base scenario, message after "s.toml: ")
SCENARIO_CASES = [
    # unknown keys, at every level: named with the valid keys
    pytest.param([(TOP, TOP + 'nmae = "x"\n')], f"unknown key 'nmae' (valid keys: {VALID_TOP})",
                 id="unknown-top"),
    pytest.param([("start = [-6.0, 0.0]\n", "start = [-6.0, 0.0]\nstrat = 1\n")],
                 "unknown key 'environment.strat' (valid keys: bounds, start, start_heading_deg)",
                 id="unknown-environment"),
    pytest.param([("position = [4.0, 0.0]\n", "position = [4.0, 0.0]\npriro = 2.0\n")],
                 "unknown key 'goals[1].priro' (valid keys: name, position, prior, "
                 "heading_deg)",
                 id="unknown-goal"),
    pytest.param([('strategy = "decoy"\n', 'strategy = "decoy"\ntrue_gaol = "G3"\n')],
                 "unknown key 'task.true_gaol' (valid keys: true_goal, decoy_goal, strategy, "
                 "duration, observer_knowledge, replan_period, friend_confidence, "
                 "goal_prior)",
                 id="unknown-task"),
    pytest.param([('name = "red"\n', 'name = "red"\nmotiv = 1\n')],
                 "unknown key 'observers[1].motiv' (valid keys: name, motive, box, region, sensor, "
                 "model, model_params, edge_m)",
                 id="unknown-observer"),
    pytest.param([("seed = 0\n", "seed = 0\niteration = 5\n")],
                 f"unknown key 'planner.iteration' (valid keys: {VALID_PLANNER})",
                 id="unknown-planner"),
    pytest.param([("max_jerk = [10.0, 10.0]\n", "max_jerk = [10.0, 10.0]\nmax_speed = 1\n")],
                 "unknown key 'robot.max_speed' (valid keys: max_velocity, max_acceleration, "
                 "max_jerk, radius, model, max_forward_speed, max_forward_acceleration, "
                 "max_turn_rate_deg)", id="unknown-robot"),
    pytest.param([(TOP, TOP + '"a\\nb" = 1\n')],
                 f"unknown key 'a\\nb' (valid keys: {VALID_TOP})", id="unknown-key-newline"),
    pytest.param([(TOP, TOP + '"' + "k" * 100 + '" = 1\n')],
                 f"unknown key '{'k' * 57}...' (valid keys: {VALID_TOP})", id="unknown-key-long"),
    pytest.param([(TOP, TOP + "[extra]\nx = 1\n\n")],
                 f"unknown key 'extra' (valid keys: {VALID_TOP})", id="unknown-table"),
    # missing required fields
    pytest.param([('name = "base"\n', "")], "name: missing; expected a string", id="no-name"),
    pytest.param([(ENV, "")],
                 "environment: missing; expected an [environment] table with bounds and start",
                 id="no-environment"),
    pytest.param([("bounds = [-8.0, -6.0, 8.0, 6.0]\n", "")],
                 "environment.bounds: missing; expected a list of 4 numbers", id="no-bounds"),
    pytest.param([("start = [-6.0, 0.0]\n", "")],
                 "environment.start: missing; expected a list of 2 numbers", id="no-start"),
    pytest.param([(G1 + G2 + G3, "")], "goals: missing; expected one or more [[goals]] tables",
                 id="no-goals"),
    pytest.param([('name = "G1"\n', "")], "goals[0].name: missing; expected a string",
                 id="no-goal-name"),
    pytest.param([("position = [4.0, -4.0]\n", "")],
                 "goals[2].position: missing; expected a list of 2 numbers",
                 id="no-goal-position"),
    pytest.param([(TASK, "")], "task: missing; expected a [task] table with true_goal",
                 id="no-task"),
    pytest.param([('true_goal = "G3"\n', "")],
                 "task.true_goal: missing; expected a goal name (goals: G1, G2, G3)",
                 id="no-true-goal"),
    pytest.param([(GREEN + RED, "")],
                 "observers: missing; expected one or more [[observers]] tables",
                 id="no-observers"),
    pytest.param([('name = "green"\n', "")], "observers[0].name: missing; expected a string",
                 id="no-observer-name"),
    pytest.param([("motive = -1.0\n", "")],
                 "observers[1].motive: missing; expected a number in [-1, 1]", id="no-motive"),
    pytest.param([("box = [-3.0, -5.0, 1.0, 5.0]\n", "")], f"observers[0]: {NEITHER}",
                 id="neither-box-nor-region"),
    pytest.param([(RED_REGION, RED_REGION + "\nbox = [-1.0, -4.0, 3.0, 4.0]")],
                 f"observers[1]: {NEITHER}", id="both-box-and-region"),
    # wrongly typed fields
    pytest.param([("motive = 1.0", 'motive = "1.0"')],
                 "observers[0].motive = '1.0': expected a number", id="string-for-number"),
    pytest.param([("temperature = 0.1", "temperature = true")],
                 "planner.temperature = true: expected a number", id="bool-for-number"),
    pytest.param([("start = [-6.0, 0.0]", "start = [false, 0.0]")],
                 "environment.start[0] = false: expected a number", id="bool-in-point"),
    pytest.param([("waypoints = 40", "waypoints = 40.0")],
                 "planner.waypoints = 40.0: expected an integer", id="float-for-integer"),
    pytest.param([("rollouts = 100", "rollouts = 1.5")],
                 "planner.rollouts = 1.5: expected an integer", id="fraction-for-integer"),
    pytest.param([("seed = 0", 'seed = "0"')], "planner.seed = '0': expected an integer",
                 id="string-for-integer"),
    pytest.param([("bounds = [-8.0, -6.0, 8.0, 6.0]", "bounds = {xmin = -8.0}")],
                 "environment.bounds = {...}: expected a list of 4 numbers",
                 id="table-for-list"),
    pytest.param([("start = [-6.0, 0.0]", "start = [-6.0]")],
                 "environment.start = [-6.0]: expected a list of 2 numbers", id="short-list"),
    pytest.param([("position = [4.0, 0.0]", 'position = [4.0, "0"]')],
                 "goals[1].position[1] = '0': expected a number", id="string-in-list"),
    pytest.param([("start = [-6.0, 0.0]", "start = [1979-05-27, 0.0]")],
                 "environment.start[0] = 1979-05-27: expected a number", id="date-for-number"),
    pytest.param([('strategy = "decoy"', 'strategy = ["decoy"]')],
                 "task.strategy = ['decoy']: expected a string", id="list-for-string"),
    pytest.param([('name = "base"', "name = 5")], "name = 5: expected a string",
                 id="number-for-name"),
    *(pytest.param([('name = "base"', f'name = "{bad}"')], f"name = '{bad}': {ID_RULE}",
                   id=f"scenario-name-{bad}") for bad in ("/tmp/x", "a/b", "..", "my scenario")),
    pytest.param([(TOP, "description = 5\n")],
                 "description = 5: expected a string", id="number-for-description"),
    pytest.param([(ENV, ""), (TOP, TOP + "environment = 5\n")],
                 "environment = 5: expected a table", id="number-for-table"),
    pytest.param([(G1 + G2 + G3, '[goals]\nname = "G1"\n\n')],
                 "goals = {...}: expected one or more [[goals]] tables", id="table-for-goals"),
    pytest.param([(G1 + G2 + G3, ""), (TOP, TOP + "goals = [1, 2]\n")],
                 "goals[0] = 1: expected a table", id="number-for-goal"),
    pytest.param([(GREEN + RED, ""), (TOP, TOP + 'observers = "all"\n')],
                 "observers = 'all': expected one or more [[observers]] tables",
                 id="string-for-observers"),
    pytest.param([(PLANNER_HEADER, "[planner.sub]\n")],
                 f"unknown key 'planner.sub' (valid keys: {VALID_PLANNER})", id="nested-table"),
    pytest.param([("max_velocity = [1.0, 1.0]", "max_velocity = 1.0")],
                 "robot.max_velocity = 1.0: expected a list of 2 numbers",
                 id="number-for-limits"),
    # NaN and infinity (TOML allows nan and inf)
    pytest.param([("motive = 1.0", "motive = nan")],
                 "observers[0].motive = nan: expected a finite number", id="nan-motive"),
    pytest.param([("bounds = [-8.0", "bounds = [-inf")],
                 "environment.bounds[0] = -inf: expected a finite number", id="inf-bounds"),
    pytest.param([("temperature = 0.1", "temperature = +inf")],
                 "planner.temperature = inf: expected a finite number", id="inf-temperature"),
    pytest.param([region("[[nan, -4.0], [3.0, -4.0], [3.0, 4.0]]")],
                 "observers[1].region[0][0] = nan: expected a finite number", id="nan-region"),
    pytest.param([("start = [-6.0, 0.0]", "start = [-6.0, 1e400]")],
                 "environment.start[1] = inf: expected a finite number", id="overflowing-float"),
    pytest.param([("max_jerk = [10.0, 10.0]", "max_jerk = [10.0, nan]")],
                 "robot.max_jerk[1] = nan: expected a finite number", id="nan-limit"),
    # observers
    pytest.param([("motive = 1.0", "motive = 1.5")],
                 "observers[0].motive = 1.5: must lie in [-1, 1]", id="motive-above-1"),
    pytest.param([("motive = -1.0", "motive = -1.0001")],
                 "observers[1].motive = -1.0001: must lie in [-1, 1]", id="motive-below-1"),
    pytest.param([('name = "red"', 'name = "green"')],
                 "observers[1].name = 'green': duplicate of observers[0].name",
                 id="duplicate-observer"),
    pytest.param([('name = "green"', 'name = " "')],
                 "observers[0].name = ' ': expected a non-empty name", id="blank-observer-name"),
    pytest.param([("motive = 1.0", "motive = 1.0\nedge_m = -0.5")],
                 "observers[0].edge_m = -0.5: must be >= 0 [m] (0: a certain view)",
                 id="negative-edge"),
    pytest.param([("motive = -1.0", 'motive = -1.0\nedge_m = "wide"')],
                 "observers[1].edge_m = 'wide': expected a number", id="string-for-edge"),
    pytest.param([("motive = 1.0", "motive = 1.0\nedge_m = nan")],
                 "observers[0].edge_m = nan: expected a finite number", id="nan-edge"),
    # goals and task
    pytest.param([(G2 + G3, ""), ('true_goal = "G3"', 'true_goal = "G1"')],
                 "goals: 1 given; expected at least 2", id="one-goal"),
    pytest.param([(G1 + G2 + G3, ""), (TOP, TOP + "goals = []\n")],
                 "goals: 0 given; expected at least 2", id="zero-goals"),
    pytest.param([('name = "G2"', 'name = "G1"')],
                 "goals[1].name = 'G1': duplicate of goals[0].name", id="duplicate-goal-name"),
    pytest.param([("position = [4.0, 0.0]", "position = [4.0, 4.0]")],
                 "goals[1].position = [4.0, 4.0]: must differ from goals[0] (G1)",
                 id="duplicate-goal-position"),
    pytest.param([('name = "G1"', 'name = ""')], "goals[0].name = '': expected a non-empty name",
                 id="empty-goal-name"),
    pytest.param([('name = "G1"', 'name = "G\\n1"')],
                 "goals[0].name = 'G\\n1': expected a name without control characters",
                 id="goal-name-newline"),
    pytest.param([('name = "G1"', 'name = "' + "G" * 101 + '"')],
                 f"goals[0].name = '{'G' * 57}...': expected at most 100 characters",
                 id="goal-name-too-long"),
    pytest.param([('true_goal = "G3"', 'true_goal = "G9"')],
                 "task.true_goal = 'G9': unknown goal (goals: G1, G2, G3)", id="unknown-true"),
    pytest.param([('decoy_goal = "G1"', 'decoy_goal = "g1"')],
                 "task.decoy_goal = 'g1': unknown goal (goals: G1, G2, G3)", id="unknown-decoy"),
    pytest.param([('decoy_goal = "G1"', 'decoy_goal = "G3"')],
                 "task.decoy_goal = 'G3': must differ from task.true_goal", id="decoy-is-true"),
    pytest.param([('decoy_goal = "G1"\n', "")],
                 "task.decoy_goal: missing; expected a goal name, since observers[1] (red) has "
                 "a negative motive", id="negative-observer-without-decoy"),
    pytest.param([('strategy = "decoy"', 'strategy = "bogus"')],
                 "task.strategy = 'bogus': expected one of decoy, ambiguous, auto",
                 id="unknown-strategy"),
    pytest.param([("position = [4.0, 4.0]", "position = [4.0, 4.0]\nprior = 0.0")],
                 "goals[0].prior = 0.0: must be > 0", id="zero-prior"),
    # geometry
    pytest.param([("start = [-6.0, 0.0]", "start = [-9.0, 0.0]")],
                 f"environment.start = [-9.0, 0.0]: must lie inside environment.bounds {BOUNDS}",
                 id="start-outside"),
    pytest.param([("position = [4.0, 4.0]", "position = [4.0, 6.5]")],
                 f"goals[0].position = [4.0, 6.5]: must lie inside environment.bounds {BOUNDS}",
                 id="goal-outside"),
    pytest.param([("start = [-6.0, 0.0]", "start = [4.0, -4.0]")],
                 "environment.start = [4.0, -4.0]: must differ from the true goal G3's position",
                 id="start-is-true-goal"),
    pytest.param([("bounds = [-8.0, -6.0, 8.0, 6.0]", "bounds = [8.0, -6.0, -8.0, 6.0]")],
                 "environment.bounds = [8.0, -6.0, -8.0, 6.0]: expected xmin < xmax in "
                 "[xmin, ymin, xmax, ymax]", id="bounds-xmin-above-xmax"),
    pytest.param([("bounds = [-8.0, -6.0, 8.0, 6.0]", "bounds = [-8.0, 6.0, 8.0, 6.0]")],
                 "environment.bounds = [-8.0, 6.0, 8.0, 6.0]: expected ymin < ymax in "
                 "[xmin, ymin, xmax, ymax]", id="bounds-ymin-equals-ymax"),
    pytest.param([("box = [-3.0, -5.0, 1.0, 5.0]", "box = [1.0, -5.0, 1.0, 5.0]")],
                 "observers[0].box = [1.0, -5.0, 1.0, 5.0]: expected xmin < xmax and ymin < ymax "
                 "(a box with area)", id="box-xmin-equals-xmax"),
    pytest.param([("box = [-3.0, -5.0, 1.0, 5.0]", "box = [-3.0, 5.0, 1.0, -5.0]")],
                 "observers[0].box = [-3.0, 5.0, 1.0, -5.0]: expected xmin < xmax and ymin < ymax "
                 "(a box with area)", id="box-ymin-above-ymax"),
    pytest.param([region("[]")],
                 "observers[1].region = []: expected a list of [x, y] vertices (at least 3)",
                 id="empty-region"),
    pytest.param([region("5")],
                 "observers[1].region = 5: expected a list of [x, y] vertices (at least 3)",
                 id="number-for-region"),
    pytest.param([region("[[0.0, 0.0], [1.0, 0.0]]")],
                 "observers[1].region = [[0.0, 0.0], [1.0, 0.0]]: expected at least 3 distinct "
                 "vertices", id="two-vertex-region"),
    pytest.param([region("[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]")],
                 "observers[1].region = [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]: expected at least 3 "
                 "distinct vertices", id="closed-two-vertex-region"),
    pytest.param([region("[[0.0, 0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]")],
                 "observers[1].region[0] = [0.0, 0.0, 0.0]: expected [x, y]",
                 id="three-number-vertex"),
    pytest.param([region('[[0.0, 0.0], [1.0, 0.0], [0.0, "1"]]')],
                 "observers[1].region[2][1] = '1': expected a number", id="string-vertex"),
    pytest.param([region("[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]")],
                 "observers[1].region = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]: degenerate (no "
                 "area); expected a simple polygon", id="collinear-region"),
    pytest.param([region("[[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [2.0, 0.0]]")],
                 "observers[1].region = [[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [2.0, 0.0]]: "
                 "degenerate (no area); expected a simple polygon", id="collinear-4-region"),
    pytest.param([region("[[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 2.0]]")],
                 "observers[1].region = [[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 2.0]]: "
                 "self-intersecting; expected a simple polygon", id="bow-tie-region"),
    pytest.param([region("[[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [2.0, -1.0], [0.0, 2.0]]")],
                 "observers[1].region = [[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [2.0, -1.0], "
                 "[0.0, 2.0]]: self-intersecting; expected a simple polygon",
                 id="folded-region"),
    pytest.param([region("[[0.0, 0.0], [2.0, 0.0], [0.0, 0.0], [0.0, 2.0]]")],
                 "observers[1].region = [[0.0, 0.0], [2.0, 0.0], [0.0, 0.0], [0.0, 2.0]]: "
                 "repeated vertex; expected a simple polygon", id="repeated-vertex"),
    # planner settings
    pytest.param([("waypoints = 40", "waypoints = 2")], "planner.waypoints = 2: must be >= 3",
                 id="waypoints-2"),
    pytest.param([("iterations = 1000", "iterations = 0")],
                 "planner.iterations = 0: must be >= 1", id="iterations-0"),
    pytest.param([("rollouts = 100", "rollouts = -5")], "planner.rollouts = -5: must be >= 1",
                 id="rollouts-negative"),
    pytest.param([("temperature = 0.1", "temperature = 0.1\nrequire_outcomes = 1")],
                 "planner.require_outcomes = 1: expected true or false", id="require-outcomes-int"),
    pytest.param([('strategy = "decoy"\n', 'strategy = "decoy"\nfriend_confidence = 1.5\n')],
                 "task.friend_confidence = 1.5: expected a probability in (0, 1]",
                 id="friend-confidence-above-1"),
    pytest.param([('strategy = "decoy"\n', 'strategy = "decoy"\nfriend_confidence = 0\n')],
                 "task.friend_confidence = 0: expected a probability in (0, 1]",
                 id="friend-confidence-0"),
    pytest.param([("temperature = 0.1", "temperature = 0.0")],
                 "planner.temperature = 0.0: must be > 0", id="temperature-0"),
    pytest.param([("temperature = 0.1", "temperature = -0.1")],
                 "planner.temperature = -0.1: must be > 0", id="temperature-negative"),
    pytest.param([("noise_divisor = 10000.0", "noise_divisor = 0")],
                 "planner.noise_divisor = 0: must be > 0", id="noise-divisor-0"),
    pytest.param([('weighting = "softmax"', 'weighting = "uniform"')],
                 "planner.weighting = 'uniform': expected one of softmax, minmax",
                 id="unknown-weighting"),
    pytest.param([('normalize = "count"', 'normalize = "sum"')],
                 "planner.normalize = 'sum': expected one of count, motive",
                 id="unknown-normalize"),
    pytest.param([("seed = 0", "seed = -1")], "planner.seed = -1: must be >= 0",
                 id="seed-negative"),
    pytest.param([("seed = 0", "seed = 0\ntolerance = -1.0")],
                 "planner.tolerance = -1.0: must be >= 0", id="tolerance-negative"),
    pytest.param([("max_velocity = [1.0, 1.0]", "max_velocity = [0.0, 1.0]")],
                 "robot.max_velocity = [0.0, 1.0]: every limit must be > 0", id="velocity-0"),
    pytest.param([("max_acceleration = [2.0, 2.0]", "max_acceleration = [2.0, -2.0]")],
                 "robot.max_acceleration = [2.0, -2.0]: every limit must be > 0",
                 id="acceleration-negative"),
    pytest.param([("max_jerk = [10.0, 10.0]", "max_jerk = [0, 0]")],
                 "robot.max_jerk = [0, 0]: every limit must be > 0", id="jerk-0"),
    # hard caps
    pytest.param([("waypoints = 40", "waypoints = 1001")],
                 "planner.waypoints = 1001: must be <= 1000 (hard cap)", id="cap-waypoints"),
    pytest.param([("rollouts = 100", "rollouts = 5001")],
                 "planner.rollouts = 5001: must be <= 5000 (hard cap)", id="cap-rollouts"),
    pytest.param([("iterations = 1000", "iterations = 1000001")],
                 "planner.iterations = 1000001: must be <= 1000000 (hard cap)",
                 id="cap-iterations"),
    pytest.param([("seed = 0", "seed = 9223372036854775808")],
                 "planner.seed = 9223372036854775808: must be <= 9223372036854775807 (hard cap)",
                 id="cap-seed"),
    pytest.param([("bounds = [-8.0", "bounds = [-2e9")],
                 "environment.bounds[0] = -2000000000.0: expected a magnitude of at most 1e+09",
                 id="cap-coordinate"),
    pytest.param([("position = [4.0, 4.0]", "position = [4.0, 1000000001]")],
                 "goals[0].position[1] = 1000000001: expected a magnitude of at most 1e+09",
                 id="cap-integer-coordinate"),
    pytest.param([("start = [-6.0, 0.0]", "start = [-6.0, " + "9" * 400 + "]")],
                 "environment.start[1] = 999999999999...(400 digits): expected a magnitude of at "
                 "most 1e+09", id="cap-400-digit-integer"),
    pytest.param([("noise_divisor = 10000.0", "noise_divisor = 1e10")],
                 "planner.noise_divisor = 10000000000.0: expected a magnitude of at most 1e+09",
                 id="cap-noise-divisor"),
]


@pytest.mark.parametrize("edits, message", SCENARIO_CASES)
def test_a_bad_scenario_file_fails_validate(run_cli, scenario_file, edits, message) -> None:
    assert_fails(run_cli("validate", scenario_file(*edits)), f"s.toml: {message}")


@pytest.mark.parametrize("edits, message", SCENARIO_CASES[:3] + SCENARIO_CASES[-3:])
def test_a_bad_scenario_file_fails_evaluate_before_reading_the_path(run_cli, scenario_file,
                                                                     edits, message) -> None:
    assert_fails(run_cli("evaluate", scenario_file(*edits), "--waypoints", "missing.json"),
                 f"s.toml: {message}")


def test_the_base_scenario_is_valid(run_cli, scenario_file) -> None:
    """The control for every case above: the unedited file passes."""
    assert run_cli("validate", scenario_file()) == (
        0, "s.toml: ok (3 goals, 2 observers, strategy decoy)\n", "")


# --- unreadable or non-TOML files -------------------------------------------------------------


def test_a_folder(run_cli, workdir) -> None:
    (workdir / "d").mkdir()
    assert_fails(run_cli("validate", "d"), "d: is a folder; expected a TOML scenario file")


def test_a_missing_file(run_cli) -> None:
    assert_fails(run_cli("validate", "nope.toml"), "nope.toml: no such file or shipped scenario "
                 f"(shipped: {', '.join(shipped_ids())})")


def test_a_missing_file_with_a_newline_in_its_name(run_cli) -> None:
    assert_fails(run_cli("validate", "a\nb.toml"), "'a\\nb.toml': no such file or shipped "
                 f"scenario (shipped: {', '.join(shipped_ids())})")


def test_a_file_name_too_long(run_cli) -> None:
    name = "n" * 300 + ".toml"
    assert_fails(run_cli("validate", name), f"{name}: cannot read: File name too long")


def test_not_a_regular_file(run_cli) -> None:
    assert_fails(run_cli("validate", os.devnull),
                 f"{os.devnull}: not a regular file; expected a TOML scenario file")


def test_non_utf8_bytes(run_cli, workdir) -> None:
    (workdir / "s.toml").write_bytes(b'name = "\xff\xfe"\n')
    assert_fails(run_cli("validate", "s.toml"), "s.toml: not UTF-8 text; expected a TOML scenario")


def test_an_unreadable_file(run_cli) -> None:
    # A regular file whose read fails even for root (CI runs as root, so chmod 0 proves nothing).
    assert_fails(run_cli("validate", "/proc/self/mem"),
                 "/proc/self/mem: cannot read: Input/output error")


@pytest.mark.parametrize("text, message", [
    ("this is not toml\n", "Expected '=' after a key in a key/value pair (at line 1, column 6)"),
    ('name = "a"\nname = "b"\n', "Cannot overwrite a value (at line 2, column 11)"),
    ("x = [1, 2\n", "Unclosed array (at end of document)"),
    ("x = \x00\n", "Invalid value (at line 1, column 5)"),
], ids=["prose", "duplicate-key", "unclosed", "nul"])
def test_not_toml(run_cli, workdir, text: str, message: str) -> None:
    (workdir / "s.toml").write_text(text, encoding="utf-8")
    assert_fails(run_cli("validate", "s.toml"), f"s.toml: not valid TOML: {message}")


def test_an_empty_file(run_cli, workdir) -> None:
    (workdir / "s.toml").write_text("", encoding="utf-8")
    assert_fails(run_cli("validate", "s.toml"), "s.toml: name: missing; expected a string")


def test_nesting_too_deep_for_the_toml_parser(run_cli, scenario_file, base_toml) -> None:
    deep = "x = " + "[" * 3000 + "]" * 3000 + "\n"
    name = scenario_file((TOP, TOP + deep))
    assert_fails(run_cli("validate", name),
                 "s.toml: not valid TOML: arrays or tables nested too deeply")


def deepest_toml_array() -> int:
    """The deepest array nesting tomllib parses from here (it recurses, so it depends on the
    stack already in use)."""
    low, high = 1, 5000
    while low < high:
        mid = (low + high + 1) // 2
        try:
            tomllib.loads("x = " + "[" * mid + "]" * mid)
            low = mid
        except RecursionError:
            high = mid - 1
    return low


def test_a_value_nested_as_deep_as_toml_allows(run_cli, scenario_file) -> None:
    """The message renders a few levels only: rendering recursively would overflow the stack
    at the depth the parser just managed."""
    depth = deepest_toml_array() - 5
    name = scenario_file(("bounds = [-8.0, -6.0, 8.0, 6.0]",
                          "bounds = " + "[" * depth + "1" + "]" * depth))
    assert_fails(run_cli("validate", name),
                 "s.toml: environment.bounds = [[[[[...]]]]]: expected a list of 4 numbers")


def test_a_long_value_is_cut_in_the_message(run_cli, scenario_file) -> None:
    line = "[" + ", ".join(f"[{k}.0, 0.0]" for k in range(MAX_REGION_VERTICES)) + "]"
    assert_fails(run_cli("validate", scenario_file(region(line))),
                 "s.toml: observers[1].region = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], "
                 "[4.0, 0.0], [5.0, 0.0], [6.0...: degenerate (no area); expected a simple polygon")


def test_an_integer_too_long_for_python(run_cli, scenario_file) -> None:
    name = scenario_file(("seed = 0", "seed = " + "1" * 5000))
    assert_fails(run_cli("validate", name), "s.toml: not valid TOML: an integer has too many "
                 "digits")


# --- hard caps that need a generated file -----------------------------------------------------


def goal_blocks(count: int) -> str:
    return "".join(f'[[goals]]\nname = "G{i + 1}"\nposition = [4.0, {-5.0 + 10.0 * i / count}]\n\n'
                   for i in range(count))


def observer_blocks(count: int) -> str:
    return "".join(f'[[observers]]\nname = "o{i}"\nmotive = 0.5\nbox = [-1.0, -1.0, 1.0, 1.0]\n\n'
                   for i in range(count))


def circle(vertices: int) -> str:
    pts = (f"[{3 * math.cos(2 * math.pi * k / vertices):.9f}, "
           f"{3 * math.sin(2 * math.pi * k / vertices):.9f}]" for k in range(vertices))
    return "[" + ", ".join(pts) + "]"


def test_too_many_goals(run_cli, scenario_file) -> None:
    edits = [(G1 + G2 + G3, goal_blocks(MAX_GOALS)), ('decoy_goal = "G1"', 'decoy_goal = "G2"')]
    assert run_cli("validate", scenario_file(*edits))[0] == 0
    edits[0] = (G1 + G2 + G3, goal_blocks(MAX_GOALS + 1))
    assert_fails(run_cli("validate", scenario_file(*edits)),
                 f"s.toml: goals: {MAX_GOALS + 1} given; at most {MAX_GOALS} (hard cap)")


def test_too_many_observers(run_cli, scenario_file) -> None:
    assert run_cli("validate", scenario_file((GREEN, observer_blocks(MAX_OBSERVERS - 1))))[0] == 0
    assert_fails(run_cli("validate", scenario_file((GREEN, observer_blocks(MAX_OBSERVERS)))),
                 f"s.toml: observers: {MAX_OBSERVERS + 1} given; at most {MAX_OBSERVERS} "
                 "(hard cap)")


def test_too_many_region_vertices(run_cli, scenario_file) -> None:
    assert run_cli("validate", scenario_file(region(circle(MAX_REGION_VERTICES))))[0] == 0
    assert_fails(run_cli("validate", scenario_file(region(circle(MAX_REGION_VERTICES + 1)))),
                 f"s.toml: observers[1].region: {MAX_REGION_VERTICES + 1} vertices given; at "
                 f"most {MAX_REGION_VERTICES} (hard cap)")


def test_too_many_rollout_cells(run_cli, scenario_file) -> None:
    # 3 observers: rollouts x waypoints x 5; 5000 x 800 x 5 is exactly the cap
    assert MAX_ROLLOUT_CELLS == 5000 * 800 * 5
    edits = [(GREEN, GREEN + observer_blocks(1)), ("rollouts = 100", "rollouts = 5000"),
             ("waypoints = 40", "waypoints = 800")]
    assert run_cli("validate", scenario_file(*edits))[0] == 0
    edits[2] = ("waypoints = 40", "waypoints = 801")
    assert_fails(run_cli("validate", scenario_file(*edits)),
                 "s.toml: planner.rollouts = 5000: rollouts x waypoints x (observers + 2) = "
                 "20025000 exceeds the hard cap 20000000")


# --- waypoints files for `evaluate` -----------------------------------------------------------

STRAIGHT = [[-6, 0], [-1, -2], [4, -4]]  # fig4-decoy: start [-6, 0], true goal G3 [4, -4]


def evaluate(run_cli, workdir, content: object, *, raw: bool = False):
    path = workdir / "w.json"
    if raw:
        path.write_bytes(content if isinstance(content, bytes) else str(content).encode())
    else:
        path.write_text(json.dumps(content), encoding="utf-8")
    return run_cli("evaluate", "fig4-decoy", "--waypoints", "w.json")


def test_a_good_waypoints_file_scores(run_cli, workdir) -> None:
    for content in (STRAIGHT, {"scenario": "fig4-decoy", "waypoints": STRAIGHT}):
        status, out, err = evaluate(run_cli, workdir, content)
        assert (status, err) == (0, "")
        report = json.loads(out)
        assert [o["name"] for o in report["observers"]] == ["green", "red"]


WAYPOINT_CASES = [
    pytest.param(5, "<top level>: got int; expected a list of 3 to 1000 [x, y] pairs",
                 id="number"),
    pytest.param("path", "<top level>: got str; expected a list of 3 to 1000 [x, y] pairs",
                 id="string"),
    pytest.param([[-6, 0], [4, -4]], "<top level>: got 2; expected a list of 3 to 1000 [x, y] "
                 "pairs", id="two-waypoints"),
    pytest.param([[-6, 0]] + [[0, 0]] * 999 + [[4, -4]],
                 "<top level>: got 1001; expected a list of 3 to 1000 [x, y] pairs",
                 id="cap-waypoints"),
    pytest.param({"waypoints": 5}, "waypoints: got int; expected a list of 3 to 1000 [x, y] "
                 "pairs", id="plan-waypoints-number"),
    pytest.param({"path": STRAIGHT}, "no 'waypoints' key; expected a JSON list of [x, y] or a "
                 "plan.json", id="dict-without-waypoints"),
    pytest.param([[-6, 0, 0], [-1, -2, 0], [4, -4, 0]],
                 "waypoints[0] = [-6, 0, 0]: expected [x, y] with finite numbers",
                 id="three-numbers"),
    pytest.param([["-6", "0"], [-1, -2], [4, -4]],
                 'waypoints[0] = ["-6", "0"]: expected [x, y] with finite numbers',
                 id="strings"),
    pytest.param([[-6, 0], [True, -2], [4, -4]],
                 "waypoints[1] = [true, -2]: expected [x, y] with finite numbers", id="bool"),
    pytest.param([[-6, 0], 5, [4, -4]], "waypoints[1] = 5: expected [x, y] with finite numbers",
                 id="number-entry"),
    pytest.param([[-6, 0], {"x": 1, "y": 2}, [4, -4]],
                 'waypoints[1] = {"x": 1, "y": 2}: expected [x, y] with finite numbers',
                 id="dict-entry"),
    pytest.param([[-6, 0], [0, 7], [4, -4]],
                 "waypoints[1] = [0, 7]: must lie inside the bounds [-8.0, -6.0, 8.0, 6.0]",
                 id="outside-bounds"),
    pytest.param([[-5, 0], [-1, -2], [4, -4]],
                 "waypoints[0] = [-5, 0]: must equal the start [-6, 0]", id="first-not-start"),
    pytest.param([[-6, 0], [-1, -2], [4, 4]],
                 "waypoints[2] = [4, 4]: must equal the true goal [4, -4]", id="last-not-goal"),
]


@pytest.mark.parametrize("content, message", WAYPOINT_CASES)
def test_a_bad_waypoints_file(run_cli, workdir, content, message) -> None:
    assert_fails(evaluate(run_cli, workdir, content), f"w.json: {message}")


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_a_non_finite_json_literal(run_cli, workdir, literal: str) -> None:
    text = f"[[-6, 0], [{literal}, -2], [4, -4]]"
    assert_fails(evaluate(run_cli, workdir, text, raw=True),
                 f"w.json: waypoints[1] = [{literal}, -2]: expected [x, y] with finite numbers")


def test_a_missing_waypoints_file(run_cli) -> None:
    assert_fails(run_cli("evaluate", "fig4-decoy", "--waypoints", "w.json"),
                 "w.json: no such file; expected a JSON waypoints file")


def test_a_waypoints_folder(run_cli, workdir) -> None:
    (workdir / "w.json").mkdir()
    assert_fails(run_cli("evaluate", "fig4-decoy", "--waypoints", "w.json"),
                 "w.json: is a folder; expected a JSON waypoints file")


def test_a_non_utf8_waypoints_file(run_cli, workdir) -> None:
    assert_fails(evaluate(run_cli, workdir, b"\xff[]", raw=True),
                 "w.json: not UTF-8 text; expected a JSON waypoints file")


def test_a_waypoints_file_that_is_not_json(run_cli, workdir) -> None:
    assert_fails(evaluate(run_cli, workdir, "[[-6, 0], [4, -4]", raw=True),
                 "w.json: not valid JSON: Expecting ',' delimiter: line 1 column 18 (char 17)")


# json.loads raises a plain ValueError past 4300 digits and RecursionError when nested deeply,
# and math.isfinite raises OverflowError on an integer beyond float range: each one line, exit 2.


def test_a_waypoint_integer_beyond_float_range(run_cli, workdir) -> None:
    text = "[[-6, 0], [" + "1" * 400 + ", -2], [4, -4]]"
    assert_fails(evaluate(run_cli, workdir, text, raw=True),
                 "w.json: waypoints[1] = [" + "1" * 56 + "...: expected [x, y] with finite "
                 "numbers")  # the value shown cut short: it may be megabytes long


def test_a_waypoint_integer_too_long_for_python(run_cli, workdir) -> None:
    text = "[[-6, 0], [" + "1" * 5000 + ", -2], [4, -4]]"
    assert_fails(evaluate(run_cli, workdir, text, raw=True),
                 "w.json: not valid JSON: a number has too many digits")


def test_a_waypoints_file_nested_too_deeply(run_cli, workdir) -> None:
    assert_fails(evaluate(run_cli, workdir, "[" * 100_000 + "]" * 100_000, raw=True),
                 "w.json: not valid JSON: nested too deeply")


def test_a_huge_waypoint_entry_is_cut_short_in_the_message(run_cli, workdir) -> None:
    text = "[[-6, 0], [" + ", ".join(["1.5"] * 200_000) + "], [4, -4]]"  # 1 MB, one entry
    assert_fails(evaluate(run_cli, workdir, text, raw=True),
                 "w.json: waypoints[1] = [" + "1.5, " * 11 + "1...: expected [x, y] with "
                 "finite numbers")


def test_a_waypoints_file_is_refused_by_its_size_before_it_is_parsed(run_cli, workdir) -> None:
    """Issue 14 item 6: the cap is what any plan.json of the scenario could need."""
    from dubious_sim import outputs
    from dubious_sim.world import scenario_file

    limit = outputs.max_waypoints_file_bytes(scenario_file.load("fig4-decoy"))
    assert limit == 2**20 + 32 * 1000 * (2 + 2 * 4)
    path = workdir / "w.json"
    with open(path, "wb") as handle:  # sparse: 100 MB that costs nothing to make
        handle.truncate(100 * 2**20)
    assert_fails(run_cli("evaluate", "fig4-decoy", "--waypoints", "w.json"),
                 f"w.json: {100 * 2**20} bytes; a waypoints file for this scenario may hold at "
                 f"most {limit} (hard cap)")


# --- command-line values ----------------------------------------------------------------------


def choice_error(prog: str, argument: str, value: str, choices: tuple[str, ...]) -> set[str]:
    """argparse's invalid-choice line: choices quoted (3.11, 3.15) or not (3.12.7 to 3.14)."""
    quoted, bare = ", ".join(map(repr, choices)), ", ".join(choices)
    return {f"{prog}: argument {argument}: invalid choice: {value!r} (choose from {c}) "
            f"(see {prog} --help)" for c in (quoted, bare)}


SEED_RANGE = "[0, 9223372036854775807]"


@pytest.mark.parametrize("command", ["plan", "run"])
@pytest.mark.parametrize("args, message", [
    (["--seed", "-1"], f"argument --seed: -1: expected an integer seed in {SEED_RANGE}"),
    (["--seed", "9223372036854775808"],
     f"argument --seed: 9223372036854775808: expected an integer seed in {SEED_RANGE}"),
    (["--seed", "abc"], "argument --seed: 'abc': expected an integer seed"),
    (["--iterations", "0"],
     "argument --iterations: 0: expected an integer number of iterations in [1, 1000000]"),
    (["--iterations", "1000001"],
     "argument --iterations: 1000001: expected an integer number of iterations in [1, 1000000]"),
    (["--iterations", "1.5"], "argument --iterations: '1.5': expected an integer number of "
     "iterations"),
    (["--iterations"], "argument --iterations: expected one argument"),
], ids=["seed-negative", "seed-too-big", "seed-text", "iterations-0", "iterations-too-many",
        "iterations-fraction", "iterations-missing"])
def test_a_bad_plan_or_run_option(run_cli, workdir, command, args, message) -> None:
    assert_fails(run_cli(command, "fig4-decoy", "--out", "out", *args),
                 f"dubious-sim {command}: {message} (see dubious-sim {command} --help)")
    assert not (workdir / "out").exists()


@pytest.mark.parametrize("command", ["plan", "run"])
def test_an_unknown_strategy(run_cli, workdir, command) -> None:
    assert_fails(run_cli(command, "fig4-decoy", "--out", "out", "--strategy", "bogus"),
                 f"dubious-sim {command}: argument --strategy: 'bogus': expected one of decoy, "
                 f"ambiguous, auto (see dubious-sim {command} --help)")
    assert not (workdir / "out").exists()


@pytest.mark.parametrize("command", ["plan", "run"])
@pytest.mark.parametrize("method", ["cem", "DIRECT", ""])
def test_an_unknown_method(run_cli, workdir, command, method) -> None:
    assert_fails(run_cli(command, "fig4-decoy", "--out", "out", "--method", method),
                 f"dubious-sim {command}: argument --method: {method!r}: expected one of "
                 f"dubious, direct, pi_d1, pi_d2, pi_d3, pi_d4 (see dubious-sim {command} --help)")
    assert not (workdir / "out").exists()


@pytest.mark.parametrize(("value", "problem"), [
    ("1.0", "must be > 1"), ("0.5", "must be > 1"), ("nan", "expected a finite number"),
    ('"1.6"', "expected a number")])
def test_a_bad_length_budget_with_the_direct_method(run_cli, scenario_file, workdir, value,
                                                    problem) -> None:
    """The direct planner's budget is checked before any planning, and nothing is written."""
    name = scenario_file(("seed = 0", f'seed = 0\nmethod = "direct"\nmax_length_ratio = {value}'))
    shown = {"1.0": "1.0", "0.5": "0.5", "nan": "nan", '"1.6"': "'1.6'"}[value]
    assert_fails(run_cli("run", name, "--out", "out"),
                 f"s.toml: planner.max_length_ratio = {shown}: {problem}")
    assert not (workdir / "out").exists()


def test_an_unknown_command(run_cli) -> None:
    status, out, err = run_cli("bogus")
    assert (status, out) == (2, "")
    commands = ("scenarios", "validate", "evaluate", "plan", "run", "reproduce", "generate",
                "sweep", "video", "convert", "dpp", "episodes", "bench")
    assert err.removesuffix("\n") in choice_error("dubious-sim", "COMMAND", "bogus", commands)


@pytest.mark.parametrize("args, message", [
    ([], "dubious-sim: the following arguments are required: COMMAND (see dubious-sim --help)"),
    (["validate"], "dubious-sim validate: the following arguments are required: scenario "
     "(see dubious-sim validate --help)"),
    (["evaluate", "fig4-decoy"], "dubious-sim evaluate: the following arguments are required: "
     "--waypoints (see dubious-sim evaluate --help)"),
    (["validate", "fig4-decoy", "--bogus"],
     "dubious-sim: unrecognized arguments: --bogus (see dubious-sim --help)"),
    (["bench", "--repeats", "0"], "dubious-sim bench: argument --repeats: 0: expected an "
     "integer number of repeats in [1, 20] (see dubious-sim bench --help)"),
    # the adversarial sweep's 1000 repeats ran for very long: refused before any work
    (["bench", "--repeats", "1000"], "dubious-sim bench: argument --repeats: 1000: expected an "
     "integer number of repeats in [1, 20] (see dubious-sim bench --help)"),
    (["bench", "--loop", "--repeats", "21"], "dubious-sim bench: argument --repeats: 21: "
     "expected an integer number of repeats in [1, 20] (see dubious-sim bench --help)"),
], ids=["no-command", "validate-no-file", "evaluate-no-waypoints", "unknown-option",
        "bench-repeats-0", "bench-repeats-1000", "bench-loop-repeats-21"])
def test_bad_command_line(run_cli, args, message) -> None:
    assert_fails(run_cli(*args), message)


def test_bench_repeats_at_the_cap_are_accepted() -> None:
    from dubious_sim import cli_parser

    args = cli_parser.build_parser().parse_args(["bench", "--repeats", str(cli_parser.MAX_REPEATS)])
    assert args.repeats == cli_parser.MAX_REPEATS == 20


@pytest.mark.parametrize("edits, message", SCENARIO_CASES[:2] + SCENARIO_CASES[-2:])
def test_plan_with_a_bad_scenario_writes_nothing(run_cli, scenario_file, workdir, edits,
                                                 message) -> None:
    assert_fails(run_cli("plan", scenario_file(*edits), "--out", "out"), f"s.toml: {message}")
    assert not (workdir / "out").exists()


def test_run_with_a_bad_scenario_writes_nothing(run_cli, scenario_file, workdir) -> None:
    name = scenario_file(("motive = 1.0", "motive = 1.5"))
    assert_fails(run_cli("run", name, "--out", "out"),
                 "s.toml: observers[0].motive = 1.5: must lie in [-1, 1]")
    assert not (workdir / "out").exists()


def test_plan_refuses_an_existing_out_folder(run_cli, workdir) -> None:
    (workdir / "out").mkdir()
    (workdir / "out" / "keep.txt").write_text("mine", encoding="utf-8")
    assert_fails(run_cli("plan", "fig4-decoy", "--out", "out"),
                 "out: already exists; choose another --out or pass --force to replace it")
    assert [p.name for p in (workdir / "out").iterdir()] == ["keep.txt"]


# --- files that are not regular files: FIFOs (a hang) and devices (an endless read) --------


@pytest.fixture
def no_hang():
    """Fail, instead of hanging the suite, when a command waits on a FIFO."""
    import signal

    def hung(signum, frame):
        raise AssertionError("the command hung (it opened a FIFO and waited)")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(60)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


def plant(path, kind: str) -> None:
    """A FIFO, or a symlink to /dev/zero (endless), where the tool reads a file."""
    if kind == "fifo":
        os.mkfifo(path)
    else:
        os.symlink("/dev/zero", path)


KINDS = ["fifo", "zero"]


@pytest.mark.parametrize("kind", KINDS)
def test_a_sweep_file_that_is_not_a_regular_file(run_cli, workdir, no_hang, kind) -> None:
    plant(workdir / "s.toml", kind)
    assert_fails(run_cli("sweep", "s.toml", "--out", "o"),
                 "s.toml: not a regular file; expected a sweep file (TOML)")


@pytest.mark.parametrize("kind", KINDS)
def test_a_waypoints_file_that_is_not_a_regular_file(run_cli, workdir, no_hang, kind) -> None:
    plant(workdir / "w.json", kind)
    assert_fails(run_cli("evaluate", "fig4-decoy", "--waypoints", "w.json"),
                 "w.json: not a regular file; expected a JSON waypoints file")


@pytest.mark.parametrize("kind", KINDS)
def test_a_scenario_file_that_is_not_a_regular_file(run_cli, workdir, no_hang, kind) -> None:
    plant(workdir / "s.toml", kind)
    assert_fails(run_cli("validate", "s.toml"),
                 "s.toml: not a regular file; expected a TOML scenario file")


def test_the_bounded_reader_refuses_what_is_not_a_small_regular_file(workdir, no_hang) -> None:
    from dubious_sim.world import files

    plant(workdir / "fifo", "fifo")
    plant(workdir / "zero", "zero")
    (workdir / "big").write_bytes(b"x" * 11)
    (workdir / "dir").mkdir()
    (workdir / "ok").write_bytes(b"x" * 10)
    os.symlink("ok", workdir / "link")
    for name, reason in (("fifo", "not a regular file"), ("zero", "not a regular file"),
                         ("dir", "is a folder"), ("big", "11 bytes; at most 10 (hard cap)")):
        with pytest.raises(files.ReadRefused, match=f"^{re.escape(reason)}$"):
            files.read_bounded(workdir / name, 10)
    assert files.read_bounded(workdir / "ok", 10) == b"x" * 10
    assert files.read_bounded(workdir / "link", 10) == b"x" * 10
    with pytest.raises(OSError):
        files.read_bounded(workdir / "link", 10, follow=False)  # the tool's own files


PLAN_QUICK = ("plan", "fig3a", "--iterations", "5", "--quiet")


@pytest.mark.parametrize("kind", KINDS)
def test_force_over_a_folder_whose_manifest_is_not_a_regular_file(run_cli, workdir, no_hang,
                                                                  kind) -> None:
    (workdir / "r").mkdir()
    plant(workdir / "r" / ".dubious-sim", kind)
    assert_fails(run_cli(*PLAN_QUICK, "--out", "r", "--force"),
                 "r: exists and is not a dubious-sim result folder; refusing to replace it, "
                 "even with --force")


@pytest.mark.parametrize("kind", KINDS)
def test_a_planted_hidden_sibling_with_a_marker_that_is_not_a_file(run_cli, workdir, no_hang,
                                                                   kind) -> None:
    """Anyone who may write to a shared parent folder can plant one: it must neither hang nor
    exhaust memory, and it is left alone (it is not this tool's)."""
    planted = workdir / ".r.partial-999999-abcdefgh"
    planted.mkdir()
    plant(planted / ".dubious-sim", kind)
    status, _, err = run_cli(*PLAN_QUICK, "--out", "r")
    assert status == 0 and "Traceback" not in err
    assert (workdir / "r" / "plan.json").is_file()
    assert os.path.lexists(planted / ".dubious-sim")


def star(vertices: int, cx: float = 0.0, cy: float = 3.0) -> str:
    """A star-shaped obstacle ring of alternating radii 0.8 and 0.72 around (cx, cy)."""
    pts = (f"[{cx + (0.8 if k % 2 else 0.72) * math.cos(2 * math.pi * k / vertices):.9f}, "
           f"{cy + (0.8 if k % 2 else 0.72) * math.sin(2 * math.pi * k / vertices):.9f}]"
           for k in range(vertices))
    return "[" + ", ".join(pts) + "]"


def test_obstacle_work_is_capped_before_any_work(run_cli, scenario_file) -> None:
    """Obstacle vertices cost the shortest paths and geodesic fields nodes x vertices segment
    tests per grid point: one 1000-vertex polygon took 97 s to plan at 30 iterations, four
    over 280 s to validate. Refused at once; 64 boxes (1024 nodes x 256 vertices) pass."""
    boxes = "".join(f'[[obstacles]]\nname = "b{i}"\nbox = [{-7.9 + 0.2 * (i % 8):.1f}, '
                    f'{-5.9 + 0.2 * (i // 8):.1f}, {-7.8 + 0.2 * (i % 8):.1f}, '
                    f'{-5.8 + 0.2 * (i // 8):.1f}]\n\n' for i in range(64))
    assert run_cli("validate", scenario_file((PLANNER_HEADER, boxes + PLANNER_HEADER)))[0] == 0
    obstacle = f'[[obstacles]]\nname = "star"\npolygon = {star(1000)}\n\n'
    assert_fails(run_cli("plan", scenario_file((PLANNER_HEADER, obstacle + PLANNER_HEADER))),
                 "s.toml: obstacles: 4000 corner nodes x 1000 vertices = 4000000; at most "
                 "270000 (hard cap, the work of the shortest paths and geodesic fields): use "
                 "fewer or simpler obstacles")


def patrol(*edits: tuple[str, str]) -> str:
    from dubious_sim.world.scenario_file import shipped_text

    text = shipped_text("patrol-guard")
    for old, new in edits:
        assert old in text
        text = text.replace(old, new)
    return text


def test_a_duration_past_the_simulated_time_cap_is_refused_naming_task_duration(
        run_cli, workdir) -> None:
    """task.duration = 4e5 made ruckig fail (exit 1); 600-3e5 s advised raising the velocity."""
    knowledge = 'observer_knowledge = "current"\n'
    for duration in ("400000.0", "1000.0"):
        (workdir / "s.toml").write_text(patrol((knowledge, f"{knowledge}duration = {duration}\n")))
        assert_fails(run_cli("run", "s.toml", "--iterations", "1"),
                     f"s.toml: task.duration = {float(duration):g}: longer than the 600 s cap on "
                     "simulated time; expected a shorter task.duration (at most 600 s)")


def test_replan_periods_past_the_caps_are_refused(run_cli, workdir) -> None:
    """--replan 1e308 overflowed (exit 1); a replan every step of N = 200 ran over 295 s."""
    assert_fails(run_cli("run", "patrol-guard", "--replan", "1e308"),
                 "--replan = 1e+308: must be at most 600 s, the cap on simulated time (a longer "
                 "period never replans)")
    (workdir / "s.toml").write_text(patrol(('observer_knowledge = "current"\n',
                                            'observer_knowledge = "current"\nduration = 199.0\n'),
                                           ("[[observers]]", "[planner]\nwaypoints = 200\n\n"
                                            "[[observers]]")))
    status, out, err = run_cli("run", "s.toml", "--replan", "1")
    assert (status, out) == (2, "")
    assert err == ("--replan = 1: 197 replans; at most 100 (hard cap): expected a period of at "
                   "least 2 s\n")


def test_a_closed_loops_replans_count_in_the_planning_work(run_cli, workdir) -> None:
    """Each replan runs a tenth of the iterations over every waypoint: 99 of them were ten
    times the plan's work, uncounted."""
    (workdir / "s.toml").write_text(patrol(
        ('observer_knowledge = "current"\n', 'observer_knowledge = "current"\nduration = 300.0\n'),
        ("[[observers]]", "[planner]\nwaypoints = 500\nrollouts = 2000\niterations = 200\n\n"
         "[[observers]]")))
    status, out, err = run_cli("run", "s.toml", "--replan", "3")
    assert (status, out) == (2, "")
    assert err.startswith("s.toml: planner work iterations x (rollouts + 1) x waypoints x "
                          "(observers + goals) = 8.16e+10 over 3 plans and the replans every 3 s "
                          "exceeds the hard cap 1e+10 (about 5 minutes); lower ")
    assert err.endswith(", or replan less often\n") and err.count("\n") == 1



@pytest.mark.parametrize(("edits", "message"), [
    pytest.param([(RED_REGION, "sensor = { position = [0.0, 6.0], heading_deg = 90.0, fov_deg = "
                   "60.0, range = 5.0 }")],
                 "observers[1] ('red').sensor: sees none of the free space from its position (it "
                 "faces out of environment.bounds, or obstacles hide all of its cone); an "
                 "observer must see some of the map", id="edge-facing-out"),
    pytest.param([(RED_REGION, "sensor = { position = [0.0, 0.0], heading_deg = 90.0, fov_deg = "
                   "60.0, range = 1e-9 }")],
                 "observers[1] ('red').sensor: its cone (range 1e-09 m, fov 60 deg) has no area; "
                 "an observer must see some of the map (expected a larger range or fov)",
                 id="range-1e-9"),
    pytest.param([(RED_REGION, "sensor = { path = [[0.0, 0.0, 0.0, 90.0], [5.0, 1.0, 0.0, 0.0]], "
                   "fov_deg = 1e-9, range = 5.0 }")],
                 "observers[1] ('red').sensor: its cone (range 5 m, fov 1e-09 deg) has no area; "
                 "an observer must see some of the map (expected a larger range or fov)",
                 id="moving-fov-1e-9"),
    pytest.param([(PLANNER_HEADER, '[[obstacles]]\nname = "wall"\nbox = [-2.0, -2.0, 2.0, 2.0]\n\n'
                   + PLANNER_HEADER),
                  (RED_REGION, "region = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]")],
                 "observers[1] ('red').region: covers none of the free space (it lies inside the "
                 "obstacles grown by robot.radius); an observer must see some of the map",
                 id="region-inside-an-obstacle"),
])
def test_observers_that_see_nothing_are_refused(run_cli, scenario_file, edits, message) -> None:
    """Accepted before (exit 0): an observer that can never see the robot scores nothing."""
    for command in ("validate", "plan"):
        assert_fails(run_cli(command, scenario_file(*edits)), f"s.toml: {message}")


def test_a_sensor_on_the_edge_facing_in_still_sees(run_cli, scenario_file) -> None:
    assert run_cli("validate", scenario_file((RED_REGION, "sensor = { position = [0.0, 6.0], "
                                              "heading_deg = -90.0, fov_deg = 60.0, "
                                              "range = 5.0 }")))[0] == 0


# ----------------------------------------------------------------------------------------------
# Integers in the Moving AI files and in --problem: str.isdigit takes digits such as "²" that
# int refuses, and int refuses more than 4300 digits; both were tracebacks (exit 1).

GR_HEADER = "map,optcost,#goals,start_x,start_y,goal0_x,goal0_y,goal1_x,goal1_y\n"
SMALL_MAP = "type octile\nheight 3\nwidth 4\nmap\n....\n....\n....\n"


@pytest.mark.parametrize("field, value", [("height", "\u00b2"), ("width", "9" * 5000)])
def test_a_map_side_that_is_not_a_plain_integer(run_cli, workdir, field, value) -> None:
    (workdir / "m.map").write_text(SMALL_MAP.replace(f"{field} {3 if field == 'height' else 4}",
                                                     f"{field} {value}"))
    (workdir / "p.GR").write_text(GR_HEADER + "m,3,1,0,0,3,0,3,2\n")
    line = 2 if field == "height" else 3
    assert_fails(run_cli("convert", "m.map", "--problem", "p.GR:1", "--out", "x.toml"),
                 f"m.map: line {line}: {field} {value[:60]!r}: expected an integer in 1..4096")


@pytest.mark.parametrize("cell", ["4\u00b2", "\u0663", "1" * 5000])
def test_a_problem_cell_that_is_not_a_plain_integer(run_cli, workdir, cell) -> None:
    (workdir / "m.map").write_text(SMALL_MAP)
    (workdir / "p.GR").write_text(GR_HEADER + f"m,3,1,0,{cell},3,0,3,2\n")
    message = f"p.GR: line 2: field 5 {cell[:60]!r}: expected a non-negative integer"
    assert_fails(run_cli("convert", "m.map", "--problem", "p.GR:1", "--out", "x.toml"), message)
    assert_fails(run_cli("dpp", "p.GR", "--maps", ".", "--out", "out"), message)


@pytest.mark.parametrize("k", ["\u00b2", "\u0663", "9" * 5000])
def test_a_problem_number_that_is_not_a_plain_integer(run_cli, workdir, k) -> None:
    (workdir / "m.map").write_text(SMALL_MAP)
    (workdir / "p.GR").write_text(GR_HEADER + "m,3,1,0,0,3,0,3,2\n")
    assert_fails(run_cli("convert", "m.map", "--problem", f"p.GR:{k}", "--out", "x.toml"),
                 f"--problem {('p.GR:' + k)[:100]!r}: expected FILE.GR:K, K the problem's line "
                 "counting from 1 after the header (at most 9 digits)")
    assert_fails(run_cli("dpp", "p.GR", "--maps", ".", "--problems", f"1-{k}", "--out", "out"),
                 f"dubious-sim dpp: argument --problems: {('1-' + k)[:60]!r}: expected numbers "
                 "and ranges such as 1-24,33-40 (numbers of at most 9 digits)")


# ----------------------------------------------------------------------------------------------
# convert --out: checked as every output is. It wrote into the package, and a symlink loop or a
# name too long above it were tracebacks (exit 1).

AUTHORS_EXP = os.path.join(os.path.dirname(__file__), "data", "dubious_authors", "exp_12.json")


def test_convert_refuses_an_out_inside_the_package(run_cli, workdir) -> None:
    import dubious_sim

    package = os.path.realpath(os.path.dirname(dubious_sim.__file__))
    out = os.path.join(package, "converted.toml")
    assert_fails(run_cli("convert", AUTHORS_EXP, "--out", out),
                 f"{out}: inside the dubious-sim package ({package}); choose an output folder "
                 "outside it")
    assert not os.path.exists(out)


def test_convert_out_under_a_symlink_loop_or_too_long_is_one_line(run_cli, workdir) -> None:
    os.symlink("loop", workdir / "loop")
    assert_fails(run_cli("convert", AUTHORS_EXP, "--out", "loop/x.toml"),
                 "loop/x.toml: cannot write: a symlink loop in its path")
    long = "o" * 300 + ".toml"
    assert_fails(run_cli("convert", AUTHORS_EXP, "--out", long),
                 f"{long}: cannot write: File name too long")


@pytest.mark.parametrize("command", [["reproduce"], ["plan", "fig4-decoy"],
                                     ["generate", "--count", "1"]])
def test_an_out_name_past_name_max_is_refused_before_any_work(run_cli, workdir, monkeypatch,
                                                              command) -> None:
    # It was refused only when the finished folder was renamed into place: reproduce worked
    # two minutes first. Planning or generating is not reached now (it would fail the test).
    from dubious_sim.experiments import generate
    from dubious_sim.planning import planner

    def no_work(*args, **kwargs):
        raise AssertionError("work started before the --out name was checked")

    monkeypatch.setattr(planner, "plan", no_work)
    monkeypatch.setattr(generate, "scenario", no_work)
    long = "o" * 256  # 256 bytes
    args = [*command, long] if command[0] == "generate" else [*command, "--out", long]
    assert_fails(run_cli(*args), f"{long}: cannot create the output folder: File name too long "
                 "(at most 255 bytes)")


@pytest.mark.parametrize("address, message", [
    ("[::1]:99999", "--address [::1]:99999: port 99999: expected a port in 1..65535"),
    ("ray://127.0.0.1:70000", "--address ray://127.0.0.1:70000: port 70000: expected a port in "
     "1..65535"),
    # An IPv6 address in brackets is probed like any other (Ray took it for a name and tried
    # for minutes, printing its own log lines).
    ("[::1]:1", "--address [::1]:1: no Ray cluster answers there (Connection refused); start "
     "one with `ray start --head`"),
])
def test_a_ray_address_out_of_range_or_in_brackets_is_refused_at_once(run_cli, workdir, address,
                                                                      message) -> None:
    (workdir / "sweep.toml").write_text('scenarios = ["fig4-decoy"]\n[grid]\nseed = [0]\n')
    assert_fails(run_cli("sweep", "sweep.toml", "--out", "out", "--backend", "ray", "--address",
                         address), message)


@pytest.mark.parametrize("edit, field", [
    (lambda d: d.update(id="\\ud800"), "id"),
    (lambda d: d.update(english="ok \\udfff"), "english"),
    (lambda d: d.update({"\\ud83d": 1}), "a key"),
])
def test_an_authors_file_with_a_lone_surrogate_escape(run_cli, workdir, edit, field) -> None:
    # json reads "\ud800" as a lone surrogate, which no UTF-8 file can hold: writing the
    # scenario file was a traceback (UnicodeEncodeError).
    with open(AUTHORS_EXP) as f:
        data = json.load(f)
    edit(data)
    text = json.dumps(data).replace("\\\\u", "\\u")  # the escape itself, not a backslash
    (workdir / "exp_s.json").write_text(text)
    message = (f"exp_s.json: {field}: expected text; a lone surrogate escape such as \\ud800 is "
               "not a character")
    assert_fails(run_cli("convert", "exp_s.json", "--out", "x.toml"), message)
    assert_fails(run_cli("validate", "exp_s.json"), message)


@pytest.mark.parametrize("kind", KINDS)
def test_foreign_files_that_are_not_regular_files(run_cli, workdir, no_hang, kind) -> None:
    # The authors' JSON, the .map and the .GR were opened with open(): a FIFO hung convert
    # and dpp.
    (workdir / "m.map").write_text(SMALL_MAP)
    (workdir / "p.GR").write_text(GR_HEADER + "m,3,1,0,0,3,0,3,2\n")
    plant(workdir / "exp_f.json", kind)
    assert_fails(run_cli("convert", "exp_f.json", "--out", "x.toml"),
                 "exp_f.json: not a regular file; expected a file")
    plant(workdir / "f.map", kind)
    assert_fails(run_cli("convert", "f.map", "--problem", "p.GR:1", "--out", "x.toml"),
                 "f.map: not a regular file; expected a Moving AI .map file")
    plant(workdir / "f.GR", kind)
    message = "f.GR: not a regular file; expected a .GR problem file"
    assert_fails(run_cli("convert", "m.map", "--problem", "f.GR:1", "--out", "x.toml"), message)
    assert_fails(run_cli("dpp", "f.GR", "--maps", ".", "--out", "out"), message)
    (workdir / "q.GR").write_text(GR_HEADER + "f,3,1,0,0,3,0,3,2\n")
    assert_fails(run_cli("dpp", "q.GR", "--maps", ".", "--out", "out"),
                 "q.GR: line 2: map 'f': no file f.map; expected it in --maps .")


def fake_run(folder, *, duration: object = 12.5, waypoints: object = ((0.0, 0.0), (1.0, 1.0))):
    """A folder shaped as a run's: its files are read in order, and these fail first."""
    folder.mkdir()
    (folder / ".dubious-sim").write_text("{}")
    (folder / "plan.json").write_text(json.dumps({"scenario": "fig4-decoy",
                                                  "waypoints": waypoints}))
    (folder / "tracking.json").write_text(json.dumps({"duration_s": duration}))
    (folder / "trajectory.csv").write_text("t,x,y\n")


@pytest.mark.parametrize("duration", [1e308, 0.0, 600.5])
def test_a_run_folder_whose_duration_no_run_has(run_cli, workdir, duration) -> None:
    # 1e308 s overflowed the frame count (a traceback); 0 s divided by zero (a numpy warning
    # on stderr, exit 0); past the cap on simulated time no run ends.
    fake_run(workdir / "r", duration=duration)
    assert_fails(run_cli("video", "r", "--out", "v"),
                 f"r/tracking.json: duration_s {duration!r}: expected a run's duration, > 0 and "
                 "at most 600 s")


@pytest.mark.parametrize("waypoints", [[[float("nan"), 0.0], [1.0, 1.0]], [], [[0.0, 0.0]]])
def test_a_run_folder_whose_plan_has_no_path(run_cli, workdir, waypoints) -> None:
    # It was refused naming tracking.json's duration_s.
    fake_run(workdir / "r", waypoints=waypoints)
    assert_fails(run_cli("video", "r", "--out", "v"),
                 "r/plan.json: waypoints: expected two or more finite [x, y] points")


def test_dpp_a_map_name_too_long_for_a_file_name(run_cli, workdir) -> None:
    name = "m" * 300
    (workdir / "p.GR").write_text(GR_HEADER + f"{name},3,1,0,0,3,0,3,2\n")
    assert_fails(run_cli("dpp", "p.GR", "--maps", ".", "--out", "out"),
                 f"p.GR: line 2: map {name[:60]!r}: cannot read {name}.map: File name too long")


@pytest.mark.parametrize("content", ["", "t,x,y,vx,vy\n"])
def test_a_run_folder_whose_trajectory_has_no_rows(run_cli, workdir, content) -> None:
    # numpy warned on stderr ("input contained no data") before the one line.
    import warnings

    fake_run(workdir / "r")
    (workdir / "r" / "trajectory.csv").write_text(content)
    with warnings.catch_warnings(record=True) as seen:  # pytest would hide them from stderr
        warnings.simplefilter("always")
        result = run_cli("video", "r", "--out", "v")
    assert [str(w.message) for w in seen] == []
    assert_fails(result, "r/trajectory.csv: expected the columns of docs/formats.md section 4 "
                 "(t increasing, finite numbers)")
