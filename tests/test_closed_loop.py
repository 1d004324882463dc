"""The closed loop (docs/method.md section 10) and its three building blocks: a simulation in
chunks, the planners' replans (fixed prefix, warm start, observer knowledge), and the loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dubious_sim.execution import closed_loop, execute, schedule, timing, tracking
from dubious_sim.observers import scores, visibility
from dubious_sim.planning import direct_replan, planner, registry
from dubious_sim.planning.problem import Problem
from dubious_sim.world import scenario_file

PERIOD = 1.0


def quick(scenario_id: str, iterations: int = 200):
    s = schedule.scheduled(scenario_file.load(scenario_id))
    return dataclasses.replace(s, planner=dataclasses.replace(s.planner,
                                                              iterations=iterations))


def loop_of(s, found, **options):
    """The closed loop of `found`, replanned by the planner that made it."""
    return closed_loop.run(Problem(s, f"{s.name}.toml"), found,
                           planner=registry.planner_for(found.label), period=PERIOD, **options)


@pytest.fixture(scope="module")
def ally():
    return quick("ally-alongside")


@pytest.fixture(scope="module")
def loop(ally):
    found = planner.plan(ally)
    events: list[closed_loop.LoopEvent] = []
    return found, loop_of(ally, found, callback=events.append), events


# --- a simulation in chunks ---------------------------------------------------------------


def test_a_simulation_in_chunks_is_the_simulation_in_one_go_bit_for_bit(ally):
    trajectory = timing.time_schedule(planner.initial_path(ally), ally.robot,
                                      schedule.step(ally))
    model = tracking.build_model(ally)
    whole = tracking.track(model, trajectory)
    state = tracking.initial_state(model, trajectory.waypoints[0])
    logs = []
    for until in (0.7, 0.7, 3.3331, 8.0):  # a repeated end gives an empty chunk
        log, state = tracking.simulate(model, trajectory, state, until=until)
        logs.append(log)
    log, _ = tracking.simulate(model, trajectory, state)
    joined = tracking.joined([*logs, log])
    for name in ("time", "reference", "executed", "executed_velocity", "effort"):
        np.testing.assert_array_equal(getattr(joined, name), getattr(whole, name))
    assert len(logs[1].time) == 0


def test_a_chunk_ends_before_the_first_sample_at_or_past_its_end(ally):
    trajectory = timing.time_schedule(planner.initial_path(ally), ally.robot,
                                      schedule.step(ally))
    model = tracking.build_model(ally)
    dt = model.opt.timestep
    log, state = tracking.simulate(model, trajectory, tracking.initial_state(
        model, trajectory.waypoints[0]), until=1.0011)
    assert log.time[-1] < 1.0011 <= state.step * dt
    assert state.step * dt - 1.0011 < dt


# --- the planners' replanning entry points ------------------------------------------------


def test_current_knowledge_holds_each_pose_from_the_planning_time_on(ally):
    t_p = 5.0
    known = planner.known_scenario(ally, t_p)
    times = np.linspace(0.0, 20.0, 81)
    true_pose = ally.observers[0].sensor.poses(times)
    known_pose = known.observers[0].sensor.poses(times)
    before, after = times <= t_p, times >= t_p
    for true, assumed in zip(true_pose, known_pose, strict=True):
        np.testing.assert_allclose(assumed[before], true[before], atol=1e-12)
        np.testing.assert_allclose(assumed[after], np.broadcast_to(
            true[after][0], assumed[after].shape), atol=1e-12)
    assert known.moving_observers  # held, but on the world's schedule
    full = dataclasses.replace(ally, observer_knowledge="full")
    assert planner.known_scenario(full, t_p) is full


def test_the_plan_of_a_moving_world_starts_paced_and_keeps_its_schedule(ally):
    path = planner.initial_path(ally)
    assert not np.allclose(np.diff(path, axis=0), (path[-1] - path[0]) / 39)  # not even
    dt = schedule.step(ally)
    found = planner.plan(ally)
    assert planner.schedule_feasible(found.waypoints, dt, ally.robot)
    still = scenario_file.load("fig4-decoy")  # without moving observers: the paper's start
    np.testing.assert_array_equal(planner.initial_path(still), planner.straight_line(
        still.start, still.goal_position, 40))


@pytest.mark.parametrize("method", ["dubious", "direct"])
def test_a_replan_keeps_the_prefix_and_the_goal_bit_for_bit_and_is_deterministic(ally, method):
    # Twice the default duration: room to move within the limits (a plan at the limits may
    # keep its warm start, docs/method.md section 10).
    roomy = dataclasses.replace(ally, duration=2 * ally.duration)
    found = planner.plan(roomy)
    m = 15
    known = planner.known_scenario(roomy, m * schedule.step(roomy))
    warm = found.waypoints.copy()
    warm[1:m + 1] += 0.01  # as if executed beside the plan

    def replanned(seed: int) -> np.ndarray:
        rng = np.random.default_rng([seed, m])
        if method == "direct":
            return direct_replan.replan(known, warm, fixed=m, rng=rng).path
        return planner.replan(known, warm, fixed=m, strategy="decoy", decoy_goal="G1",
                              iterations=50, rng=rng).waypoints

    first = replanned(0)
    np.testing.assert_array_equal(first[:m + 1], warm[:m + 1])
    np.testing.assert_array_equal(first[-1], warm[-1])
    np.testing.assert_array_equal(first, replanned(0))
    assert not np.array_equal(first[m + 1:-1], warm[m + 1:-1])
    assert planner.schedule_feasible(first, schedule.step(roomy), roomy.robot, junction=m)


def test_a_direct_replan_is_never_worse_than_its_warm_start(ally):
    found = planner.plan(ally)
    known = planner.known_scenario(ally, 3.0)
    for m in (5, 20, 30):
        done = direct_replan.replan(known, found.waypoints, fixed=m, rng=np.random.default_rng(m))
        warm = scores.evaluate(known, found.waypoints).objectives.of_strategy(ally.strategy)
        assert done.objective >= float(warm)


def test_a_replan_of_a_schedule_only_keeps_iterates_the_robot_can_drive(ally):
    found = planner.plan(ally)
    dt = schedule.step(ally)
    for m in (3, 18, 33):
        known = planner.known_scenario(ally, m * dt)
        done = planner.replan(known, found.waypoints, fixed=m, strategy="decoy",
                              decoy_goal="G1", iterations=100,
                              rng=np.random.default_rng(m))
        assert planner.schedule_feasible(done.waypoints, dt, ally.robot, junction=m)


# --- the loop ------------------------------------------------------------------------------


def test_the_loop_replans_on_the_waypoint_grid_and_reports_it(ally, loop):
    _, done, events = loop
    dt = schedule.step(ally)
    steps = closed_loop.replan_steps(PERIOD, dt, 40)
    assert steps == [3, 6, 9, 11, 14, 17, 19, 22, 25, 28, 30, 33, 36]
    assert [r.fixed for r in done.replans] == steps
    np.testing.assert_allclose([r.time for r in done.replans], np.array(steps) * dt)
    summary = done.summary
    assert summary.replans == len(steps)
    assert summary.replan_ms is not None
    assert set(summary.replan_ms) == {"median", "max"}
    assert 0 < summary.replan_ms["median"] <= summary.replan_ms["max"]
    assert [e.replan for e in events] == [*done.replans, None]
    np.testing.assert_array_equal(np.concatenate([e.chunk.time for e in events]), done.log.time)


def test_the_fixed_prefix_is_where_the_robot_was_at_the_waypoint_times(ally, loop):
    _, done, _ = loop
    dt = schedule.step(ally)
    for r in done.replans:
        times = np.arange(r.fixed + 1) * dt
        at = np.column_stack([np.interp(times, done.log.time, done.log.executed[:, k])
                              for k in range(2)])
        np.testing.assert_allclose(r.waypoints[:r.fixed + 1], at, atol=2e-5)
    np.testing.assert_array_equal(done.waypoints[-1], ally.goal_position)


def test_velocity_is_continuous_across_each_replan(ally, loop):
    """No stop: the new remainder starts in the reference's state at the replan time."""
    _, done, _ = loop
    eps = 1e-6
    for r in done.replans:
        before = np.stack(done.trajectory.sample(np.array([r.time - eps])))[:, 0]
        after = np.stack(done.trajectory.sample(np.array([r.time + eps])))[:, 0]
        np.testing.assert_allclose(after, before, atol=1e-4)  # position, velocity, acceleration
        assert np.linalg.norm(before[1]) > 0.2  # it was moving
    # The simulated robot too: no jump of the executed velocity at any sample.
    jumps = np.linalg.norm(np.diff(done.log.executed_velocity, axis=0), axis=1)
    assert jumps.max() < 2.0 * ally.robot.max_acceleration[0] * 0.002 * 2


