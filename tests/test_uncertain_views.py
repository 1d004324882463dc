"""Uncertain views (docs/method.md section 20): `edge_m = w`, a point at depth d inside the view
seen with probability min(1, d / w), independently per step; the scores are expectations."""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np
import pytest
import shapely

from dubious_sim.observers import metrics, scores, teams, uncertain_views, visibility
from dubious_sim.observers.belief import remaining_steps
from dubious_sim.planning import direct, planner
from dubious_sim.world import scenario_file

SCENARIOS = Path(__file__).resolve().parents[1] / "dubious_sim" / "scenarios"


def with_edges(scenario_id: str, edges: dict[str, float], **models: str):
    """A shipped scenario with edge_m (and models) set on the named observers."""
    s = scenario_file.load(SCENARIOS / f"{scenario_id}.toml")
    observers = tuple(dataclasses.replace(o, edge_m=edges.get(o.name, o.edge_m),
                                          model=models.get(o.name, o.model))
                      for o in s.observers)
    return dataclasses.replace(s, observers=observers)


def bent(s, n: int, bulge: float) -> np.ndarray:
    """A path S -> G_R bowed sideways by `bulge` [m], (n, 2)."""
    start, goal = np.asarray(s.start), s.goal_positions[s.true_index]
    t = np.linspace(0.0, 1.0, n)[:, None]
    normal = np.array([-(goal - start)[1], (goal - start)[0]]) / np.linalg.norm(goal - start)
    return start + t * (goal - start) + np.sin(np.pi * t) * bulge * normal


def enumerated(s, path: np.ndarray) -> dict[str, float]:
    """The expectation by enumerating every mask of the uncertain steps (0 < p < 1)."""
    view = visibility.view_model(s)
    times = visibility.waypoint_times(s, len(path))
    certain = visibility.model_masks(view, path, times=times)
    p = uncertain_views.probabilities(view, s, path, certain, times)
    cells = [(o, j) for o in range(len(p)) for j in range(p.shape[1]) if 0.0 < p[o, j] < 1.0]
    assert 0 < len(cells) <= 16
    masks, weights = [], []
    for bits in itertools.product((False, True), repeat=len(cells)):
        m, w = p >= 1.0, 1.0
        for bit, (o, j) in zip(bits, cells, strict=True):
            m[o, j] = bit
            w *= p[o, j] if bit else 1.0 - p[o, j]
        masks.append(m)
        weights.append(w)
    e = scores.evaluate_masks(s, np.broadcast_to(path, (len(weights), *path.shape)),
                              np.stack(masks, axis=1), remaining=remaining_steps(len(path)))
    w = np.array(weights)
    found = {"J": float(w @ e.objective), "J_ambiguous": float(w @ e.objectives.J_ambiguous)}
    for o in range(len(s.observers)):
        found[f"legibility{o}"] = float(w @ e.scores.legibility[o])
        found[f"ambiguous{o}"] = float(w @ e.scores.illeg_ambiguous[o])
        if e.scores.illeg_decoy is not None:
            found[f"decoy{o}"] = float(w @ e.scores.illeg_decoy[o])
    return found


def summary(e: scores.Evaluation, index: tuple[int, ...] = ()) -> dict[str, float]:
    found = {"J": float(e.objective[index]),
             "J_ambiguous": float(e.objectives.J_ambiguous[index])}
    for o in range(len(e.models)):
        found[f"legibility{o}"] = float(e.scores.legibility[(o, *index)])
        found[f"ambiguous{o}"] = float(e.scores.illeg_ambiguous[(o, *index)])
        if e.scores.illeg_decoy is not None:
            found[f"decoy{o}"] = float(e.scores.illeg_decoy[(o, *index)])
    return found


