"""The direct planner's three rules on the paper scenarios and on moved copies of one, its
determinism, its length budget, its hooks and its fallback (planning/direct.py).

Planning every paper scenario's existing paths (DUBIOUS for every strategy and decoy, and the
baselines) and its direct plan takes about half a minute; it is done once for the module.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_scores import transform
from worlds import rotation

from dubious_sim.execution import timing, tracking
from dubious_sim.experiments import reproduction
from dubious_sim.observers import scores
from dubious_sim.planning import direct, planner, protocol, registry
from dubious_sim.planning.problem import Problem
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

RULE_3 = 0.05
"""Largest gap allowed between the executed and the planned objective."""

# fig5-decoy: no robust path beats DUBIOUS-decoy's planned objective (0.565), which its waypoint
# spacing inflates (executed it gives about 0.44): the planner keeps it (rule 1), and that path
# fails rule 3. Pinned so a change shows; the notes and the report say so.
KEPT_EXISTING = {"fig5-decoy"}


def objective_alone(s: Scenario) -> Scenario:
    """The scenario with `require_outcomes` off: the rules below are those of the objective
    alone (tests/test_outcomes.py tests the outcome constraints)."""
    return dataclasses.replace(s, planner=dataclasses.replace(s.planner,
                                                              require_outcomes=False))


@pytest.fixture(scope="module")
def planned() -> dict[str, tuple[Scenario, dict[str, np.ndarray], direct.DirectResult]]:
    out = {}
    for scenario_id in reproduction.SCENARIOS:
        s = objective_alone(scenario_file.load(scenario_id))
        existing = direct.existing_paths(s)
        out[scenario_id] = (s, existing, direct.optimise(s, existing=existing))
    return out


def executed_objective(s: Scenario, waypoints: np.ndarray) -> float:
    """The strategy's objective of the simulated trajectory at N uniform times."""
    trajectory = timing.time_parameterize(waypoints, s.robot)
    log = tracking.track(tracking.build_model(s), trajectory)
    e = scores.executed_evaluation(s, log.time, log.executed, n_waypoints=len(waypoints))
    return float(e.objectives.of_strategy(s.strategy))


def test_existing_paths_are_every_dubious_plan_and_baseline():
    s = scenario_file.load("fig4-decoy")
    labels = set(direct.existing_paths(dataclasses.replace(
        s, planner=dataclasses.replace(s.planner, iterations=2))))
    assert labels == {"dubious-decoy-G1", "dubious-decoy-G2", "dubious-ambiguous-G1",
                      "dubious-ambiguous-G2", "straight", "max-legible", "max-decoy"}


@pytest.mark.slow
@pytest.mark.parametrize("scenario_id", reproduction.SCENARIOS)
def test_rule_1_never_below_an_existing_path_within_the_budget(planned, scenario_id):
    s, existing, found = planned[scenario_id]
    assert {p.label for p in found.existing} == set(existing)
    best = max(p.objective for p in found.existing if p.feasible)
    assert found.objective >= best
    # The objective is the one evaluate reports for the strategy.
    e = scores.evaluate(s, found.path)
    assert found.objective == float(e.objectives.of_strategy(s.strategy))
    assert found.objective_name == {"decoy": "J_decoy", "ambiguous": "J_ambiguous"}[s.strategy]
    expected = direct.Status.KEPT_EXISTING if scenario_id in KEPT_EXISTING \
        else direct.Status.IMPROVED
    assert found.status is expected


@pytest.mark.slow
@pytest.mark.parametrize("scenario_id", reproduction.SCENARIOS)
def test_paths_keep_their_endpoints_the_bounds_and_the_budget(planned, scenario_id):
    s, _, found = planned[scenario_id]
    path = found.path
    assert path.shape == (s.planner.waypoints, 2)
    assert np.array_equal(path[0], s.start) and np.array_equal(path[-1], s.goal_position)
    assert np.all(path >= np.array(s.bounds[:2])) and np.all(path <= np.array(s.bounds[2:]))
    assert found.length_ratio <= s.planner.max_length_ratio
    assert found.length_ratio == pytest.approx(float(scores.evaluate(s, path).length_ratio))


