"""`evaluate --observer-model` and the scenario's model fields at the command line
(docs/method.md section 15, docs/formats.md section 1)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dubious_sim.observers import scores
from dubious_sim.observers.models import registry
from dubious_sim.planning import planner
from dubious_sim.world import scenario_file


@pytest.fixture
def line_file(workdir):
    s = scenario_file.load("fig4-decoy")
    path = workdir / "line.json"
    path.write_text(json.dumps(planner.straight_line(s.start, s.goal_position, 40).tolist()))
    return path


@pytest.mark.parametrize("spec", ["dragan", "dragan:beta=2", "cost_difference:beta=2",
                                  "heading", "last_k:k=3"])
def test_evaluate_scores_every_observer_under_the_model(run_cli, line_file, spec):
    status, out, err = run_cli("evaluate", "fig4-decoy", "--waypoints", line_file,
                               "--observer-model", spec)
    assert status == 0, err
    report = json.loads(out)
    s = scenario_file.load("fig4-decoy")
    model = registry.parse(spec)
    expected = scores.evaluate(s, np.array(json.loads(line_file.read_text())),
                               observer_model=model)
    assert report["objectives"]["J_decoy"] == float(expected.objectives.J_decoy)
    assert {o["model"] for o in report["observers"]} == {registry.spec(model)}


def test_evaluate_without_a_model_keeps_the_paper_scores(run_cli, line_file):
    status, out, _ = run_cli("evaluate", "fig4-decoy", "--waypoints", line_file)
    paper = json.loads(out)
    status2, out2, _ = run_cli("evaluate", "fig4-decoy", "--waypoints", line_file,
                               "--observer-model", "dragan:beta=1")
    assert status == status2 == 0
    assert json.loads(out2) == paper
    assert {o["model"] for o in paper["observers"]} == {"dragan:beta=1"}


@pytest.mark.parametrize(("spec", "message"), [
    ("bayes", "--observer-model bayes: model = 'bayes': expected one of dragan, "
              "cost_difference, heading, last_k"),
    ("heading:gamma=1", "--observer-model heading:gamma=1: model_params.gamma = 1: not a "
                        "parameter of heading (valid parameters: beta)"),
    ("last_k:k=0", "--observer-model last_k:k=0: model_params.k = 0: expected an integer >= 1 "
                   "(visible steps remembered)"),
    ("cost_difference:beta=-2", "--observer-model cost_difference:beta=-2: model_params.beta "
                                "= -2: expected a number > 0 (rationality) [1/m]"),
])
def test_a_bad_model_exits_2_with_the_valid_ones(run_cli, line_file, spec, message):
    status, out, err = run_cli("evaluate", "fig4-decoy", "--waypoints", line_file,
                               "--observer-model", spec)
    assert (status, out, err) == (2, "", message + "\n")


def test_a_scenario_with_a_bad_model_exits_2(run_cli, workdir, line_file):
    text = scenario_file.shipped_text("fig4-decoy").replace(
        'motive = -1.0', 'motive = -1.0\nmodel = "heading"\nmodel_params = {k = 3}', 1)
    (workdir / "bad.toml").write_text(text)
    index = next(i for i, o in enumerate(scenario_file.loads(text).observers)
                 if o.model == "heading")
    expected = (f"bad.toml: observers[{index}].model_params.k = 3.0: not a parameter of "
                "heading (valid parameters: beta)\n")
    for command in (["validate", "bad.toml"], ["evaluate", "bad.toml", "--waypoints",
                                               line_file], ["plan", "bad.toml"]):
        assert run_cli(*command) == (2, "", expected)