def drawn(s, path: np.ndarray, draws: int, *, exact: bool = False) -> scores.Evaluation:
    view = visibility.view_model(s)
    times = visibility.waypoint_times(s, path.shape[-2])
    certain = visibility.model_masks(view, path, times=times)
    p = uncertain_views.probabilities(view, s, path, certain, times)
    return scores.expected_evaluation(s, path, p, certain, remaining=remaining_steps(
        path.shape[-2]), draws=draws, exact=exact)


CASES = [  # (scenario, edges, path bulge [m], waypoints): regions, then sensors
    ("fig3a", {"green": 2.0}, 2.5, 14),
    ("fig4-decoy", {"green": 1.5, "red": 1.0}, -1.0, 10),
    ("guarded-doorway", {"ally": 3.0, "guard": 3.0}, 0.0, 12),
]


@pytest.mark.parametrize("scenario_id, edges, bulge, n", CASES)
def test_the_exact_expectation_is_the_enumeration_of_every_mask(scenario_id, edges, bulge,
                                                                 n) -> None:
    s = with_edges(scenario_id, edges)
    path = bent(s, n, bulge)
    e = scores.evaluate(s, path)
    assert e.uncertain is not None and set(e.uncertain.method) == {"exact"}
    want = enumerated(s, path)
    got = summary(e)
    for key, value in want.items():
        assert got[key] == pytest.approx(value, abs=1e-12), key


@pytest.mark.parametrize("scenario_id, edges, bulge, n", CASES)
def test_the_exact_expectation_agrees_with_a_large_monte_carlo(scenario_id, edges, bulge,
                                                               n) -> None:
    """200 000 seeded masks: within Hoeffding's half-width at that M (0.0030 at 95 %)."""
    s = with_edges(scenario_id, edges)
    path = bent(s, 40, bulge)
    exact = summary(scores.evaluate(s, path))
    big = drawn(s, path, 200_000)
    assert big.uncertain.method == tuple("monte_carlo" for _ in s.observers)
    bound = uncertain_views.bound(200_000)
    motive = sum(abs(o.motive) for o in s.observers)
    for key, value in summary(big).items():
        tolerance = bound * (motive if key.startswith("J") else 1.0)
        assert abs(value - exact[key]) <= tolerance, (key, value, exact[key])


def test_the_default_monte_carlo_is_within_its_documented_bound() -> None:
    assert uncertain_views.MC_DRAWS == 73_778
    assert uncertain_views.bound(uncertain_views.MC_DRAWS) <= uncertain_views.MC_BOUND
    s = with_edges("fig4-decoy", {"green": 1.5, "red": 1.0})
    paths = np.stack([bent(s, 40, b) for b in (-2.0, 0.0, 1.5)])
    exact = scores.evaluate(s, paths)
    estimate = drawn(s, paths, uncertain_views.MC_DRAWS)
    assert estimate.uncertain.bound <= uncertain_views.MC_BOUND
    for k in range(len(paths)):
        want, got = summary(exact, (k,)), summary(estimate, (k,))
        for key in ("legibility0", "legibility1", "decoy1", "ambiguous0", "ambiguous1"):
            assert abs(got[key] - want[key]) <= uncertain_views.MC_BOUND, key


def test_history_dependent_models_are_drawn_within_the_bound_of_a_larger_draw() -> None:
    """heading and last_k have no cheap exact form: they are drawn; the default M agrees with
    200 000 masks within the sum of both half-widths."""
    s = with_edges("fig4-decoy", {"green": 1.5, "red": 1.0}, green="heading", red="last_k")
    path = bent(s, 40, 1.0)
    e = scores.evaluate(s, path)
    assert e.uncertain.method == ("monte_carlo", "monte_carlo")
    assert e.uncertain.draws == uncertain_views.MC_DRAWS
    big = drawn(s, path, 200_000)
    tolerance = uncertain_views.MC_BOUND + uncertain_views.bound(200_000)
    for key, value in summary(e).items():
        if not key.startswith("J"):
            assert abs(value - summary(big)[key]) <= tolerance, key