def test_the_loop_keeps_the_limits_and_tracks_within_a_millimetre(ally, loop):
    _, done, _ = loop
    times, _, velocity, acceleration = done.trajectory.sample_uniform(5e-4)
    assert np.all(np.abs(velocity) <= np.array(ally.robot.max_velocity) * (1 + 1e-9) + 1e-12)
    assert np.all(np.abs(acceleration) <= np.array(ally.robot.max_acceleration) * (1 + 1e-9)
                  + 1e-12)
    jerk = np.diff(acceleration, axis=0) / np.diff(times)[:, None]
    assert np.all(np.abs(jerk) <= np.array(ally.robot.max_jerk) * (1 + 1e-6) + 1e-9)
    assert done.summary.max_error_m < 1e-3
    assert done.summary.max_deviation_m < 0.05


def test_the_loop_is_scored_against_the_observers_as_they_move(ally, loop):
    _, done, _ = loop
    again = scores.executed_evaluation(ally, done.log.time, done.log.executed, n_waypoints=40)
    assert done.summary.executed_objective == float(again.objective)
    uniform = np.linspace(0.0, done.log.time[-1], 40)
    np.testing.assert_array_equal(done.executed.visible[:, :], visibility.masks(
        ally, np.column_stack([np.interp(uniform, done.log.time, done.log.executed[:, k])
                               for k in range(2)]), times=uniform))


def test_the_same_input_gives_the_same_loop(ally, loop):
    found, done, _ = loop
    again = loop_of(ally, found)
    np.testing.assert_array_equal(again.waypoints, done.waypoints)
    np.testing.assert_array_equal(again.log.executed, done.log.executed)
    assert again.summary.executed_objective == done.summary.executed_objective


def test_the_open_loop_on_a_schedule_is_timed_on_it(ally):
    found = planner.plan(ally)
    opened = execute.execute(ally, found.waypoints)
    dt = schedule.step(ally)
    np.testing.assert_allclose(opened.trajectory.waypoint_times, np.arange(40) * dt,
                               atol=1e-6)
    assert opened.summary.replans == 0 and opened.summary.replan_ms is None
