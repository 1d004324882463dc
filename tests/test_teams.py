"""Teams (docs/method.md section 18): the pooled beliefs against the pooling formula computed
directly, the union of the members' views, J counting a team as one observer, the DUBIOUS cost
of a team, plan.json's beliefs, and the bad [[teams]] tables."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_bad_input import assert_fails

from dubious_sim import outputs
from dubious_sim.observers import objectives, scores, teams
from dubious_sim.planning import cost, planner
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Team

TEAM = '\n[[teams]]\nname = "both"\nmembers = ["green", "red"]\nmotive = -1.0\n'


def two_reds(rule: str = "log_linear", trust: tuple[float, ...] = ()):
    s = scenario_file.load("dubious_sim/scenarios/team-disjoint.toml")
    return dataclasses.replace(s, teams=(dataclasses.replace(s.teams[0], rule=rule,
                                                              trust=trust),))


def curved_paths(s, k: int = 5) -> np.ndarray:
    """k paths S -> G_R bowed towards the decoy by different amounts, shape (k, N, 2)."""
    n = s.planner.waypoints
    u = np.linspace(0.0, 1.0, n)[:, None]
    start, goal = np.array(s.start), s.goal_position
    line = start + u * (goal - start)
    bow = np.linspace(0.0, 6.0, k)[:, None, None] * (u * (1 - u))[None] * np.array([0.0, 1.0])
    return line[None] + bow


def direct_pool(member_beliefs: list[np.ndarray], member_visible: list[np.ndarray],
                prior: np.ndarray, rule: str, trust: np.ndarray) -> np.ndarray:
    """The pooling formula, step by step in plain Python (one path)."""
    n_steps, n_goals = member_beliefs[0].shape
    out = np.zeros((n_steps, n_goals))
    for j in range(n_steps):
        if not any(v[: j + 1].any() for v in member_visible):
            continue
        pairs = zip(member_beliefs, member_visible, strict=True)
        rows = [b[j] if v[: j + 1].any() else prior for b, v in pairs]
        if rule == "linear":
            out[j] = sum(w * r for w, r in zip(trust, rows, strict=True)) / trust.sum()
        else:
            prod = np.ones(n_goals)
            for w, r in zip(trust, rows, strict=True):
                prod = prod * r ** w
            out[j] = prod / prod.sum()
    return out


@pytest.mark.parametrize("rule, trust", [("log_linear", ()), ("log_linear", (2.0, 0.5)),
                                         ("linear", ()), ("linear", (0.3, 1.0))])
def test_team_beliefs_equal_the_pooling_formula(rule, trust) -> None:
    s = two_reds(rule, trust)
    paths = curved_paths(s)
    e = scores.evaluate(s, paths)
    o = len(s.observers)
    assert e.beliefs.shape[0] == o + 1
    weights = np.ones(2) if not trust else np.array(trust)
    prior = np.exp(s.log_prior)
    for k in range(len(paths)):
        members_b = [e.beliefs[i, k] for i in range(o)]
        members_v = [e.visible[i, k] for i in range(o)]
        expected = direct_pool(members_b, members_v, prior, rule, weights)
        np.testing.assert_allclose(e.beliefs[o, k], expected, rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(e.visible[o, k], members_v[0] | members_v[1])
    # The members' own beliefs are those of the scenario without the team.
    alone = scores.evaluate(dataclasses.replace(s, teams=()), paths)
    np.testing.assert_array_equal(e.beliefs[:o], alone.beliefs)


def test_disjoint_views_make_the_team_differ_from_either_member() -> None:
    s = two_reds()
    e = scores.evaluate(s, curved_paths(s))
    west, east, team = e.visible[0], e.visible[1], e.visible[2]
    assert not (west & east).any() and west.any() and east.any()
    # After the east member's first step the team holds both beliefs, so it is neither.
    j = int(np.flatnonzero(east[-1])[0]) + 1
    assert not np.allclose(e.beliefs[2, -1, j], e.beliefs[0, -1, j])
    assert not np.allclose(e.beliefs[2, -1, j], e.beliefs[1, -1, j])
    assert team[-1].sum() == west[-1].sum() + east[-1].sum()


def test_a_team_counts_once_in_the_objectives() -> None:
    s = two_reds()
    e = scores.evaluate(s, curved_paths(s))
    assert teams.party_motives(s).tolist() == [0.0, 0.0, -1.0]
    assert teams.scored_rows(s).tolist() == [2]
    expected = objectives.mmlo(np.array([-1.0]), e.scores.legibility[2:],
                               e.scores.illeg_decoy[2:])
    np.testing.assert_array_equal(e.objectives.J_decoy, expected)
    np.testing.assert_allclose(e.objectives.J, 1.0 - e.scores.legibility[2])


def test_the_dubious_cost_treats_a_team_as_one_observer_on_the_union() -> None:
    s = two_reds()
    model = cost.cost_model(s, alpha=1.0, normalize="count")
    assert model.targets.tolist() == [s.decoy_index]
    assert model.weights.tolist() == [1.0]
    paths = curved_paths(s)
    seen = scores.evaluate(dataclasses.replace(s, teams=()), paths).visible
    union = teams.team_masks(s, seen)
    assert union.shape == (1, *seen.shape[1:])
    from dubious_sim.world import distances
    sq = distances.goal_sq_distances(s, paths)
    f = cost.dubious_cost(model, union, sq)
    # One observer seeing the union: the cost of a single -1 observer with that mask.
    single = cost.cost_model(dataclasses.replace(s, teams=(), observers=s.observers[:1]),
                             alpha=1.0, normalize="count")
    np.testing.assert_array_equal(f, cost.dubious_cost(single, union, sq))
    cost_of = planner.dubious_cost_function(s, strategy="decoy", decoy_goal=s.decoy_goal)
    np.testing.assert_array_equal(cost_of(paths), f)


def test_plan_json_beliefs_name_the_team() -> None:
    s = two_reds()
    path = curved_paths(s)[2]
    metrics = outputs.metrics(s, scores.evaluate(s, path))
    assert list(metrics)[-2:] == ["beliefs", "teams"]
    assert list(metrics["beliefs"]) == ["red_west", "red_east", "reds"]
    assert [o["name"] for o in metrics["observers"]] == ["red_west", "red_east"]
    (team,) = metrics["teams"]
    e = scores.evaluate(s, path)
    assert (team["name"], team["motive"], team["model"]) == ("reds", -1.0, "pool:log_linear")
    assert team["illeg_decoy"] == float(e.scores.illeg_decoy[2])
    assert team["visible_steps"] == int(e.visible[2].sum())
    assert metrics["objectives"]["J_decoy"] == team["illeg_decoy"]
    # Without teams the metrics have no "teams" key (every other output stays as it was).
    alone = dataclasses.replace(s, teams=())
    assert "teams" not in outputs.metrics(alone, scores.evaluate(alone, path))


def test_the_shipped_team_scenario_loads() -> None:
    s = scenario_file.load("dubious_sim/scenarios/team-disjoint.toml")
    assert s.teams == (Team(name="reds", members=("red_west", "red_east"), motive=-1.0,
                            rule="log_linear"),)


TEAM_CASES = [
    pytest.param(TEAM.replace('"red"]', '"blue"]'),
                 "teams[0].members[1] = 'blue': expected an observer's name (one of green, red)",
                 id="unknown-member"),
    pytest.param(TEAM.replace('"both"', '"red"'),
                 "teams[0].name = 'red': duplicate of observers[1].name", id="observer-name"),
    pytest.param(TEAM + TEAM.replace('["green", "red"]', '["green", "red"]'),
                 "teams[1].name = 'both': duplicate of teams[0].name", id="duplicate-team"),
    pytest.param(TEAM.replace('"both"', '"b2"') + TEAM,
                 "teams[1].members[0] = 'green': already a member of teams[0]",
                 id="member-twice"),
    pytest.param(TEAM.replace('["green", "red"]', '["green"]'),
                 "teams[0].members = ['green']: expected a list of two or more observer names",
                 id="one-member"),
    pytest.param(TEAM + "trust = [1.0]\n",
                 "teams[0].trust = [1.0]: expected a list of 2 numbers (one per member)",
                 id="trust-length"),
    pytest.param(TEAM + "trust = [1.0, -0.5]\n",
                 "teams[0].trust = [1.0, -0.5]: expected weights >= 0 with a positive sum",
                 id="trust-sign"),
    pytest.param(TEAM + 'rule = "max"\n',
                 "teams[0].rule = 'max': expected one of log_linear, linear", id="rule"),
    pytest.param(TEAM.replace("motive = -1.0", "motive = 2"),
                 "teams[0].motive = 2: must lie in [-1, 1]", id="motive"),
]


@pytest.mark.parametrize("team, message", TEAM_CASES)
def test_a_bad_team_fails_validate(run_cli, scenario_file, team, message) -> None:
    last = "max_jerk = [10.0, 10.0]\n"
    assert_fails(run_cli("validate", scenario_file((last, last + team))), f"s.toml: {message}")


def test_a_good_team_validates(run_cli, scenario_file) -> None:
    last = "max_jerk = [10.0, 10.0]\n"
    assert run_cli("validate", scenario_file((last, last + TEAM + "trust = [1, 2]\n")))[0] == 0


def test_the_figure_draws_the_team_beside_its_members() -> None:
    from dubious_sim.review import figures

    s = two_reds()
    path = curved_paths(s)[2]
    e = scores.evaluate(s, path)
    names = ["red_west", "red_east", "reds"]
    beliefs = {name: e.beliefs[k] for k, name in enumerate(names)}
    steps = np.arange(s.planner.waypoints, dtype=float)
    svg = figures.plan_figure(s, {"dubious": path}, beliefs, steps, file_format="svg")
    assert b"team of red_west, red_east" in svg
    members_only = figures.plan_figure(s, {"dubious": path}, {n: beliefs[n] for n in names[:2]},
                                       steps, file_format="svg")
    assert b"team of" not in members_only
    with pytest.raises(ValueError, match="unknown observer 'blues'"):
        figures.plan_figure(s, {"dubious": path}, {"blues": beliefs["reds"]}, steps)


def test_the_recording_holds_the_team_belief(tmp_path) -> None:
    from test_recording import read_recording, synthetic_review

    from dubious_sim.review.recording import rrd_bytes

    s = two_reds()
    review = synthetic_review(s)
    team = review.beliefs["red_west"][:, ::-1].copy()
    review = dataclasses.replace(review, beliefs={**review.beliefs, "reds": team})
    (tmp_path / "r.rrd").write_bytes(rrd_bytes(review))
    content = read_recording(tmp_path / "r.rrd")
    seen = team.any(axis=1)
    for i, goal in enumerate(s.goal_names):
        series = content[f"belief/reds/{i:02d}-{goal}"]["sim_time"]["Scalars:scalars"]
        values = np.array(series).ravel()
        np.testing.assert_array_equal(values, team[seen, i])


def test_a_negative_team_needs_a_decoy(run_cli, scenario_file) -> None:
    last = "max_jerk = [10.0, 10.0]\n"
    green = 'name = "green"\nmotive = 1.0\n'
    red = 'name = "red"\nmotive = -1.0\n'
    status = run_cli("validate", scenario_file((last, last + TEAM), ('decoy_goal = "G1"\n', ""),
                                               (red, red.replace("-1.0", "0.5")),
                                               (green, green)))
    assert_fails(status, "s.toml: task.decoy_goal: missing; expected a goal name, since "
                 "teams[0] (both) has a negative motive")


def test_a_team_record_with_an_unknown_member_is_refused() -> None:
    s = two_reds()
    bad = dataclasses.replace(s, teams=(dataclasses.replace(s.teams[0],
                                                            members=("red_west", "x")),))
    with pytest.raises(ValueError, match="member 'x' is not an observer"):
        scores.evaluate(bad, curved_paths(s))
