"""The DUBIOUS authors' experiment files as scenarios, and `convert` (docs/formats.md 10).

tests/data/dubious_authors holds the authors' 22 files (Apache-2.0, SOURCE.md there).
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from dubious_sim import cli
from dubious_sim.planning import planner
from dubious_sim.world import foreign, scenario_file

AUTHORS = Path(__file__).parent / "data" / "dubious_authors"
FILES = sorted(AUTHORS.glob("exp_*.json"))


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    status = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_the_authors_published_22_files():
    assert len(FILES) == 22


def _expected(data: dict, stem: str) -> dict:
    """What each scenario field must be, read off the JSON by the mapping of formats.md 9."""
    env, stomp, legibility = data["env"], data["stomp"], data["legibility"]
    xmin, xmax, ymin, ymax = env["bounds"]
    observers = [(f"O{i + 1}", float(o[2]), tuple(tuple(map(float, v)) for v in o[3:]))
                 for i, o in enumerate(env["observers"])]
    if not observers:
        observers = [("nobody", 0.0, ((xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)))]
    decoy = legibility["decoy_goal_idx"]
    return {
        "name": stem,
        "bounds": (xmin, ymin, xmax, ymax),
        "start": tuple(map(float, data["planner"]["start_position"])),
        "goals": [(f"G{i + 1}", tuple(map(float, g))) for i, g in enumerate(env["goals"])],
        "true_goal": f"G{data['planner']['goal_idx'] + 1}",
        "decoy_goal": None if decoy is None else f"G{decoy + 1}",
        "strategy": {1.0: "decoy", -1.0: "ambiguous"}[legibility["alpha_opp"]],
        "observers": observers,
        "planner": {"waypoints": stomp["n_waypoints"], "rollouts": stomp["k_noisy_paths"],
                    "noise_divisor": float(stomp["r_inv_scaling"]),
                    "temperature": float(stomp["lambda_reg"]), "iterations": stomp["max_iter"],
                    "seed": data["seed"], "normalize": "motive",
                    "path_length_weight": float(legibility["alpha_pathlength"])},
    }


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_every_file_validates_and_converts_field_for_field(path, tmp_path, capsys):
    data = json.loads(path.read_text())
    s = scenario_file.load(path)
    want = _expected(data, path.stem)
    assert s.name == want["name"]
    assert s.bounds == want["bounds"] and s.start == want["start"]
    assert [(g.name, g.position, g.prior) for g in s.goals] == [(n, p, 1.0)
                                                                for n, p in want["goals"]]
    assert (s.true_goal, s.decoy_goal, s.strategy) == (want["true_goal"], want["decoy_goal"],
                                                       want["strategy"])
    assert [(o.name, o.motive, o.region) for o in s.observers] == want["observers"]
    assert all(o.sensor is None for o in s.observers)
    assert s.obstacles == () and len(data["env"]["obstacles"]) == 0
    for key, value in want["planner"].items():
        assert getattr(s.planner, key) == value, key
    # Every other field keeps its default.
    rest = dataclasses.replace(s.planner, **{k: getattr(scenario_file.PlannerSettings(), k)
                                             for k in want["planner"]})
    assert rest == scenario_file.PlannerSettings()
    assert (s.robot, s.duration, s.replan_period) == (scenario_file.RobotLimits(), None, None)
    # convert writes a TOML file that reads back as the same scenario.
    out = tmp_path / f"{path.stem}.toml"
    status, stdout, err = run_cli(capsys, "convert", path, "--out", out)
    assert (status, err) == (0, "")
    assert stdout.startswith(f"{out}: scenario {path.stem} (")
    tomllib.loads(out.read_text())
    assert scenario_file.load(out) == s


def test_a_file_whose_id_differs_from_its_name_is_named_by_the_file():
    s = scenario_file.load(AUTHORS / "exp_6b.json")
    assert json.loads((AUTHORS / "exp_6b.json").read_text())["id"] == "exp_6"
    assert s.name == "exp_6b" and s.description.endswith("(file exp_6b.json, id exp_6)")


def test_every_file_plans():
    lengths = []
    for path in FILES:
        s = scenario_file.load(path)
        short = dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=3))
        found = planner.plan(short)
        assert found.waypoints.shape == (s.planner.waypoints, 2)
        assert np.allclose(found.waypoints[0], s.start)
        assert np.allclose(found.waypoints[-1], s.goal_position)
        lengths.append(len(found.waypoints))
    assert len(lengths) == 22


def test_plan_takes_a_json_file(tmp_path, capsys):
    status, _, err = run_cli(capsys, "plan", AUTHORS / "exp_12.json", "--iterations", "5",
                               "--out", tmp_path / "p", "--quiet")
    assert status == 0, err
    record = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert record["scenario"] == "exp_12" and record["settings"]["normalize"] == "motive"


def _write(tmp_path: Path, data) -> Path:
    path = tmp_path / "exp_x.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def _small() -> dict:
    return {"id": "exp_x", "english": "small", "seed": 1,
            "env": {"bounds": [-8, 8, -6, 6], "goals": [[4, 2], [4, -2]],
                    "observers": [[0, 0, -1, [-3, -4], [0, -4], [0, 4]]], "obstacles": []},
            "stomp": {"n_waypoints": 20, "k_noisy_paths": 10, "r_inv_scaling": 10000,
                      "lambda_reg": 0.1, "max_iter": 10},
            "planner": {"start_position": [-6, 0], "goal_idx": 1},
            "legibility": {"alpha_opp": -1.0, "alpha_pathlength": 0.5, "decoy_goal_idx": 0}}


def test_a_small_file_of_the_same_format(tmp_path):
    s = scenario_file.load(_write(tmp_path, _small()))
    assert s.strategy == "ambiguous" and s.planner.path_length_weight == 0.5
    assert s.observers[0].region == ((-3.0, -4.0), (0.0, -4.0), (0.0, 4.0))
    assert s.goals[1].position == (4.0, -2.0) and s.true_goal == "G2"


def _bad(change):
    data = _small()
    change(data)
    return data


BAD = [
    ("{not json", "exp_x.json: not valid JSON: Expecting property name enclosed in double "
     "quotes: line 1 column 2 (char 1)"),
    ('{"id": NaN}', "exp_x.json: not valid JSON: NaN is not a number JSON allows"),
    ([1, 2], "exp_x.json: the file = [1, 2]: expected a JSON object"),
    # json keeps the last of a repeated key silently; the TOML reader refuses a repeat
    (json.dumps(_small()).replace('"id":', '"id": "first", "id":'),
     "exp_x.json: id: given twice; expected each key once in an object"),
    (json.dumps(_small()).replace('"max_iter":', '"max_iter": 1, "max_iter":'),
     "exp_x.json: stomp.max_iter: given twice; expected each key once in an object"),
    ('{"env": {"goals": [[0, 0], {"a": 1, "\\u001b": 2, "\\u001b": 3}]}}',
     "exp_x.json: env.goals[1].'\\x1b': given twice; expected each key once in an object"),
    (_bad(lambda d: d.pop("env")), "exp_x.json: env: missing; expected a value (see "
     "docs/formats.md section 10)"),
    (_bad(lambda d: d.update(extra=1)), "exp_x.json: unknown key 'extra' (valid keys: id, "
     "english, seed, env, stomp, planner, legibility)"),
    (_bad(lambda d: d["env"].update(bounds=[1, 2, 3])), "exp_x.json: env.bounds = [1, 2, 3]: "
     "expected a list of 4 numbers"),
    (_bad(lambda d: d["planner"].update(goal_idx=2)), "exp_x.json: planner.goal_idx = 2: "
     "expected a goal index in 0..1"),
    (_bad(lambda d: d["legibility"].update(alpha_opp=0.5)), "exp_x.json: "
     "legibility.alpha_opp = 0.5: expected 1 (mislead: decoy) or -1 (avoid: ambiguous)"),
    (_bad(lambda d: d["legibility"].update(alpha_pathlength=-1)), "exp_x.json: "
     "legibility.alpha_pathlength = -1: must be >= 0"),
    (_bad(lambda d: d["env"]["observers"][0].__setitem__(2, "x")), "exp_x.json: "
     "env.observers[0][2] = 'x': expected a number"),
    (_bad(lambda d: d["env"]["observers"][0].__setitem__(2, 2)), "exp_x.json: "
     "observers[0].motive = 2.0: must lie in [-1, 1]"),
    (_bad(lambda d: d["env"]["observers"].__setitem__(0, [0, 0, 1, [1, 1]])), "exp_x.json: "
     "env.observers[0] = [0, 0, 1, [1, 1]]: expected [x, y, motive, [x, y], [x, y], [x, y], "
     "...] (at least 3 vertices)"),
    (_bad(lambda d: d["stomp"].update(n_waypoints=2)), "exp_x.json: planner.waypoints = 2: "
     "must be >= 3"),
    (_bad(lambda d: d["legibility"].update(decoy_goal_idx=None)), "exp_x.json: "
     "task.decoy_goal: missing; expected a goal name, since observers[0] (O1) has a negative "
     "motive"),
]


@pytest.mark.parametrize(("data", "message"), BAD, ids=range(len(BAD)))
def test_bad_files_exit_2_with_one_line(data, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = _write(tmp_path, data)
    for argv in (["validate", path.name], ["convert", path.name, "--out", "x.toml"]):
        status, out, err = run_cli(capsys, *argv)
        assert (status, out, err) == (2, "", message + "\n")
    assert not (tmp_path / "x.toml").exists()


def test_convert_refuses_to_overwrite_unless_forced(tmp_path, capsys):
    out = tmp_path / "x.toml"
    out.write_text("mine")
    status, _, err = run_cli(capsys, "convert", AUTHORS / "exp_3.json", "--out", out)
    assert status == 2 and err == (f"{out}: already exists; choose another --out or pass "
                                   "--force to replace it\n")
    assert out.read_text() == "mine"
    assert run_cli(capsys, "convert", AUTHORS / "exp_3.json", "--out", out, "--force")[0] == 0
    assert scenario_file.load(out).name == "exp_3"


def test_convert_never_writes_over_its_source(tmp_path, capsys):
    source = tmp_path / "exp_3.json"
    source.write_bytes((AUTHORS / "exp_3.json").read_bytes())
    status, _, err = run_cli(capsys, "convert", source, "--out", source, "--force")
    assert (status, err) == (2, f"{source}: is the file being converted; choose another --out\n")
    assert source.read_bytes() == (AUTHORS / "exp_3.json").read_bytes()


def test_convert_needs_a_known_format(tmp_path):
    with pytest.raises(scenario_file.ScenarioError, match=r"expected an authors' \.json file"):
        foreign.convert(tmp_path / "x.txt")


def test_a_sweep_takes_a_json_file(tmp_path, capsys):
    (tmp_path / "exp_12.json").write_bytes((AUTHORS / "exp_12.json").read_bytes())
    (tmp_path / "sweep.toml").write_text('scenarios = ["exp_12.json"]\nsimulate = false\n'
                                         "[grid]\nseed = [0]\niterations = [5]\n"
                                         "rollouts = [10]\n")
    status, _, err = run_cli(capsys, "sweep", tmp_path / "sweep.toml", "--out",
                             tmp_path / "out", "--quiet")
    assert status == 0, err
    rows = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(rows) == 2 and "exp_12" in rows[1] and ",ok," in rows[1]
