"""Scenario loading: the shipped paper scenarios (docs/method.md section 13), the defaults
(docs/method.md sections 6, 11), regions, priors, loading by path and by id, full observability
(docs/method.md section 2). The schema beyond the paper is tested in test_scenario_schema.py."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dubious_sim.observers.visibility import sees_everything
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Observer, Scenario
from dubious_sim.world.scenario_file import load, loads, shipped_ids

PAPER_BOUNDS = (-8.0, -6.0, 8.0, 6.0)
PAPER_GOALS = {"G1": (4.0, 4.0), "G2": (4.0, 0.0), "G3": (4.0, -4.0)}
PARTIAL = (-4.0, -3.0, 4.0, 6.0)
FIG4 = [("green", 1.0, (-3.0, -5.0, 1.0, 5.0)), ("red", -1.0, (-1.0, -4.0, 3.0, 4.0))]

# docs/method.md section 13, row by row:
# id -> (bounds, start, goals, true, decoy, [(name, motive, box)], strategy)
PAPER_SCENARIOS = {
    "fig1-legible": (PAPER_BOUNDS, (-6.0, 0.0), PAPER_GOALS, "G3", "G1",
                     [("all", 1.0, PAPER_BOUNDS)], "decoy"),
    "fig1-decoy": (PAPER_BOUNDS, (-6.0, 0.0), PAPER_GOALS, "G3", "G1",
                   [("all", -1.0, PAPER_BOUNDS)], "decoy"),
    "fig3a": (PAPER_BOUNDS, (-6.0, 0.0), PAPER_GOALS, "G3", "G1",
              [("green", 1.0, PARTIAL)], "decoy"),
    "fig3b-decoy": (PAPER_BOUNDS, (-6.0, 0.0), PAPER_GOALS, "G3", "G1",
                    [("red", -1.0, PARTIAL)], "decoy"),
    "fig3b-ambiguous": (PAPER_BOUNDS, (-6.0, 0.0), PAPER_GOALS, "G3", "G1",
                        [("red", -1.0, PARTIAL)], "ambiguous"),
    "fig4-decoy": (PAPER_BOUNDS, (-6.0, 0.0), PAPER_GOALS, "G3", "G1", FIG4, "decoy"),
    "fig4-ambiguous": (PAPER_BOUNDS, (-6.0, 0.0), PAPER_GOALS, "G3", "G1", FIG4, "ambiguous"),
    "fig5-decoy": ((-10.0, -10.0, 10.0, 10.0), (0.0, 0.0),
                   {"G1": (-9.0, -9.0), "G2": (-9.0, 9.0), "G3": (9.0, -9.0), "G4": (9.0, 9.0)},
                   "G3", "G1", [("all", -1.0, (-10.0, -10.0, 10.0, 10.0))], "decoy"),
    "fig6a": (PAPER_BOUNDS, (-6.0, 0.0), PAPER_GOALS, "G3", "G1",
              [("red", -0.25, (-5.0, -4.0, 3.0, 4.0)), ("green", 1.0, (-3.0, -2.0, 1.0, 2.0))],
              "decoy"),
    "fig6b": (PAPER_BOUNDS, (-6.0, 0.0), PAPER_GOALS, "G3", "G1",
              [("green", 0.25, (-5.0, -4.0, 3.0, 4.0)), ("red", -1.0, (-3.0, -2.0, 1.0, 2.0))],
              "decoy"),
}


def box_of(observer: Observer) -> tuple[float, float, float, float]:
    """The box a region was built from; fails unless the region is an axis-aligned rectangle."""
    pts = observer.region_array
    assert pts.shape == (4, 2)
    xmin, ymin = pts.min(axis=0)
    xmax, ymax = pts.max(axis=0)
    assert {tuple(p) for p in pts} == {(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)}
    return (float(xmin), float(ymin), float(xmax), float(ymax))


def without_section(text: str, header: str) -> str:
    """The text without one [section] (its header up to the next blank line)."""
    start = text.index(f"\n{header}\n")
    end = text.find("\n\n", start + 1)
    return text[:start] + (text[end:] if end >= 0 else "\n")


WORLD = ("guarded-doorway", "hide-behind-wall", "warehouse")  # docs/method.md section 9
MOVING = ("ally-alongside", "patrol-guard", "reactive-guard", "sweeping-guard")  # method.md 10
DEMO = ("decoy-fork",)  # the default of `run` (docs/method.md section 8)
TEAMS = ("team-disjoint",)  # docs/method.md section 18


def test_the_shipped_ids_are_the_paper_world_and_moving_scenarios() -> None:
    assert shipped_ids() == sorted([*PAPER_SCENARIOS, *WORLD, *MOVING, *DEMO, *TEAMS])


@pytest.mark.parametrize("scenario_id", sorted(PAPER_SCENARIOS))
def test_a_shipped_scenario_matches_its_row_of_the_paper_table(scenario_id: str) -> None:
    bounds, start, goals, true_goal, decoy_goal, observers, strategy = PAPER_SCENARIOS[scenario_id]
    s = load(scenario_id)
    assert s.name == scenario_id
    assert s.bounds == bounds
    assert s.start == start
    assert {g.name: g.position for g in s.goals} == goals
    assert s.goal_names == tuple(goals)  # file order is G1, G2, ...
    assert (s.true_goal, s.decoy_goal) == (true_goal, decoy_goal)
    assert [(o.name, o.motive, box_of(o)) for o in s.observers] == observers
    assert s.strategy == strategy
    assert s.description


@pytest.mark.parametrize("scenario_id", sorted(PAPER_SCENARIOS))
def test_a_shipped_scenario_uses_the_paper_settings(scenario_id: str) -> None:
    s = load(scenario_id)
    p = s.planner
    assert (p.waypoints, p.iterations, p.rollouts, p.temperature, p.noise_divisor,
            p.weighting, p.normalize, p.seed) == (40, 1000, 100, 0.1, 10000.0, "softmax",
                                                  "count", 0)
    assert (s.robot.max_velocity, s.robot.max_acceleration, s.robot.max_jerk) == (
        (1.0, 1.0), (2.0, 2.0), (10.0, 10.0))


def test_the_shipped_scenarios_list_through_the_command_line(run_cli) -> None:
    status, out, err = run_cli("scenarios")
    assert (status, err) == (0, "")
    assert [line.split()[0] for line in out.splitlines()] == sorted([*PAPER_SCENARIOS, *WORLD,
                                                                   *MOVING, *DEMO, *TEAMS])


def test_omitted_planner_and_robot_sections_give_the_paper_defaults(base_toml: str) -> None:
    text = without_section(without_section(base_toml, "[planner]"), "[robot]")
    assert "[planner]" not in text and "[robot]" not in text
    s = loads(text)
    p = s.planner
    # docs/method.md section 6: N = 40, 1000 iterations, K = 100, lambda = 0.1, noise_divisor
    # 10000, softmax, count
    assert (p.waypoints, p.iterations, p.rollouts, p.temperature, p.noise_divisor,
            p.weighting, p.normalize, p.seed, p.tolerance) == (40, 1000, 100, 0.1, 10000.0,
                                                               "softmax", "count", 0, 0.0)
    # docs/method.md section 11: 1 m/s, 2 m/s^2, 10 m/s^3 per axis
    assert (s.robot.max_velocity, s.robot.max_acceleration, s.robot.max_jerk) == (
        (1.0, 1.0), (2.0, 2.0), (10.0, 10.0))


def test_an_empty_planner_table_gives_the_defaults_and_a_partial_one_overrides(
        base_toml: str, edited) -> None:
    text = without_section(base_toml, "[planner]")
    empty = loads(text + "\n[planner]\n")
    assert (empty.planner.waypoints, empty.planner.rollouts) == (40, 100)
    partial = loads(text + "\n[planner]\nrollouts = 7\ntolerance = 0.001\n")
    assert (partial.planner.waypoints, partial.planner.rollouts,
            partial.planner.tolerance) == (40, 7, 0.001)
    robot = loads(edited(("max_jerk = [10.0, 10.0]\n", "")))
    assert robot.robot.max_jerk == (10.0, 10.0)


def test_the_base_scenario_loads_with_every_field(base_toml: str) -> None:
    s = loads(base_toml)
    assert s.name == "base"
    assert s.goal_names == ("G1", "G2", "G3")
    assert (s.true_index, s.decoy_index) == (2, 0)
    np.testing.assert_array_equal(s.goal_position, [4.0, -4.0])
    np.testing.assert_array_equal(s.goal_positions, [[4, 4], [4, 0], [4, -4]])
    assert [o.positive for o in s.observers] == [True, False]
    assert s.observers[1].region == ((-1.0, -4.0), (3.0, -4.0), (3.0, 4.0), (-1.0, 4.0))
    assert isinstance(s, Scenario)


def test_integers_are_accepted_where_numbers_are_expected(edited) -> None:
    s = loads(edited(("start = [-6.0, 0.0]", "start = [-6, 0]"),
                     ("motive = 1.0", "motive = 1"),
                     ("temperature = 0.1", "temperature = 1")))
    assert s.start == (-6.0, 0.0) and isinstance(s.start[0], float)
    assert s.observers[0].motive == 1.0 and isinstance(s.observers[0].motive, float)
    assert s.planner.temperature == 1.0


def test_a_motive_at_either_end_of_its_range_loads(edited) -> None:
    s = loads(edited(("motive = 1.0", "motive = -1.0"), ("motive = -1.0\nregion",
                                                          "motive = 1.0\nregion")))
    assert [o.motive for o in s.observers] == [-1.0, 1.0]
    zero = loads(edited(("motive = 1.0", "motive = 0.0")))
    assert zero.observers[0].positive  # docs/method.md section 1: M_o >= 0 is positive


@pytest.mark.parametrize("closing", [False, True], ids=["open", "closed"])
def test_a_polygon_region_loads_with_or_without_the_closing_vertex(edited, closing: bool) -> None:
    ring = "[[-1.0, -4.0], [3.0, -4.0], [1.0, 0.0], [3.0, 4.0], [-1.0, 4.0]"
    ring += ", [-1.0, -4.0]]" if closing else "]"
    s = loads(edited(("region = [[-1.0, -4.0], [3.0, -4.0], [3.0, 4.0], [-1.0, 4.0]]",
                      f"region = {ring}")))
    assert s.observers[1].region == ((-1.0, -4.0), (3.0, -4.0), (1.0, 0.0), (3.0, 4.0),
                                     (-1.0, 4.0))
    assert s.observers[1].region_array.shape == (5, 2)


def test_a_clockwise_region_loads_as_given(edited) -> None:
    s = loads(edited(("region = [[-1.0, -4.0], [3.0, -4.0], [3.0, 4.0], [-1.0, 4.0]]",
                      "region = [[-1.0, -4.0], [-1.0, 4.0], [3.0, 4.0], [3.0, -4.0]]")))
    assert s.observers[1].region == ((-1.0, -4.0), (-1.0, 4.0), (3.0, 4.0), (3.0, -4.0))


def test_a_box_becomes_its_four_corners(base_toml: str) -> None:
    green = loads(base_toml).observers[0]
    assert green.region == ((-3.0, -5.0), (1.0, -5.0), (1.0, 5.0), (-3.0, 5.0))


def test_priors_default_to_uniform_and_normalise(base_toml: str, edited) -> None:
    uniform = loads(base_toml)
    np.testing.assert_allclose(uniform.log_prior, np.log([1 / 3] * 3))
    assert [g.prior for g in uniform.goals] == [1.0, 1.0, 1.0]
    weighted = loads(edited(("position = [4.0, 4.0]", "position = [4.0, 4.0]\nprior = 2")))
    assert [g.prior for g in weighted.goals] == [2.0, 1.0, 1.0]
    np.testing.assert_allclose(weighted.log_prior, np.log([0.5, 0.25, 0.25]))
    assert math.isclose(float(np.exp(weighted.log_prior).sum()), 1.0)


def test_loading_by_path_equals_loading_by_id(tmp_path: Path) -> None:
    for scenario_id in ("fig4-decoy", "fig5-decoy"):
        by_id = load(scenario_id)
        path = tmp_path / f"{scenario_id}.toml"
        path.write_text(scenario_file.shipped_text(scenario_id), encoding="utf-8")
        assert load(path) == by_id
        assert load(str(path)) == by_id


def test_a_file_in_the_current_folder_wins_over_a_shipped_id(workdir: Path, edited) -> None:
    (workdir / "fig3a").write_text(edited(('name = "base"', 'name = "mine"')), encoding="utf-8")
    assert load("fig3a").name == "mine"


def test_a_utf8_byte_order_mark_is_accepted(workdir: Path, base_toml: str) -> None:
    (workdir / "bom.toml").write_bytes(b"\xef\xbb\xbf" + base_toml.encode("utf-8"))
    assert load("bom.toml") == loads(base_toml)


def test_validate_accepts_a_good_file(run_cli, scenario_file) -> None:
    status, out, err = run_cli("validate", scenario_file())
    assert (status, out, err) == (0, "s.toml: ok (3 goals, 2 observers, strategy decoy)\n", "")


@pytest.mark.parametrize("box, full", [
    ("[-8.0, -6.0, 8.0, 6.0]", True),       # exactly E
    ("[-9.0, -7.0, 9.0, 7.0]", True),       # beyond E
    ("[-8.0, -6.0, 8.0, 5.9]", False),      # a strip of E unseen
    ("[-3.0, -5.0, 1.0, 5.0]", False),
])
def test_full_observability_means_the_region_covers_all_of_e(edited, box: str,
                                                             full: bool) -> None:
    s = loads(edited(("box = [-3.0, -5.0, 1.0, 5.0]", f"box = {box}")))
    assert sees_everything(s.observers[0], s.bounds) is full
    assert sees_everything(s.observers[1], s.bounds) is False


def test_full_observability_of_a_polygon_region(edited) -> None:
    big = "region = [[-20.0, -7.0], [20.0, -7.0], [0.0, 40.0]]"  # a triangle around E
    s = loads(edited(("region = [[-1.0, -4.0], [3.0, -4.0], [3.0, 4.0], [-1.0, 4.0]]", big)))
    assert sees_everything(s.observers[1], s.bounds) is True


def test_the_shipped_full_observability_scenarios() -> None:
    for scenario_id in ("fig1-legible", "fig1-decoy", "fig5-decoy"):
        s = load(scenario_id)
        assert sees_everything(s.observers[0], s.bounds), scenario_id
    for scenario_id in ("fig3a", "fig4-decoy", "fig6a"):
        s = load(scenario_id)
        assert not any(sees_everything(o, s.bounds) for o in s.observers), scenario_id


def test_values_at_the_hard_caps_load(edited) -> None:
    s = loads(edited(("waypoints = 40", "waypoints = 1000"), ("rollouts = 100", "rollouts = 5000"),
                     ("iterations = 1000", "iterations = 1000000")))
    assert (s.planner.waypoints, s.planner.rollouts, s.planner.iterations) == (1000, 5000,
                                                                               1_000_000)
    far = loads(edited(("bounds = [-8.0, -6.0, 8.0, 6.0]", "bounds = [-1e9, -6.0, 1e9, 6.0]")))
    assert far.bounds[0] == -1e9
    assert loads(edited(("waypoints = 40", "waypoints = 3"))).planner.waypoints == 3


def test_the_records_are_frozen(base_toml: str) -> None:
    s = loads(base_toml)
    with pytest.raises(AttributeError):
        s.name = "other"  # type: ignore[misc]
    with pytest.raises(AttributeError):
        s.observers[0].motive = 0.5  # type: ignore[misc]