@pytest.mark.slow
def test_at_least_seven_paper_scenarios_gain_two_hundredths(planned):
    gains = {k: found.objective - max(p.objective for p in found.existing if p.feasible)
             for k, (_, _, found) in planned.items()}
    assert sum(g >= 0.02 for g in gains.values()) >= 7, gains


@pytest.mark.slow
@pytest.mark.parametrize("scenario_id", sorted(set(reproduction.SCENARIOS) - KEPT_EXISTING))
def test_rule_3_the_gain_survives_execution(planned, scenario_id):
    """ruckig and MuJoCo, then N uniform time samples of the executed trajectory."""
    s, _, found = planned[scenario_id]
    assert found.robustness <= direct.ROBUSTNESS
    assert executed_objective(s, found.path) == pytest.approx(found.objective, abs=RULE_3)


@pytest.mark.slow
def test_the_kept_existing_path_reports_how_fragile_it_is(planned):
    for scenario_id in KEPT_EXISTING:
        s, _, found = planned[scenario_id]
        assert found.source in {p.label for p in found.existing}
        assert found.robustness > direct.ROBUSTNESS  # flagged: rule 3 does not hold for it
        gap = abs(executed_objective(s, found.path) - found.objective)
        assert gap > RULE_3


@pytest.mark.slow
def test_rule_2_the_same_seed_gives_the_same_path_and_another_seed_another(planned):
    s, existing, found = planned["fig4-decoy"]
    again = direct.optimise(s, existing=existing)
    assert np.array_equal(again.path, found.path)
    assert np.array_equal(again.trace, found.trace)
    other = direct.optimise(dataclasses.replace(
        s, planner=dataclasses.replace(s.planner, seed=1)), existing=existing)
    assert not np.array_equal(other.path, found.path)


@pytest.mark.slow
@pytest.mark.parametrize(("angle", "shift"), [(np.pi / 2, (0.0, 0.0)), (np.pi, (30.0, -20.0)),
                                              (3 * np.pi / 2, (-500.0, 250.0))])