def test_draws_are_the_same_for_a_seed_and_differ_across_seeds() -> None:
    s = with_edges("fig4-decoy", {"green": 1.5, "red": 1.0}, green="heading")
    path = bent(s, 40, 1.0)
    one, two = scores.evaluate(s, path), scores.evaluate(s, path)
    assert summary(one) == summary(two)
    other = dataclasses.replace(s, planner=dataclasses.replace(s.planner, seed=7))
    assert summary(scores.evaluate(other, path))["legibility0"] != summary(one)["legibility0"]
    # A path's draws do not depend on the batch it is scored in (the sums' order may).
    batch = scores.evaluate(s, np.stack([bent(s, 40, -2.0), path]))
    assert summary(batch, (1,)) == pytest.approx(summary(one), rel=1e-12)


def test_edge_zero_is_the_certain_view_bit_for_bit() -> None:
    text = (SCENARIOS / "fig4-decoy.toml").read_text()
    plain = scenario_file.loads(text)
    zero = scenario_file.loads(text.replace("motive = 1.0\n", "motive = 1.0\nedge_m = 0.0\n"))
    assert [o.edge_m for o in zero.observers] == [0.0, 0.0]
    paths = np.stack([bent(plain, 40, b) for b in (-2.0, 0.0, 1.5)])
    a, b = scores.evaluate(plain, paths), scores.evaluate(zero, paths)
    assert a.uncertain is None and b.uncertain is None
    for name in ("legibility", "illeg_decoy", "illeg_ambiguous", "visible_steps"):
        assert np.array_equal(getattr(a.scores, name), getattr(b.scores, name))
    assert np.array_equal(a.objective, b.objective)
    report = metrics.path_metrics(zero, b, (0,)).to_json()
    assert "uncertain_views" not in report


def test_p_is_zero_outside_and_depth_over_w_inside_a_region() -> None:
    region = ((-3.0, -2.0), (2.0, -3.0), (3.5, 2.0), (0.0, 4.0), (-2.0, 1.0))
    s = with_edges("fig3a", {})
    s = dataclasses.replace(s, observers=(dataclasses.replace(s.observers[0], region=region,
                                                              edge_m=1.5),))
    points = np.random.default_rng(3).uniform((-5.0, -5.0), (5.0, 5.0), (400, 1, 2))
    view = visibility.view_model(s)
    certain = visibility.model_masks(view, points)
    p = uncertain_views.probabilities(view, s, points, certain, None)[0, :, 0]
    polygon = shapely.Polygon(region)
    for q, value in zip(points[:, 0], p, strict=True):
        point = shapely.Point(q)
        if polygon.covers(point):
            assert value == pytest.approx(min(1.0, polygon.exterior.distance(point) / 1.5),
                                          abs=1e-9)
        elif polygon.distance(point) > 1e-6:
            assert value == 0.0
    assert 0.0 < p.max() and (p == 1.0).any() and ((0.0 < p) & (p < 1.0)).any()


def test_p_is_depth_in_the_cone_over_w_for_a_sensor() -> None:
    s = with_edges("guarded-doorway", {"ally": 2.0})
    sensor = s.observers[0].sensor
    c = np.asarray(sensor.position)
    heading, half = np.radians(sensor.heading_deg), np.radians(sensor.fov_deg) / 2.0
    arc = [c + sensor.range * np.array([np.cos(a), np.sin(a)])
           for a in np.linspace(heading - half, heading + half, 4001)]
    cone = shapely.Polygon([c, *arc])
    points = c + np.random.default_rng(5).uniform(-9.0, 9.0, (600, 1, 2))
    view = visibility.view_model(s)
    certain = visibility.model_masks(view, points)
    p = uncertain_views.probabilities(view, s, points, certain, None)[0, :, 0]
    checked = 0
    for q, value, seen in zip(points[:, 0], p, certain[0, :, 0], strict=True):
        if not seen:
            assert value == 0.0  # outside the cone, or occluded (occlusion is not softened)
            continue
        depth = cone.exterior.distance(shapely.Point(q))
        assert value == pytest.approx(min(1.0, depth / 2.0), abs=2e-3)
        checked += 1
    assert checked > 20


