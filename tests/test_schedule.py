"""The schedule (docs/method.md section 10): its duration and checks, timing on it from rest and
from any moving state, and splicing a replanned remainder into a reference."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dubious_sim.errors import InputError, ScenarioError
from dubious_sim.execution import schedule, timing
from dubious_sim.execution.speed_profile import _spline_from_state
from dubious_sim.planning import planner
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import RobotLimits

LIMITS = RobotLimits()


@pytest.fixture(scope="module")
def ally():
    return schedule.scheduled(scenario_file.load("ally-alongside"))


def within_limits(trajectory: timing.TimedTrajectory, limits: RobotLimits = LIMITS) -> None:
    times, _, velocity, acceleration = trajectory.sample_uniform(5e-4)
    assert np.all(np.abs(velocity) <= np.array(limits.max_velocity) * (1 + 1e-9) + 1e-12)
    assert np.all(np.abs(acceleration) <= np.array(limits.max_acceleration) * (1 + 1e-9) + 1e-12)
    jerk = np.diff(acceleration, axis=0) / np.diff(times)[:, None]
    assert np.all(np.abs(jerk) <= np.array(limits.max_jerk) * (1 + 1e-6) + 1e-9)


def test_the_default_duration_is_1_3_times_the_fastest_timing_of_the_initial_path():
    raw = scenario_file.load("ally-alongside")
    assert raw.duration is None
    s = schedule.scheduled(raw)
    line = planner.straight_line(s.start, s.goal_position, s.planner.waypoints)
    assert s.duration == pytest.approx(1.3 * timing.minimum_time(line, s.robot), rel=1e-12)
    assert schedule.step(s) == pytest.approx(s.duration / 39, rel=1e-12)
    still = scenario_file.load("fig4-decoy")  # no observer moves: nothing changes
    assert schedule.scheduled(still) is still


def test_a_duration_too_short_for_the_limits_names_task_duration():
    s = dataclasses.replace(scenario_file.load("ally-alongside"), duration=5.0)
    with pytest.raises(ScenarioError) as caught:
        schedule.scheduled(s, label="ally.toml")
    assert str(caught.value) == (
        "ally.toml: task.duration = 5: too short for the robot's limits: the initial path "
        "alone takes 11.11 s at its fastest; expected at least that (without task.duration: "
        "1.3 x that)")


def test_replan_periods_the_loop_cannot_keep_are_refused_naming_the_field(ally):
    dt = schedule.step(ally)
    schedule.check_replan_period(ally, dt, field="--replan")  # exactly one step is fine
    with pytest.raises(InputError, match=r"^--replan = 0.1: must be at least one waypoint "
                                         r"step, task\.duration / \(planner\.waypoints - 1\) = "
                                         r"0\.370271 s$"):
        schedule.check_replan_period(ally, 0.1, field="--replan")
    for bad in (0.0, -1.0, float("nan"), float("inf"), True):
        with pytest.raises(InputError, match=r"^s\.toml: task\.replan_period = .*: must be a "
                                             r"finite number of seconds > 0$"):
            schedule.check_replan_period(ally, bad, field="s.toml: task.replan_period")
    with pytest.raises(InputError, match=r"^--replan = 1: scenario fig4-decoy has no moving "
                                         r"observer"):
        schedule.check_replan_period(scenario_file.load("fig4-decoy"), 1.0, field="--replan")


def test_a_paced_path_keeps_its_schedule_exactly(ally):
    path = planner.initial_path(ally)  # paced: the robot can keep t_j = j dt from rest
    dt = schedule.step(ally)
    trajectory = timing.time_schedule(path, ally.robot, dt)
    np.testing.assert_allclose(trajectory.waypoint_times, np.arange(len(path)) * dt,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(trajectory.sample(trajectory.waypoint_times)[0], path,
                               atol=1e-6)
    within_limits(trajectory)


def test_evenly_spaced_waypoints_slip_at_the_ramps_and_stay_within_the_limits(ally):
    """Evenly spaced waypoints ask for full speed at once: the first and last segments take
    longer than dt (the plan slips), the others keep dt."""
    line = planner.straight_line(ally.start, ally.goal_position, 40)
    dt = schedule.step(ally)
    trajectory = timing.time_schedule(line, ally.robot, dt)
    steps = np.diff(trajectory.waypoint_times)
    assert steps[0] > 1.5 * dt and steps[-1] > 1.5 * dt
    np.testing.assert_allclose(steps[3:-3], dt, rtol=1e-9)
    within_limits(trajectory)


def test_a_schedule_too_short_for_the_limits_slips_within_the_limits(ally):
    path = planner.initial_path(ally)
    dt = 0.6 * schedule.step(ally)  # 0.78 x the fastest timing: too fast for the limits
    trajectory = timing.time_schedule(path, ally.robot, dt)
    assert trajectory.duration > 39 * dt * 1.05
    within_limits(trajectory)
    np.testing.assert_allclose(trajectory.sample(trajectory.waypoint_times)[0], path,
                               atol=1e-6)


def test_timing_from_a_moving_state_starts_in_that_state_without_a_stop(ally):
    path = planner.initial_path(ally)
    dt = schedule.step(ally)
    before = timing.time_schedule(path, ally.robot, dt)
    m = 12
    t_p = m * dt
    p, v, a = (x[0] for x in before.sample(np.array([t_p])))
    after = timing.time_schedule(path[m:], ally.robot, dt, state=np.stack([p, v, a]))
    start = np.stack([x[0] for x in after.sample(np.zeros(1))])
    np.testing.assert_allclose(start, np.stack([p, v, a]), atol=1e-9)
    assert np.linalg.norm(v) > 0.3  # moving: no stop at the replan
    np.testing.assert_allclose(np.diff(after.waypoint_times), dt, rtol=1e-6)
    within_limits(after)


def test_splicing_keeps_position_velocity_and_acceleration_continuous(ally):
    path = planner.initial_path(ally)
    dt = schedule.step(ally)
    before = timing.time_schedule(path, ally.robot, dt)
    t_p = 9 * dt
    state = np.stack([x[0] for x in before.sample(np.array([t_p]))])
    bent = path.copy()
    bent[10:-1] += np.sin(np.linspace(0, np.pi, 29))[:, None] * [0.0, 0.3]  # a replanned rest
    after = timing.time_schedule(bent[9:], ally.robot, dt, state=state)
    spliced = timing.spliced(before, t_p, after)
    eps = 1e-7
    left = np.stack(spliced.sample(np.array([t_p - eps])))[:, 0]
    right = np.stack(spliced.sample(np.array([t_p + eps])))[:, 0]
    np.testing.assert_allclose(left, right, atol=1e-5)
    np.testing.assert_allclose(spliced.sample(np.array([t_p - 1.0]))[0],
                               before.sample(np.array([t_p - 1.0]))[0], atol=0)
    np.testing.assert_allclose(spliced.sample(np.array([t_p + 1.0]))[0],
                               after.sample(np.array([1.0]))[0], atol=0)
    assert spliced.duration == pytest.approx(t_p + after.duration, rel=1e-12)
    within_limits(spliced)


def test_the_spline_from_a_state_is_a_c2_motion_through_the_waypoints_ending_at_rest():
    rng = np.random.default_rng(3)
    for n in (1, 2, 5, 20):
        points = np.cumsum(rng.uniform(0.1, 0.3, (n + 1, 2)), axis=0)
        h = rng.uniform(0.2, 0.5, n)
        v0, a0 = rng.normal(0, 0.5, 2), rng.normal(0, 0.5, 2)
        velocity, acceleration = _spline_from_state(points, h, v0, a0)
        np.testing.assert_array_equal(velocity[0], v0)
        np.testing.assert_array_equal(acceleration[0], a0)
        np.testing.assert_allclose(velocity[-1], 0.0, atol=1e-12)
        for i in range(1, n):  # each cubic piece, from its start state, lands on the next
            jerk = (acceleration[i + 1] - acceleration[i]) / h[i]
            end = points[i] + velocity[i] * h[i] + acceleration[i] * h[i]**2 / 2 \
                + jerk * h[i]**3 / 6
            np.testing.assert_allclose(end, points[i + 1], atol=1e-9)
            np.testing.assert_allclose(velocity[i] + acceleration[i] * h[i] + jerk * h[i]**2 / 2,
                                       velocity[i + 1], atol=1e-9)


def test_a_state_at_the_goal_comes_to_rest_there():
    goal = np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 2.0]])
    state = np.array([[1.0, 2.0], [0.3, -0.2], [0.0, 0.0]])
    trajectory = timing.time_schedule(goal, LIMITS, 0.3, state=state)
    position, velocity, _ = trajectory.sample(np.array([trajectory.duration]))
    np.testing.assert_allclose(position[0], [1.0, 2.0], atol=1e-9)
    np.testing.assert_allclose(velocity[0], 0.0, atol=1e-9)
    within_limits(trajectory)


def _schedule_cost_numpy(paths, dt, limits, junction, shares):
    """The schedule cost written out in numpy: what the compiled kernel must give, bit for
    bit."""
    vmax = shares[0] * np.asarray(limits.max_velocity, dtype=float)
    amax = shares[1] * np.asarray(limits.max_acceleration, dtype=float)
    out = np.zeros(paths.shape[:2])
    speed = np.abs(np.diff(paths, axis=1)) / dt
    excess = planner.SCHEDULE_SPEED_WEIGHT * np.maximum(speed - vmax, 0.0).sum(axis=-1) / 2
    out[:, 1:] += excess
    out[:, :-1] += excess
    rest = np.concatenate([paths, paths[:, -1:]], axis=1)
    accel = np.abs(rest[:, 2:] - 2 * rest[:, 1:-1] + rest[:, :-2]) / dt**2
    out[:, 1:] += planner.SCHEDULE_ACCELERATION_WEIGHT * np.maximum(accel - amax,
                                                                    0.0).sum(axis=-1)
    m = junction
    if 1 < m < paths.shape[1] - 1:
        q = paths[:, m - 2:m + 2]
        miss = q[:, 3] - 2.5 * q[:, 2] + 2.0 * q[:, 1] - 0.5 * q[:, 0]
        jerk = 6.0 * np.abs(miss) / dt**3
        jmax = shares[2] * np.asarray(limits.max_jerk, dtype=float)
        out[:, m + 1] += planner.SCHEDULE_ACCELERATION_WEIGHT * dt * np.maximum(
            jerk - jmax, 0.0).sum(axis=-1)
    return out


@pytest.mark.parametrize("junction", [0, 1, 5, 38])
def test_the_compiled_schedule_cost_is_numpys_bit_for_bit(junction) -> None:
    rng = np.random.default_rng(3)
    paths = np.cumsum(rng.normal(0.0, 0.3, (21, 40, 2)), axis=1)
    limits = RobotLimits()
    for shares in (planner.SCHEDULE_COST_SHARES, planner.SCHEDULE_FEASIBLE_SHARES):
        got = planner.schedule_cost(paths, 0.37, limits, junction=junction, shares=shares)
        want = _schedule_cost_numpy(paths, 0.37, limits, junction, shares)
        assert got.any() and np.array_equal(got, want)


def test_a_schedule_past_the_simulated_time_cap_names_task_duration(ally):
    """task.duration >= about 3e5 s made ruckig fail ("duration out of range", exit 1), and
    600-3e5 s advised raising the velocity; the fix a user needs is a shorter duration."""
    from dubious_sim.execution import tracking

    assert schedule.MAX_SIM_SECONDS == tracking.MAX_SIM_SECONDS
    schedule.check_simulated_time(dataclasses.replace(ally, duration=600.0), label="a.toml",
                                  given=True)
    with pytest.raises(InputError, match=r"^a\.toml: task\.duration = 400000: longer than the "
                       r"600 s cap on simulated time; expected a shorter task\.duration "
                       r"\(at most 600 s\)$"):
        schedule.check_simulated_time(dataclasses.replace(ally, duration=4e5), label="a.toml",
                                      given=True)
    with pytest.raises(InputError, match=r"by default 1\.3 x .* give a shorter task\.duration, "
                       "raise the robot's limits or use a smaller map$"):
        schedule.check_simulated_time(dataclasses.replace(ally, duration=700.0),
                                      label="a.toml", given=False)


def test_replan_periods_past_the_caps_are_refused_without_overflow(ally):
    """--replan 1e308 overflowed (`ceil(inf)`, exit 1); a period of one step replanned N - 3
    times, each a planner set up over all N waypoints (N = 200: over 295 s)."""
    dt = schedule.step(ally)
    assert schedule.replan_steps(1e308, dt, 40) == []
    assert schedule.replan_steps(dt, dt, 40) == list(range(1, 38))
    for period in (1e308, 601.0):
        with pytest.raises(InputError, match=r"^--replan = .*: must be at most 600 s, the cap "
                           r"on simulated time \(a longer period never replans\)$"):
            schedule.check_replan_period(ally, period, field="--replan")
    long = dataclasses.replace(ally, planner=dataclasses.replace(ally.planner, waypoints=300))
    step = schedule.step(long)
    with pytest.raises(InputError, match=r"^--replan = .*: 297 replans; at most 100 \(hard "
                       r"cap\): expected a period of at least ") as refused:
        schedule.check_replan_period(long, step, field="--replan")
    least = float(str(refused.value).rsplit(" ", 2)[-2])
    schedule.check_replan_period(long, least, field="--replan")
    assert len(schedule.replan_steps(least, step, 300)) <= schedule.MAX_REPLANS


def test_replan_work_counts_each_replan_as_ten_times_a_tenth_of_the_plan(ally):
    p = ally.planner
    per_plan = p.iterations * (p.rollouts + 1) * p.waypoints * (len(ally.observers)
                                                                + len(ally.goals))
    dt = schedule.step(ally)
    assert schedule.replan_work(ally, 10 * dt) == pytest.approx(
        schedule.REPLAN_WORK_FACTOR * 3 * 0.1 * per_plan)
