"""The default `dubious-sim run` (no scenario): the shipped decoy-fork planned by the direct
planner does what its strategy says to every observer (docs/method.md section 8): under the
decoy strategy the -1 observer ends believing the decoy, the +1 observer the true goal, in the
plan, in the executed trajectory at N uniform times and in the live beliefs the figure and the
recording show."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dubious_sim import cli
from dubious_sim.observers import metrics, scores
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

pytestmark = pytest.mark.slow  # the default run, end to end (its command, files and beliefs)

MARGIN = 0.1
"""The favoured goal leads every other by at least this much (seed 0 gives 0.24 and more)."""


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """`dubious-sim run --quiet` in an empty folder: the folder, stdout and stderr."""
    import contextlib
    import io
    import os

    here = tmp_path_factory.mktemp("default")
    out, err = io.StringIO(), io.StringIO()
    before = os.getcwd()
    os.chdir(here)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = cli.main(["run", "--quiet"])
    finally:
        os.chdir(before)
    assert status == 0, err.getvalue()
    return here / "runs" / cli.DEFAULT_SCENARIO, out.getvalue(), err.getvalue()


def wanted(s: Scenario, motive: float) -> str:
    """The goal the strategy wants an observer to believe: the decoy for a negative one."""
    return s.decoy_goal if motive < 0 else s.true_goal


def lead(belief: dict[str, float], goal: str) -> float:
    """How far `goal` leads every other goal."""
    return belief[goal] - max(v for k, v in belief.items() if k != goal)


def test_the_default_is_the_direct_demo(default_run):
    folder, out, err = default_run
    s = scenario_file.load(cli.DEFAULT_SCENARIO)
    assert s.planner.method == "direct" and s.strategy == "decoy"
    assert s.decoy_goal is not None
    assert {o.motive < 0 for o in s.observers} == {True, False}  # both kinds of observer
    assert out.startswith(f"{cli.DEFAULT_SCENARIO}: J = ")
    assert err == ""  # no note: the plan is above the straight path and every baseline
    plan = json.loads((folder / "plan.json").read_text("utf-8"))
    assert plan["method"] == "direct" and plan["direct"]["status"] == "improved"
    assert plan["comparison"]["below"] == []


def test_every_planned_final_belief_favours_what_the_strategy_says(default_run):
    folder, _, _ = default_run
    s = scenario_file.load(cli.DEFAULT_SCENARIO)
    plan = json.loads((folder / "plan.json").read_text("utf-8"))
    for o in plan["observers"]:
        assert o["final_belief"] is not None, o["name"]  # seen: a hidden robot deceives nobody
        assert lead(o["final_belief"], wanted(s, o["motive"])) >= MARGIN, o


def test_the_executed_and_live_beliefs_end_there_too(default_run):
    """What an observer watching the simulated robot infers: the trajectory at N uniform
    times (the executed objectives' samples), and every simulation sample (live beliefs)."""
    folder, _, _ = default_run
    s = scenario_file.load(cli.DEFAULT_SCENARIO)
    data = np.loadtxt(folder / "trajectory.csv", delimiter=",", skiprows=1)
    t, xy = data[:, 0], data[:, 7:9]
    executed = scores.executed_evaluation(s, t, xy, n_waypoints=s.planner.waypoints)
    for o in metrics.path_metrics(s, executed).observers:
        assert o.final_belief is not None, o.name
        assert lead(o.final_belief, wanted(s, o.motive)) >= MARGIN, o
    live = scores.live_evaluation(s, xy, t, duration=float(t[-1]),
                                  n_waypoints=s.planner.waypoints)
    for k, o in enumerate(s.observers):
        last = np.flatnonzero(live.visible[k])[-1]
        belief = dict(zip(s.goal_names, live.beliefs[k, last], strict=True))
        assert lead(belief, wanted(s, o.motive)) >= MARGIN, (o.name, belief)
    tracking = json.loads((folder / "tracking.json").read_text("utf-8"))
    plan = json.loads((folder / "plan.json").read_text("utf-8"))
    assert tracking["executed_objectives"]["J_decoy"] == pytest.approx(
        plan["objectives"]["J_decoy"], abs=0.05)  # rule 3