def test_the_metrics_json_labels_the_expected_fields() -> None:
    s = with_edges("fig4-decoy", {"red": 1.0}, green="heading")
    e = scores.evaluate(s, bent(s, 40, 1.0))
    report = json.loads(json.dumps(metrics.path_metrics(s, e).to_json()))
    block = report["uncertain_views"]
    assert block["expected"] == list(metrics.EXPECTED_FIELDS)
    assert [o["method"] for o in block["observers"]] == ["certain", "exact"]
    assert block["draws"] == 0 and block["bound"] == 0.0
    assert 0.0 <= block["observers"][1]["p_unseen"] <= 1.0
    assert report["objective"] == pytest.approx(float(e.objective))


def test_the_direct_planner_raises_the_expectation_over_the_straight_line() -> None:
    s = with_edges("fig3a", {"green": 2.0})
    s = dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=50))
    found = direct.search(s)
    line = planner.straight_line(s.start, s.goal_positions[s.true_index], s.planner.waypoints)
    expected_line = float(scores.evaluate(s, line).objective)
    assert found.objective == pytest.approx(float(scores.evaluate(s, found.path).objective),
                                            abs=1e-12)
    assert found.objective > expected_line + 0.05


def test_the_dubious_cost_of_a_nearly_certain_view_is_the_certain_cost() -> None:
    """w -> 0 makes p = 1 at every point deeper than w: the mean over the drawn masks is the
    certain view's cost, rollout by rollout (the draws' reshaping keeps paths apart)."""
    plain = with_edges("fig4-decoy", {})
    sharp = with_edges("fig4-decoy", {"green": 1e-9, "red": 1e-9})
    paths = np.stack([bent(plain, 40, b) for b in (-2.0, -0.5, 0.0, 1.5)])
    want = planner.dubious_cost_function(plain, strategy="decoy", decoy_goal="G1")(paths)
    got = planner.dubious_cost_function(sharp, strategy="decoy", decoy_goal="G1")(paths)
    assert np.allclose(got, want, rtol=0.0, atol=1e-12)
    wide = with_edges("fig4-decoy", {"green": 1.5, "red": 1.0})
    cost = planner.dubious_cost_function(wide, strategy="decoy", decoy_goal="G1")
    first, again = cost(paths), cost(paths)
    assert np.array_equal(first, again) and not np.allclose(first, want)


def test_a_team_of_uncertain_members_is_drawn() -> None:
    """A team pools its members' beliefs over their union: drawn. Its probability of seeing
    nothing is the product of its members' (independent draws), and the default M agrees
    with 100 000 masks within both half-widths."""
    s = scenario_file.load(SCENARIOS / "team-disjoint.toml")
    s = dataclasses.replace(s, observers=tuple(dataclasses.replace(o, edge_m=1.5)
                                               for o in s.observers))
    path = bent(s, s.planner.waypoints, 0.6)
    e = scores.evaluate(s, path)
    u = e.uncertain
    assert u.method == ("monte_carlo",) * (len(s.observers) + len(s.teams))
    team = len(s.observers)
    assert u.p_unseen[team] == pytest.approx(np.prod(u.p_unseen[:team]), abs=1e-15)
    big = drawn(s, path, 100_000)
    tolerance = uncertain_views.MC_BOUND + uncertain_views.bound(100_000)
    assert abs(float(big.scores.legibility[team]) - float(e.scores.legibility[team])) <= tolerance
    motive = float(np.abs(teams.party_motives(s)).sum())
    assert abs(float(big.objective) - float(e.objective)) <= tolerance * motive
