"""The shipped world scenarios: valid, planned collision-free, executed without contact, and
their claims (the second table of `reproduce`) pinned as they stand.

Scenarios with sensor observers need the visibility stage's sensor model; where it is not
there yet they are reported as not run (and their tests skip, saying why).
"""

from __future__ import annotations

import numpy as np
import pytest

from dubious_sim.execution import timing, tracking
from dubious_sim.experiments import reproduction
from dubious_sim.planning import planner
from dubious_sim.world import free_space, precomputed, scenario_file

EXPECTED = {
    ("hide-behind-wall", "every path keeps r + 0.015 m from the obstacles (collision-free "
     "with the execution margin)"): True,
    ("hide-behind-wall", "DUBIOUS (auto) passes behind the wall and is never seen: J = 1"): True,
    ("hide-behind-wall", "the shortest path is seen by the guard: J < 1"): True,
    ("hide-behind-wall", "DUBIOUS (auto, here ambiguous) has the highest J of all paths"): True,
    ("guarded-doorway", "every path keeps r + 0.015 m from the obstacles (collision-free "
     "with the execution margin)"): True,
    ("guarded-doorway", "DUBIOUS-decoy raises the -1 guard's illeg_decoy above the shortest "
     "path's"): True,
    ("guarded-doorway", "DUBIOUS-decoy lowers the guard's legibility below the shortest "
     "path's"): True,
    # The per-waypoint proxy costs the +1 ally more than it gains on the guard: J 0.992 against
    # the shortest path's 1.006 (seed 0). Reported, not tuned: the direct method's case.
    ("guarded-doorway", "DUBIOUS (decoy, here decoy) has the highest J of all paths"): False,
    ("warehouse", "every path keeps r + 0.015 m from the obstacles (collision-free with the "
     "execution margin)"): True,
    ("warehouse", "goal inference by path length: on the shortest path the +1 supervisor ends "
     "believing the true goal, where straight-line inference points it at another aisle"): True,
    ("warehouse", "in the true goal's aisle the -1 rival is surer of it by path length than by "
     "straight line (shortest path)"): True,
    # 0.825 against max-legible's 0.844 and the shortest path's 0.829 (seed 0).
    ("warehouse", "DUBIOUS (auto, here decoy) has the highest J of all paths"): False,
}


@pytest.fixture(scope="module")
def world():
    return reproduction.run_world()


@pytest.mark.parametrize("scenario_id", reproduction.WORLD_SCENARIOS)
def test_world_scenarios_ship_with_obstacles_and_a_description(scenario_id):
    s = scenario_file.load(scenario_id)
    assert s.obstacles and s.description
    assert scenario_id in scenario_file.shipped_ids()
    # Start and goals in free space, and a collision-free way from S to G_R.
    space = precomputed.of(s).space
    points = np.vstack([s.start, s.goal_positions])
    assert np.all(free_space.clearances(space, points) >= s.robot.radius)


@pytest.mark.slow
def test_every_claim_has_its_expected_status(world):
    experiments = world
    found = {(c.figure, c.text): c for c in reproduction.world_claims(experiments)}
    assert {e.scenario.name for e in experiments} == set(reproduction.WORLD_SCENARIOS)
    assert set(found) == set(EXPECTED)
    wrong = [f"{k[0]}: {k[1]}: holds={found[k].holds} ({found[k].detail})"
             for k, v in EXPECTED.items() if found[k].holds != v]
    assert not wrong, "\n".join(wrong)


def test_the_world_table_lists_every_path_and_claim(world):
    experiments = world
    found = reproduction.world_claims(experiments)
    text = reproduction.world_table_markdown(experiments, found)
    rows = [line for line in text.splitlines() if line.startswith("| ")
            and not line.startswith(("| scenario", "|---"))]
    n_rows = sum(len(e.scenario.observers) * len(e.plans) for e in experiments)
    assert len(rows) == n_rows + len(found)
    assert f"{sum(c.holds for c in found)} of {len(found)} hold" in text
    data = reproduction.world_table_json(experiments, found)
    assert len(data["rows"]) == n_rows
    assert all(r["clearance_m"] >= free_space.EXECUTION_MARGIN - 1e-12 for r in data["rows"])


@pytest.mark.parametrize("scenario_id", reproduction.WORLD_SCENARIOS)
def test_every_shipped_world_plan_executes_without_contact(scenario_id, world):
    experiments = world
    e = next(e for e in experiments if e.scenario.name == scenario_id)
    s = e.scenario
    model = tracking.build_model(s)
    assert set(e.plans) == {*planner.WORLD_BASELINES, "dubious"}
    for label, plan in e.plans.items():
        trajectory = timing.time_parameterize(plan.waypoints, s.robot)
        log = tracking.track(model, trajectory)
        summary = tracking.tracking_summary(log, trajectory, plan.waypoints, model=model,
                                            scenario=s)
        assert summary.contacts == 0, label
        assert summary.min_clearance_m is not None and summary.min_clearance_m > 0.0, label
