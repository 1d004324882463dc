"""The observer models (docs/method.md section 15): each kernel against a direct formula
written with numpy loops, beliefs that sum to 1 or are all 0, invariance under moving the
scenario, the registry's names and its messages."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np
import pytest
from test_scores import random_paths, transform
from worlds import rotation

from dubious_sim.errors import ScenarioError
from dubious_sim.observers import belief, scores
from dubious_sim.observers.models import registry
from dubious_sim.observers.models.model import BeliefInputs
from dubious_sim.world import scenario_file

# --- the direct formulas ---------------------------------------------------------------------


def softmax(logits: np.ndarray) -> np.ndarray:
    w = np.exp(logits - logits.max())
    return w / w.sum()


def oracle(inputs: BeliefInputs, logits_at) -> np.ndarray:
    """Beliefs from logits_at(o, p, seen) (the visible steps so far, in order): zero before
    the first sight, held out of view."""
    n_obs, n_paths, n_steps = inputs.visible.shape
    out = np.zeros((n_obs, n_paths, n_steps, len(inputs.goals)))
    for o in range(n_obs):
        for p in range(n_paths):
            seen: list[int] = []
            for j in range(n_steps):
                if inputs.visible[o, p, j]:
                    seen.append(j)
                if seen:
                    out[o, p, j] = softmax(logits_at(p, seen) + inputs.log_prior)
    return out


def cost(inputs: BeliefInputs, p: int, j: int) -> np.ndarray:
    return inputs.sq_distances[p, j] / (2.0 * inputs.remaining[p, j])


def dragan_oracle(inputs, beta=1.0):
    return oracle(inputs, lambda p, seen: beta * (cost(inputs, p, seen[0])
                                                  - cost(inputs, p, seen[-1])))


def last_k_oracle(inputs, k, beta=1.0):
    return oracle(inputs, lambda p, seen: beta * (cost(inputs, p, seen[-k:][0])
                                                  - cost(inputs, p, seen[-1])))


def cost_difference_oracle(inputs, beta=1.0):
    d = np.sqrt(inputs.sq_distances)
    return oracle(inputs, lambda p, seen: -beta * (d[p, seen[-1]] - d[p, seen[0]]))


def heading_oracle(inputs, beta=1.0):
    def logits(p, seen):
        q = inputs.points[p, seen[-1]]
        if inputs.headings is not None:
            h = inputs.headings[p, seen[-1]]
            v = np.array([np.cos(h), np.sin(h)])
        elif len(seen) > 1:
            v = q - inputs.points[p, seen[-2]]
        else:
            return np.zeros(len(inputs.goals))
        out = np.zeros(len(inputs.goals))
        for g, goal in enumerate(inputs.goals):
            u = goal - q
            if np.any(v != 0) and np.any(u != 0):
                cos = v @ u / (np.linalg.norm(v) * np.linalg.norm(u))
                out[g] = -beta * np.arccos(np.clip(cos, -1.0, 1.0))
        return out
    return oracle(inputs, logits)


def random_inputs(seed: int, *, headings: bool = False, n_obs=3, n_paths=4, n_steps=12,
                  n_goals=3) -> BeliefInputs:
    rng = np.random.default_rng(seed)
    points = rng.uniform(-5, 5, (n_paths, n_steps, 2))
    goals = rng.uniform(-5, 5, (n_goals, 2))
    prior = rng.uniform(0.2, 1.0, n_goals)
    visible = rng.random((n_obs, n_paths, n_steps)) < 0.6
    visible[0] = False  # one observer never sees anything
    remaining = np.broadcast_to(belief.remaining_steps(n_steps), (n_paths, n_steps)).copy()
    return BeliefInputs(visible=visible, points=points,
                        sq_distances=belief.euclidean_sq_distances(points, goals),
                        log_prior=np.log(prior / prior.sum()), remaining=remaining, goals=goals,
                        headings=rng.uniform(-np.pi, np.pi, (n_paths, n_steps)) if headings
                        else None)


CASES = [("dragan", {}, dragan_oracle),
         ("dragan", {"beta": 2.5}, lambda i: dragan_oracle(i, 2.5)),
         ("last_k", {}, lambda i: last_k_oracle(i, 5)),
         ("last_k", {"k": 1}, lambda i: last_k_oracle(i, 1)),
         ("last_k", {"k": 3, "beta": 0.5}, lambda i: last_k_oracle(i, 3, 0.5)),
         ("cost_difference", {}, cost_difference_oracle),
         ("cost_difference", {"beta": 2.0}, lambda i: cost_difference_oracle(i, 2.0)),
         ("heading", {}, heading_oracle),
         ("heading", {"beta": 3.0}, lambda i: heading_oracle(i, 3.0))]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize(("name", "params", "formula"), CASES,
                         ids=[f"{n}{p}" for n, p, _ in CASES])
def test_each_model_matches_its_direct_formula(name, params, formula, seed):
    inputs = random_inputs(seed)
    found = registry.make(name, params).beliefs(inputs)
    np.testing.assert_allclose(found, formula(inputs), rtol=0, atol=1e-12)
    sums = found.sum(axis=-1)
    seen = np.logical_or.accumulate(inputs.visible, axis=-1)
    np.testing.assert_allclose(sums[seen], 1.0, atol=1e-12)
    assert np.all(found[~seen] == 0.0)


@pytest.mark.parametrize("seed", range(3))
def test_the_heading_model_reads_measured_headings(seed):
    inputs = random_inputs(seed, headings=True)
    found = registry.make("heading", {"beta": 2.0}).beliefs(inputs)
    np.testing.assert_allclose(found, heading_oracle(inputs, 2.0), rtol=0, atol=1e-12)
    # A heading pointing straight at a goal makes it the most likely one at once.
    points = np.zeros((1, 3, 2))
    goals = np.array([[1.0, 0.0], [0.0, 1.0]])
    one = BeliefInputs(visible=np.ones((1, 1, 3), bool), points=points,
                       sq_distances=belief.euclidean_sq_distances(points, goals),
                       log_prior=np.log([0.5, 0.5]), remaining=np.ones((1, 3)), goals=goals,
                       headings=np.full((1, 3), np.pi / 2))
    b = registry.make("heading").beliefs(one)[0, 0]
    assert np.all(b[:, 1] > b[:, 0])


def test_the_paper_observer_is_goal_beliefs_bit_for_bit():
    inputs = random_inputs(7)
    expected = belief.goal_beliefs(inputs.visible, inputs.sq_distances, inputs.log_prior,
                                   remaining=inputs.remaining)
    np.testing.assert_array_equal(registry.make("dragan").beliefs(inputs), expected)
    # Remembering every step is Dragan's observer.
    np.testing.assert_array_equal(registry.make("last_k", {"k": 12}).beliefs(inputs), expected)


def test_observers_with_different_models_get_their_own():
    inputs = random_inputs(3)
    models = (registry.make("heading"), registry.make("dragan"), registry.make("heading"))
    found = registry.beliefs(models, inputs)
    np.testing.assert_allclose(found[[0, 2]], heading_oracle(dataclasses.replace(
        inputs, visible=inputs.visible[[0, 2]])), atol=1e-12)
    np.testing.assert_allclose(found[1], dragan_oracle(dataclasses.replace(
        inputs, visible=inputs.visible[[1]]))[0], atol=1e-12)


@pytest.mark.parametrize("spec", ["dragan:beta=2", "cost_difference", "heading", "last_k:k=3"])
@pytest.mark.parametrize(("angle", "shift", "mirror"), [(0.7, (3.0, -120.0), False),
                                                        (2.9, (-40.0, 8.0), True)])
def test_scores_under_each_model_are_invariant_under_moving_the_scenario(spec, angle, shift,
                                                                        mirror):
    s = scenario_file.load("fig4-decoy")
    order = [2, 0, 1]
    moved = transform(s, angle, shift, mirror, order)
    paths = random_paths(s, 5)
    model = registry.parse(spec)
    a = scores.evaluate(s, paths, observer_model=model)
    b = scores.evaluate(moved, paths @ rotation(angle, mirror).T + shift, observer_model=model)
    np.testing.assert_allclose(b.beliefs, a.beliefs[..., order], atol=1e-7)
    for name in ("J", "J_decoy", "J_ambiguous"):
        np.testing.assert_allclose(getattr(b.objectives, name), getattr(a.objectives, name),
                                   atol=1e-7)


def test_a_scenario_observer_uses_its_model():
    s = scenario_file.load("fig4-decoy")
    text = scenario_file.shipped_text("fig4-decoy")
    marked = text.replace('motive = -1.0', 'motive = -1.0\nmodel = "cost_difference"\n'
                          'model_params = {beta = 2}', 1)
    assert marked != text
    t = scenario_file.loads(marked)
    o = next(i for i, obs in enumerate(t.observers) if obs.model == "cost_difference")
    assert t.observers[o].model_params == (("beta", 2.0),)
    registry.check_scenario(t, "x.toml")
    paths = random_paths(s, 1)
    mine = scores.evaluate(t, paths)
    own = scores.evaluate(s, paths, observer_model=registry.make("cost_difference",
                                                                 {"beta": 2}))
    paper = scores.evaluate(s, paths)
    np.testing.assert_array_equal(mine.beliefs[o], own.beliefs[o])
    others = [i for i in range(len(s.observers)) if i != o]
    np.testing.assert_array_equal(mine.beliefs[others], paper.beliefs[others])


def test_bad_names_and_parameters_list_the_valid_ones():
    with pytest.raises(registry.ModelError, match=r"expected one of dragan, cost_difference, "
                                                  "heading, last_k"):
        registry.parse("bayes")
    with pytest.raises(registry.ModelError, match=r"model_params.gamma = 1: not a parameter "
                                                  r"of heading \(valid parameters: beta\)"):
        registry.parse("heading:gamma=1")
    with pytest.raises(registry.ModelError, match=r"model_params.k = 0: expected an integer"):
        registry.parse("last_k:k=0")
    with pytest.raises(registry.ModelError, match=r"model_params.beta = 'x': expected a number"):
        registry.parse("dragan:beta=x")
    with pytest.raises(registry.ModelError, match=r"model_params.beta = -1"):
        registry.make("cost_difference", {"beta": -1})


def test_a_scenario_with_a_bad_model_names_the_field():
    text = scenario_file.shipped_text("fig4-decoy").replace(
        'motive = -1.0', 'motive = -1.0\nmodel = "bayes"', 1)
    s = scenario_file.loads(text)
    index = next(i for i, o in enumerate(s.observers) if o.model == "bayes")
    with pytest.raises(ScenarioError) as caught:
        registry.check_scenario(s, "f.toml")
    assert str(caught.value) == (f"f.toml: observers[{index}].model = 'bayes': expected one "
                                 "of dragan, cost_difference, heading, last_k")
    text = scenario_file.shipped_text("fig4-decoy").replace(
        'motive = -1.0', 'motive = -1.0\nmodel = "last_k"\nmodel_params = {k = 2.5}', 1)
    with pytest.raises(ScenarioError, match=rf"f.toml: observers\[{index}\].model_params.k = "
                                            r"2.5: expected an integer >= 1"):
        registry.check_scenario(scenario_file.loads(text), "f.toml")
    with pytest.raises(ScenarioError, match=r"model_params = 2: expected a table of numbers"):
        scenario_file.loads(scenario_file.shipped_text("fig4-decoy").replace(
            'motive = -1.0', 'motive = -1.0\nmodel_params = 2', 1))


def test_measured_headings_reach_the_heading_model_through_every_scoring_path():
    s = scenario_file.load("fig4-decoy")
    path = random_paths(s, 4, k=1)[0]
    times = np.linspace(0.0, 10.0, len(path))
    towards_decoy = np.arctan2(*(s.goal_positions[s.decoy_index] - path).T[::-1])
    text = scenario_file.shipped_text("fig4-decoy").replace(
        'motive = -1.0', 'motive = -1.0\nmodel = "heading"', 1)
    t = scenario_file.loads(text)
    o = next(i for i, obs in enumerate(t.observers) if obs.model == "heading")
    # Measured headings pointing at the decoy: the heading observer leans to it.
    own = scores.executed_evaluation(t, times, path, n_waypoints=len(path))
    measured = scores.executed_evaluation(t, times, path, n_waypoints=len(path),
                                          headings=towards_decoy)
    assert measured.scores.illeg_decoy[o] > own.scores.illeg_decoy[o]
    live = scores.live_evaluation(t, path, times, duration=10.0, n_waypoints=len(path),
                                  headings=towards_decoy)
    direct_call = scores.evaluate(t, path, times=times, headings=towards_decoy,
                                  remaining=belief.timed_remaining_steps(
                                      times, duration=10.0, n_waypoints=len(path)))
    np.testing.assert_array_equal(live.beliefs, direct_call.beliefs)
    # Dragan's observers ignore headings.
    others = [i for i in range(len(t.observers)) if i != o]
    np.testing.assert_array_equal(measured.beliefs[others], own.beliefs[others])


def test_model_params_given_as_a_mapping_are_kept_hashable():
    s = scenario_file.load("fig3a")
    o = dataclasses.replace(s.observers[0], model="last_k", model_params={"k": 3, "beta": 2.0})
    assert o.model_params == (("beta", 2.0), ("k", 3))
    hash(o)


@dataclasses.dataclass(frozen=True)
class Uniform:
    """A plug-in model for the registry test: the prior from the first sight on."""

    name: ClassVar[str] = "uniform"
    parameters: ClassVar[dict[str, str]] = {"weight": "a number (unused)"}
    weight: float = 1.0

    def beliefs(self, inputs: BeliefInputs) -> np.ndarray:
        seen = np.logical_or.accumulate(inputs.visible, axis=-1)
        prior = np.exp(inputs.log_prior)
        return np.where(seen[..., None], prior, 0.0)


@pytest.fixture
def plugin(monkeypatch):
    from importlib import metadata

    found = [metadata.EntryPoint("uniform", "test_observer_models:Uniform",
                                 registry.ENTRY_POINT_GROUP),
             metadata.EntryPoint("broken", "no_such_module:Model", registry.ENTRY_POINT_GROUP)]
    monkeypatch.setattr(metadata, "entry_points",
                        lambda group: found if group == registry.ENTRY_POINT_GROUP else [])
    for cached in (registry._plugins, registry.model_class, registry._make):
        cached.cache_clear()
    yield
    for cached in (registry._plugins, registry.model_class, registry._make):
        cached.cache_clear()


def test_a_plugin_model_is_found_by_name_through_its_entry_point(plugin):
    assert registry.names() == ("dragan", "cost_difference", "heading", "last_k", "broken",
                                "uniform")
    model = registry.parse("uniform:weight=2")
    s = scenario_file.load("fig4-decoy")
    e = scores.evaluate(s, random_paths(s, 0, k=2), observer_model=model)
    seen = np.logical_or.accumulate(e.visible, axis=-1)
    np.testing.assert_allclose(e.beliefs[seen], 1.0 / 3.0)
    assert {registry.spec(model)} == set(e.models) == {"uniform:weight=2"}
    with pytest.raises(registry.ModelError, match=r"broken.*failed to load: "
                                                  r"ModuleNotFoundError"):
        registry.parse("broken")
