"""pi_d1..pi_d4 as planners by name (`[planner] method`, `--method`; docs/method.md section 17)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dubious_sim import cli
from dubious_sim.observers import dpp_measures
from dubious_sim.planning import deceptive_grid, registry
from dubious_sim.world import scenario_file

DRL = Path(__file__).parent / "data" / "drl"


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    status = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.fixture
def grid_scenario(tmp_path, capsys) -> Path:
    out = tmp_path / "empty-2.toml"
    assert run_cli(capsys, "convert", DRL / "empty.map", "--problem", f"{DRL / 'drl.GR'}:2",
                   "--out", out)[0] == 0
    return out


def test_the_strategies_are_registered_by_name():
    for name in deceptive_grid.STRATEGIES:
        assert name in registry.names() and registry.planner_for(name).name == name


@pytest.mark.parametrize("name", list(deceptive_grid.STRATEGIES))
def test_plan_with_a_strategy_by_name(name, grid_scenario, tmp_path, capsys):
    out = tmp_path / name
    status, _, err = run_cli(capsys, "plan", grid_scenario, "--method", name, "--out", out,
                             "--quiet")
    assert status == 0, err
    record = json.loads((out / "plan.json").read_text())
    truth = dpp_measures.grid_of(scenario_file.load(grid_scenario))
    cells = deceptive_grid.STRATEGIES[name](truth).cells
    assert record["method"] == name
    assert record["waypoints"] == deceptive_grid.waypoints(cells, 49).tolist()
    assert record["dpp"]["ldp"] == pytest.approx(
        dpp_measures.measures(truth, deceptive_grid.waypoints(cells, 49)).ldp)


def test_a_strategy_refuses_a_scenario_that_is_not_a_grid(tmp_path, capsys):
    status, out, err = run_cli(capsys, "plan", "fig4-decoy", "--method", "pi_d2", "--out",
                               tmp_path / "p", "--quiet")
    assert (status, out) == (2, "")
    assert err == ("fig4-decoy.toml: planner.method = 'pi_d2': expected a grid scenario "
                   "(docs/formats.md section 11: as `dubious-sim convert MAP.map --problem "
                   "FILE.GR:K` writes it)\n")
