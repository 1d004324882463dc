"""Repeated episodes against a learning observer (docs/method.md section 19)."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest

from dubious_sim import cli
from dubious_sim.commands.episodes import episodes
from dubious_sim.errors import InputError, ScenarioError
from dubious_sim.experiments import episodes as ep
from dubious_sim.experiments import game
from dubious_sim.world import scenario_file


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    status = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.fixture(scope="module")
def quick():
    """fig4-decoy planned with few iterations: the plans differ from the paper's, the
    machinery is the same."""
    s = scenario_file.load("fig4-decoy")
    return dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=20,
                                                              rollouts=10))


@pytest.mark.parametrize(("payoff", "value", "rows", "columns"), [
    ([[1, 0], [0, 1]], 0.5, [0.5, 0.5], [0.5, 0.5]),          # matching pennies
    ([[0, -1, 1], [1, 0, -1], [-1, 1, 0]], 0.0, [1 / 3] * 3, [1 / 3] * 3),  # rock-paper-scissors
    ([[3, 1], [2, 4]], 2.5, [0.5, 0.5], [0.75, 0.25]),        # (ad - bc) / (a + d - b - c)
    ([[1, 2], [3, 4]], 2.0, [1.0, 0.0], [0.0, 1.0]),          # a saddle point
    ([[2, 5, 1], [6, 0, 4]], None, None, None),               # 2 x 3, checked by optimality
])
def test_the_game_solver_on_known_games(payoff, value, rows, columns):
    A = np.array(payoff, dtype=float)
    g = game.solve(A)
    if value is not None:
        assert g.value == pytest.approx(value, abs=1e-12)
        np.testing.assert_allclose(g.rows, rows, atol=1e-12)
        np.testing.assert_allclose(g.columns, columns, atol=1e-12)
    # Optimality: the row mix concedes at most v to any column, the column mix gets at least
    # v against any row.
    assert (g.rows @ A).max() == pytest.approx(g.value, abs=1e-12)
    assert (A @ g.columns).min() == pytest.approx(g.value, abs=1e-12)
    assert g.rows.sum() == pytest.approx(1.0) and g.columns.sum() == pytest.approx(1.0)


def test_the_solver_refuses_an_empty_or_infinite_matrix():
    with pytest.raises(ValueError):
        game.solve(np.zeros((0, 2)))
    with pytest.raises(ValueError):
        game.solve([[1.0, np.inf]])


def test_the_learning_rule_on_a_hand_made_history():
    b = np.array([0.7, 0.2, 0.1])
    path = ep.resampled(np.array([[0.0, 0.0], [1.0, 0.0]]))
    np.testing.assert_array_equal(ep.learned_belief(b, path, []), b)  # no experience yet
    # Two past episodes on exactly this path, both to goal 2: w = 1 each, n = 2,
    # lam = 2 / (2 + 2) = 0.5, vote = e_2.
    same = [(path.copy(), 2), (path.copy(), 2)]
    np.testing.assert_allclose(ep.learned_belief(b, path, same), [0.35, 0.1, 0.55])
    # One more at distance 0.5 m (= the scale) to goal 0: w = exp(-1).
    shifted = path + np.array([0.0, 0.5])
    assert ep.distance(path, shifted) == pytest.approx(0.5)
    history = [*same, (shifted, 0)]
    w = np.array([1.0, 1.0, np.exp(-1.0)])
    n = w.sum()
    vote = np.array([w[2], 0.0, 2.0]) / n
    lam = n / (n + ep.EXPERIENCE_K)
    np.testing.assert_allclose(ep.learned_belief(b, path, history), (1 - lam) * b + lam * vote)
    # Unseen paths match only unseen ones: a seen path ignores them, an unseen one uses them.
    unseen = [(None, 1)]
    np.testing.assert_allclose(ep.learned_belief(b, path, unseen), b)
    np.testing.assert_allclose(ep.learned_belief(b, None, unseen),
                               (1 - 1 / 3) * b + (1 / 3) * np.array([0.0, 1.0, 0.0]))


def test_resampling_by_arc_length():
    r = ep.resampled(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 3.0]]), count=5)
    np.testing.assert_allclose(r, [[0, 0], [1, 0], [1, 1], [1, 2], [1, 3]])
    np.testing.assert_allclose(ep.resampled(np.array([[2.0, 1.0]]), count=3), [[2, 1]] * 3)


def test_the_same_seed_gives_the_same_files(quick, tmp_path):
    a = episodes(quick, tmp_path / "a", episodes=12, policy="fixed,mixed", seed=3)
    b = episodes(quick, tmp_path / "b", episodes=12, policy="fixed,mixed", seed=3)
    for name in ("episodes.csv", "summary.md", "accuracy.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    assert a.outcomes[1].value is not None and 0.0 <= a.outcomes[1].value <= 1.0
    assert [o.policy for o in b.outcomes] == ["fixed", "mixed"]
    # Both policies meet the same true goals (one generator for the goals).
    goals = [[e.true_goal for e in o.episodes] for o in a.outcomes]
    assert goals[0] == goals[1]
    c = episodes(quick, tmp_path / "c", episodes=12, policy="fixed,mixed", seed=4)
    assert [e.true_goal for e in c.outcomes[0].episodes] != goals[0]


def test_the_csv_columns(quick, tmp_path):
    episodes(quick, tmp_path / "one", episodes=5, policy="mixed", seed=0)
    with open(tmp_path / "one" / "episodes.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["episode", "true_goal", "plan", "guess", "p_true", "correct"]
    assert [r[0] for r in rows[1:]] == ["1", "2", "3", "4", "5"]
    for r in rows[1:]:
        assert r[1] in quick.goal_names and r[3] in quick.goal_names
        assert r[2].startswith("dubious:") and r[2].split(":")[1] in ("decoy", "ambiguous")
        assert 0.0 <= float(r[4]) <= 1.0 and r[5] == str(int(r[1] == r[3]))
    episodes(quick, tmp_path / "two", episodes=3, policy="fixed,mixed", seed=0)
    with open(tmp_path / "two" / "episodes.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["policy", "episode", "true_goal", "plan", "guess", "p_true", "correct"]
    assert [r[0] for r in rows[1:]] == ["fixed"] * 3 + ["mixed"] * 3
    summary = (tmp_path / "two" / "summary.md").read_text()
    assert "| fixed | 3 |" in summary and "| mixed | 3 |" in summary


def test_the_mixed_game_counts_look_alike_plans(quick):
    """Two goals whose plans the observer cannot tell apart: the game's value is the larger
    prior, 1/2 for uniform goals; told apart, 1."""
    s = dataclasses.replace(quick, goals=quick.goals[:2], true_goal="G1", decoy_goal="G2")
    path = ep.resampled(np.array([[0.0, 0.0], [1.0, 0.0]]))
    far = path + 5.0
    b = np.array([0.5, 0.5])
    alike = {"G1": [ep.Seen("a", 0, path, b), ep.Seen("b", 0, far, b)],
             "G2": [ep.Seen("c", 1, path, b)]}
    solved, rows = ep.mixed_game(s, alike)
    assert solved.value == pytest.approx(0.5)
    assert len(rows) == 2
    apart = {"G1": [ep.Seen("b", 0, far, b)], "G2": [ep.Seen("c", 1, path, b)]}
    assert ep.mixed_game(s, apart)[0].value == pytest.approx(1.0)


@pytest.mark.parametrize(("argv", "expected"), [
    (["--episodes", "0"], "--episodes"),
    (["--episodes", "10001"], "--episodes"),
    (["--episodes", "5", "--policy", "greedy"], "--policy 'greedy'"),
    (["--episodes", "5", "--policy", "fixed,fixed"], "--policy"),
    (["--episodes", "5", "--observer", "oracle"], "--observer 'oracle'"),
])
def test_bad_input_exits_2_with_one_line(capsys, tmp_path, argv, expected):
    out = tmp_path / "out"
    status, stdout, err = run_cli(capsys, "episodes", "fig4-decoy", *argv, "--out", out)
    assert status == 2 and stdout == ""
    assert err.count("\n") == 1 and expected in err
    assert not out.exists()


def test_no_negative_observer_is_refused(quick, tmp_path):
    kind = [dataclasses.replace(o, motive=1.0) for o in quick.observers]
    with pytest.raises(InputError, match="negative-motive observer"):
        episodes(dataclasses.replace(quick, observers=tuple(kind)), tmp_path / "x", episodes=3)
    assert not (tmp_path / "x").exists()
    with pytest.raises(InputError, match="--episodes"):
        ep.check(0, "learning")


@pytest.mark.slow
def test_fig4_decoy_over_50_episodes_end_to_end(capsys, tmp_path):
    """The claim (docs/method.md section 19), measured: the fixed policy's last-10 accuracy
    >= 0.8, the mixed policy's at least 0.3 lower and within 0.1 of the game's value."""
    out = tmp_path / "ep"
    status, stdout, err = run_cli(capsys, "episodes", "fig4-decoy", "--episodes", "50",
                                  "--observer", "learning", "--policy", "fixed,mixed",
                                  "--seed", "0", "--out", out)
    assert status == 0, err
    assert stdout.startswith(f"{out}/: fixed: accuracy ")
    with open(out / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    last = {p: np.mean([int(r["correct"]) for r in rows if r["policy"] == p][-10:])
            for p in ("fixed", "mixed")}
    value = float(stdout.split("game value ")[1].split(" ")[0])
    assert last["fixed"] >= 0.8
    assert last["mixed"] <= last["fixed"] - 0.3 + 1e-9
    assert abs(last["mixed"] - value) <= 0.1
    assert (out / "accuracy.png").read_bytes().startswith(b"\x89PNG")


def test_goal_prior_is_read_checked_and_drawn_from(quick, tmp_path):
    text = scenario_file.shipped_text("fig4-decoy")
    with_prior = text.replace('strategy = "decoy"\n',
                              'strategy = "decoy"\ngoal_prior = [0, 1, 3]\n')
    assert scenario_file.loads(with_prior).goal_prior == (0.0, 1.0, 3.0)
    assert scenario_file.loads(text).goal_prior is None
    for bad in ("[1, 1]", "[1, -1, 1]", "[0, 0, 0]", '"uniform"'):
        with pytest.raises(ScenarioError, match=r"task\.goal_prior"):
            scenario_file.loads(text.replace('strategy = "decoy"\n',
                                             f'strategy = "decoy"\ngoal_prior = {bad}\n'))
    assert ep.goal_prior(quick).tolist() == [1 / 3] * 3
    weighted = dataclasses.replace(quick, goal_prior=(0.0, 0.0, 2.0))
    np.testing.assert_allclose(ep.goal_prior(weighted), [0.0, 0.0, 1.0])
    result = episodes(weighted, tmp_path / "g", episodes=6, seed=1)
    assert {e.true_goal for e in result.outcomes[0].episodes} == {"G3"}