def test_rotated_and_translated_copies_plan_the_same_path_moved(planned, angle, shift):
    """Rotations by quarter turns keep E an axis-aligned rectangle: the same problem. The
    search runs in the straight line's frame, so it is the same search."""
    s, existing, found = planned["fig4-decoy"]
    moved = transform(s, angle, shift, False, list(range(len(s.goals))))
    rot = rotation(angle, False)
    again = direct.optimise(moved, existing={k: p @ rot.T + shift for k, p in existing.items()})
    np.testing.assert_allclose(again.path, found.path @ rot.T + shift, atol=1e-9)
    assert again.objective == pytest.approx(found.objective, abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("scenario_id", ["fig4-decoy", "fig6b"])
def test_a_mirrored_copy_keeps_the_rules(planned, scenario_id):
    """A mirror image flips the frame's handedness: another search, the same rules."""
    s, existing, found = planned[scenario_id]
    moved = transform(s, 0.0, (5.0, 0.0), True, list(range(len(s.goals))))
    rot = rotation(0.0, True)
    mirrored = direct.optimise(moved, existing={k: p @ rot.T + (5.0, 0.0)
                                                for k, p in existing.items()})
    best = max(p.objective for p in mirrored.existing if p.feasible)
    assert mirrored.objective >= best
    assert mirrored.length_ratio <= moved.planner.max_length_ratio
    assert executed_objective(moved, mirrored.path) == pytest.approx(mirrored.objective,
                                                                     abs=RULE_3)
    # Another random search: fig4-decoy's two searches from the global routes end 0.055 apart
    # (0.914 mirrored, 0.859), both above every existing path.
    assert mirrored.objective == pytest.approx(found.objective, abs=0.06)


@pytest.mark.slow
def test_a_tighter_budget_is_kept(planned):
    s, existing, _ = planned["fig4-decoy"]
    tight = dataclasses.replace(s, planner=dataclasses.replace(s.planner, max_length_ratio=1.1))
    found = direct.optimise(tight, existing=existing)
    assert found.length_ratio <= 1.1
    assert all(p.feasible == (p.length_ratio <= 1.1) for p in found.existing)
    assert found.objective >= max(p.objective for p in found.existing if p.feasible)


@pytest.mark.slow
def test_the_violation_hook_constrains_the_path(planned):
    """A stand-in for collision with obstacles: keep below y = 1 (the straight line does)."""
    s, existing, _ = planned["fig4-decoy"]

    def above(paths: np.ndarray) -> np.ndarray:
        return np.maximum(paths[..., 1] - 1.0, 0.0).sum(axis=-1)

    found = direct.optimise(s, existing=existing, violation=above)
    assert found.path[:, 1].max() <= 1.0
    assert all(p.feasible == (above(p.waypoints[None])[0] == 0) for p in found.existing)


@pytest.mark.slow
def test_extra_starts_seed_their_own_search_and_the_callback_sees_every_generation(planned):
    s, existing, found = planned["fig3a"]
    logs: list[direct.DirectLog] = []
    detour = planner.straight_line(s.start, s.goal_position, 40)
    detour[1:-1, 1] += 2.0 * np.sin(np.linspace(0, np.pi, 40))[1:-1]
    with_start = direct.optimise(s, existing=existing, starts=[detour], callback=logs.append)
    per_search = sum(g for _, g, _ in direct.LEVELS)
    assert [log.generation for log in logs] == list(range(1, 2 * per_search + 1))
    assert {log.control_points for log in logs} == {n for n, _, _ in direct.LEVELS}
    assert np.all(np.diff(with_start.trace[:per_search]) >= 0)  # the best never gets worse
    assert with_start.objective >= max(found.objective, logs[per_search - 1].best) - 1e-12


@pytest.mark.slow
def test_an_unbeaten_existing_path_is_returned(planned):
    """One generation cannot beat a full direct plan handed in as an existing path."""
    s, existing, found = planned["fig4-decoy"]
    quick = dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=1))
    kept = direct.optimise(quick, existing={**existing, "strong": found.path})
    assert kept.status is direct.Status.KEPT_EXISTING and kept.source == "strong"
    assert np.array_equal(kept.path, found.path)
    assert len(kept.trace) == 1


def test_the_registry_gives_the_direct_planner_by_its_method():
    s = scenario_file.load("fig3a")
    settings = dataclasses.replace(s.planner, method="direct", iterations=3)
    s = dataclasses.replace(s, planner=settings)
    found = protocol.plan_here(registry.planner_for(s.planner.method), Problem(s, "fig3a.toml"))
    assert found.label == "direct" and found.result is None
    assert found.waypoints.shape == (40, 2)
    assert np.array_equal(found.waypoints, found.details.path)
    assert np.array_equal(found.waypoints, direct.optimise(s).path)  # the same search


@pytest.mark.slow
def test_auto_maximises_j_itself(planned):
    s, existing, _ = planned["fig6b"]
    auto = dataclasses.replace(s, strategy="auto")
    found = direct.optimise(auto, existing=existing)
    assert found.objective_name == "J"
    assert found.objective == float(scores.evaluate(auto, found.path).objective)
    assert found.objective >= max(p.objective for p in found.existing if p.feasible) + 0.02
    assert executed_objective(auto, found.path) == pytest.approx(found.objective, abs=RULE_3)


def quick(scenario_id: str, **settings) -> Scenario:
    s = scenario_file.load(scenario_id)
    return dataclasses.replace(s, planner=dataclasses.replace(s.planner, **settings))


@pytest.mark.parametrize("strategy", ["decoy", "auto"])
def test_the_dubious_plan_among_the_existing_ones_is_the_one_dubious_makes(strategy):
    """`run` shows and compares the existing DUBIOUS path of the scenario's strategy instead
    of planning it again: bit for bit the same path, and for auto the same winner."""
    s = dataclasses.replace(quick("fig4-decoy", iterations=60), strategy=strategy)
    plans = direct.existing_plans(s)
    found = direct.dubious_of(s, plans)
    again = planner.plan(s)
    assert np.array_equal(found.waypoints, again.waypoints)
    assert (found.strategy, found.decoy_goal) == (again.strategy, again.decoy_goal)
    assert found.candidates == again.candidates
    assert set(planner.planned_baselines(s)) < set(plans)
    for label, p in planner.planned_baselines(s).items():
        assert np.array_equal(plans[label].waypoints, p.waypoints)


