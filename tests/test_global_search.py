"""The global search that seeds the direct planner (planning/global_search.py): on worlds of
the hide-behind-wall kind where only a detour out of the sensor's range and through the wall's
shadow stays unseen, every local start is seen and the direct plan (auto) is not; mirrored,
rotated, with the shadow on either side."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from worlds import moved_bounds, rigid_motion

from dubious_sim.observers import scores
from dubious_sim.planning import direct, global_search
from dubious_sim.world.scenario import (
    Goal,
    Observer,
    Obstacle,
    PlannerSettings,
    Scenario,
    Sensor,
)


def hidden_world(*, side: float = 1.0) -> Scenario:
    """A -1 guard 4 m off the straight route, seeing all round within 7.5 m but not through a
    wall between it and the route: the route is seen near the wall's ends, and the only unseen
    way dips away from the guard out of its range, behind the wall's shadow. The decoy lies on
    the guard's side, the sensor's heading points away from the route: the direct planner's
    detours (towards a decoy, half a range ahead of a sensor) are all seen. `side` -1 puts
    the guard and wall on the other side."""
    return Scenario(
        name="hidden", bounds=(-8.0, -6.0, 8.0, 6.0), start=(-6.5, 0.0),
        goals=(Goal("G1", (6.5, 4.0 * side)), Goal("G2", (6.5, 0.0))), true_goal="G2",
        decoy_goal="G1", strategy="auto",
        observers=(Observer("guard", -1.0, sensor=Sensor(
            position=(0.0, 4.0 * side), heading_deg=90.0 * side, fov_deg=360.0, range=7.5)),),
        obstacles=(Obstacle("wall", tuple((x, y * side) for x, y in (
            (-2.5, 0.6), (2.5, 0.6), (2.5, 1.0), (-2.5, 1.0)))),),
        planner=PlannerSettings(method="direct"))


def moved(s: Scenario, angle: float, mirror: bool) -> Scenario:
    """The scenario under a rotation (and mirror image), then a shift."""
    f = rigid_motion(angle, np.array([3.0, -2.0]), mirror)
    sign = -1.0 if mirror else 1.0
    sensor = s.observers[0].sensor
    assert sensor is not None
    heading = np.degrees(angle) + (180.0 - sensor.heading_deg if mirror else sensor.heading_deg)
    return dataclasses.replace(
        s, bounds=moved_bounds(s.bounds, f), start=f(s.start),
        goals=tuple(dataclasses.replace(g, position=f(g.position)) for g in s.goals),
        observers=(dataclasses.replace(s.observers[0], sensor=dataclasses.replace(
            sensor, position=f(sensor.position), heading_deg=float(heading % 360.0))),),
        obstacles=tuple(dataclasses.replace(o, polygon=tuple(f(p) for p in o.polygon)[::int(
            sign)]) for o in s.obstacles))


WORLDS = {
    "shadow above": hidden_world(),
    "shadow below": hidden_world(side=-1.0),
    "mirrored": moved(hidden_world(), 0.0, True),
    "rotated 90": moved(hidden_world(), np.pi / 2, False),
    "rotated 210, below": moved(hidden_world(side=-1.0), np.radians(210.0), False),
}


def seen_steps(s: Scenario, path: np.ndarray) -> int:
    return int(scores.evaluate(s, path).scores.visible_steps[0])


@pytest.mark.slow
@pytest.mark.parametrize("name", list(WORLDS))
def test_the_direct_plan_is_unseen_where_only_a_global_route_is(name):
    s = WORLDS[name]
    shortest = direct.starting_paths(s)[0][1]
    # Every local start and first-generation detour is seen: the local search alone is not
    # enough here (it ends seen on about 25 of 40 waypoints, J about 0.7).
    local = [p for _, p in direct.starting_paths(s)] + direct.detours(s)
    assert all(seen_steps(s, p) > 0 for p in local)
    routes = global_search.routes(s)
    assert [r.label for r in routes] == ["global:hide"]
    found = direct.optimise(s, existing={"shortest": shortest})
    assert seen_steps(s, found.path) == 0  # an unseen path exists: this one
    assert found.objective == 1.0 and found.length_ratio <= s.planner.max_length_ratio


def test_routes_keep_to_the_budget_and_run_from_s_to_g_r():
    s = WORLDS["shadow above"]
    for route in global_search.routes(s):
        assert route.waypoints.shape == (s.planner.waypoints, 2)
        assert np.array_equal(route.waypoints[0], s.start)
        assert np.array_equal(route.waypoints[-1], s.goal_position)
        ratio = float(scores.evaluate(s, route.waypoints).length_ratio)
        assert ratio <= global_search.BUDGET_SHARE * s.planner.max_length_ratio + 1e-9


def test_a_friend_route_passes_through_the_friends_view():
    s = WORLDS["shadow above"]
    friend = Observer("ally", 1.0, region=((-1.0, -5.0), (1.0, -5.0), (1.0, -4.0), (-1.0, -4.0)))
    with_friend = dataclasses.replace(s, observers=(*s.observers, friend))
    routes = {r.label: r for r in global_search.routes(with_friend)}
    assert set(routes) == {"global:hide", "global:friend:ally"}
    seen = scores.evaluate(with_friend, routes["global:friend:ally"].waypoints).scores
    assert seen.visible_steps[1] > 0