def test_the_existing_paths_split_into_parts_are_the_same_paths():
    s = quick("fig4-decoy", iterations=30)
    whole = direct.existing_plans(s)
    parts = [direct.existing_plans(s, part=(k, 3)) for k in range(3)]
    assert sorted(k for p in parts for k in p) == sorted(whole)
    for p in parts:
        for label, plan in p.items():
            assert np.array_equal(plan.waypoints, whole[label].waypoints)
    assert list(whole) == direct.existing_labels(s)


def test_the_plan_made_with_helper_processes_is_the_one_made_in_process():
    """Rule 2 across processes: the existing paths planned by helpers meanwhile (as `plan`
    and `run` do) give the same plan, bit for bit, as planning them here first."""
    from dubious_sim import background

    s = quick("fig3a", iterations=40)
    made, existing, _ = background.planned(registry.planner_for("direct"), Problem(s, "s"))
    parallel = made.details
    serial = direct.optimise(s)
    assert np.array_equal(parallel.path, serial.path)
    assert np.array_equal(parallel.trace, serial.trace)
    assert [p.label for p in parallel.existing] == [p.label for p in serial.existing]
    assert list(existing) == direct.existing_labels(s)


def test_the_first_run_order_of_the_helpers_gives_the_same_paths(monkeypatch):
    """On a first run (STOMP not compiled in this process) the helpers take turns: the second
    compiles the scoring kernels, the first waits for it and then plans, the second waits for
    the first's first plan. The same existing paths, bit for bit; nobody left waiting."""
    import multiprocessing

    from dubious_sim import background

    s = quick("fig3a", iterations=40)
    serial = direct.existing_plans(s)
    assert background.stomp_compiled()  # compiled here now; a fresh process has not
    monkeypatch.setattr(background, "stomp_compiled", lambda: False)
    events: list = []
    fork = multiprocessing.get_context("fork")

    class Context:  # the fork context, keeping the events it makes
        def __getattr__(self, name):
            return getattr(fork, name)

        def Event(self):
            events.append(fork.Event())
            return events[-1]

    monkeypatch.setattr(background.multiprocessing, "get_context", lambda method: Context()
                        if method == "fork" else multiprocessing.get_context(method))
    with background.existing_in_background(s, direct.existing_jobs(s)) as helpers:
        found = helpers.existing()
    assert len(events) == 2 and all(e.is_set() for e in events)  # scored, first plan made
    assert list(found) == list(serial)
    for label, plan in found.items():
        assert np.array_equal(plan.waypoints, serial[label].waypoints)


@pytest.mark.slow
def test_the_search_does_not_depend_on_the_existing_paths(planned):
    s, existing, found = planned["fig6a"]
    fewer = {k: v for k, v in existing.items() if not k.startswith("dubious-")}
    other = direct.optimise(s, existing=fewer)
    assert np.array_equal(other.trace, found.trace)
    assert np.array_equal(other.path, found.path)  # improved: the search's own path both times
    assert found.status is direct.Status.IMPROVED


@pytest.mark.parametrize("scenario_id", ["fig4-decoy", "fig5-decoy", "decoy-fork"])
def test_the_detours_run_from_s_to_g_r_within_the_budget(scenario_id):
    s = scenario_file.load(scenario_id)
    detours = direct.detours(s)
    regions = sum(o.sensor is None for o in s.observers)  # its middle and past either side
    assert len(detours) == len(s.observers) + 2 * regions + len(s.goals) - 1
    for path in detours:
        assert path.shape == (s.planner.waypoints, 2)
        assert np.array_equal(path[0], s.start) and np.array_equal(path[-1], s.goal_position)
        ratio = float(scores.evaluate(s, path).length_ratio)
        assert ratio <= direct.VIA_BUDGET * s.planner.max_length_ratio + 1e-9
