"""`dubious-sim generate`: random suites that are the same for the same seed, every file valid,
start and goals in free space, some observer sees the shortest path; bad options refused."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from dubious_sim import cli
from dubious_sim.experiments import generate
from dubious_sim.observers import visibility
from dubious_sim.world import free_space, precomputed, scenario_file

ROOT = Path(__file__).resolve().parents[1]

SUITES = [
    generate.SuiteSettings(count=6, seed=3),
    generate.SuiteSettings(count=6, seed=4, goals=5, observers=4, obstacles=3),
    generate.SuiteSettings(count=6, seed=5, goals=2, observers=1, obstacles=4, sensors=True),
    generate.SuiteSettings(count=3, seed=6, goals=12, observers=16, obstacles=12, sensors=True),
]


def toml_files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob("*.toml"))}


def test_the_same_seed_gives_the_same_files_byte_for_byte(run_cli, workdir):
    args = ("--count", 5, "--seed", 11, "--obstacles", 2, "--sensors")
    assert run_cli("generate", "a", *args)[0] == 0
    assert run_cli("generate", "b", *args)[0] == 0
    first, second = toml_files(workdir / "a"), toml_files(workdir / "b")
    assert len(first) == 5 and first == second
    assert run_cli("generate", "c", "--count", 5, "--seed", 12, "--obstacles", 2,
                   "--sensors")[0] == 0
    assert not set(toml_files(workdir / "c").values()) & set(first.values())


def test_scenario_k_does_not_depend_on_the_suite_size():
    small = generate.generate(generate.SuiteSettings(count=2, seed=9, obstacles=1))
    large = generate.generate(generate.SuiteSettings(count=4, seed=9, obstacles=1))
    assert [g.text for g in small] == [g.text for g in large[:2]]
    assert len({g.text for g in large}) == 4


@pytest.mark.parametrize("settings", SUITES, ids=lambda s: f"seed{s.seed}")
def test_every_generated_scenario_is_valid_and_watched(settings):
    for g in generate.generate(settings):
        s = scenario_file.loads(g.text, label=g.name)  # the file's own checks
        assert s == g.scenario and s.name == g.name
        assert len(s.goals) == settings.goals and len(s.observers) == settings.observers
        assert len(s.obstacles) == settings.obstacles
        assert all((o.sensor is not None) == settings.sensors for o in s.observers)
        if settings.observers >= 2:
            assert {o.positive for o in s.observers} == {True, False}
        assert s.decoy_goal is not None and s.decoy_goal != s.true_goal
        space = precomputed.of(s).space
        ends = np.array([s.start, *[goal.position for goal in s.goals]])
        if s.obstacles:  # start and goals in free space, with room to spare
            assert (free_space.clearances(space, ends) >= s.robot.radius).all()
        assert free_space.in_bounds(space, ends).all()
        path = precomputed.initial_path(s)
        assert free_space.collision_free(space, path)
        assert visibility.masks(s, path).any(axis=-1).any(), "no observer sees the path"


def test_every_file_validates_on_the_command_line(run_cli, workdir):
    assert run_cli("generate", "suite", "--count", 4, "--seed", 2, "--obstacles", 2,
                   "--observers", 3)[0] == 0
    files = sorted((workdir / "suite").glob("*.toml"))
    assert [f.name for f in files] == [f"gen-2-000{k}.toml" for k in range(1, 5)]
    for f in files:
        status, out, err = run_cli("validate", f)
        assert status == 0 and "3 observers" in out and not err


def test_an_existing_folder_is_refused_and_left_alone(run_cli, workdir):
    (workdir / "suite").mkdir()
    (workdir / "suite" / "mine.txt").write_text("keep")
    status, _, err = run_cli("generate", "suite", "--count", 2)
    assert status == 2
    assert err == ("suite: already exists; choose another DIR or pass --force to replace "
                   "it\n")  # generate has no --out: its folder is the argument DIR
    assert (workdir / "suite" / "mine.txt").read_text() == "keep"


def test_force_replaces_a_suite_this_tool_wrote(run_cli, workdir):
    assert run_cli("generate", "suite", "--count", 2, "--seed", 1)[0] == 0
    assert run_cli("generate", "suite", "--count", 3, "--seed", 1, "--force")[0] == 0
    assert len(toml_files(workdir / "suite")) == 3


@pytest.mark.parametrize(("args", "message"), [
    (("--count", "0"), "argument --count: 0: expected an integer number of scenarios in "
                       "[1, 10000]"),
    (("--count", "2", "--goals", "1"), "argument --goals: 1: expected an integer number of "
                                       "goals in [2, 12]"),
    (("--count", "2", "--obstacles", "13"), "argument --obstacles: 13: expected an integer "
                                            "number of obstacles in [0, 12]"),
    (("--count", "2", "--observers", "x"), "argument --observers: 'x': expected an integer "
                                           "number of observers"),
])
def test_bad_options_are_one_line_and_exit_2(run_cli, args, message):
    status, _, err = run_cli("generate", "suite", *args)
    assert status == 2
    assert err == f"dubious-sim generate: {message} (see dubious-sim generate --help)\n"


def test_the_command_line_caps_are_the_generators():
    assert (cli.MAX_COUNT, cli.MAX_GOALS, cli.MAX_OBSERVERS, cli.MAX_OBSTACLES) == (
        generate.MAX_COUNT, generate.MAX_GOALS, generate.MAX_OBSERVERS, generate.MAX_OBSTACLES)


def test_settings_are_checked_in_python_too():
    with pytest.raises(Exception, match=r"SuiteSettings.goals = 1: expected an integer in "
                                        r"\[2, 12\]"):
        generate.SuiteSettings(count=1, goals=1)
    from dubious_sim import pipeline

    with pytest.raises(Exception, match=r"GenerateOptions.count = 0: expected an integer"):
        pipeline.GenerateOptions(count=0)


def test_the_shipped_example_suite_is_what_generate_writes():
    shipped = {p.name: p.read_text("utf-8") for p in (ROOT / "examples" / "suite").glob("*.toml")}
    made = generate.generate(generate.SuiteSettings(count=50, seed=0))
    assert shipped == {f"{g.name}.toml": g.text for g in made}


def test_help():
    with pytest.raises(SystemExit) as stop:
        cli.main(["generate", "--help"])
    assert stop.value.code == 0


def test_draws_are_retried_until_valid():
    # Many obstacles and goals: some draws fail (no way through, no room) and are drawn again.
    s = generate.SuiteSettings(count=8, seed=1, goals=12, obstacles=12)
    draws = [g.draws for g in generate.generate(s)]
    assert max(draws) > 1


def test_the_readme_command_works_on_a_fresh_clone_of_the_shipped_suite(run_cli, workdir):
    """A clone has examples/suite but no manifest (it records the original folder's inode):
    `generate examples/suite --count 50 --seed 0 --force` must pass, and change nothing."""
    shutil.copytree(ROOT / "examples" / "suite", workdir / "examples" / "suite")
    before = toml_files(workdir / "examples" / "suite")
    status, out, err = run_cli("generate", "examples/suite", "--count", 50, "--seed", 0,
                               "--force")
    assert (status, err) == (0, "")
    assert out == ("examples/suite/: 50 scenarios (gen-0-0001.toml ... gen-0-0050.toml), "
                   "seed 0\n")
    assert toml_files(workdir / "examples" / "suite") == before
    assert sorted(p.name for p in (workdir / "examples").iterdir()) == ["suite"]


@pytest.mark.parametrize("change", ["edit", "extra", "missing", "other seed"])
def test_a_folder_that_is_not_exactly_the_suite_is_still_refused(run_cli, workdir, change):
    suite = workdir / "suite"
    shutil.copytree(ROOT / "examples" / "suite", suite)
    seed = 0
    if change == "edit":
        (suite / "gen-0-0007.toml").write_text((suite / "gen-0-0007.toml").read_text() + "#\n")
    elif change == "extra":
        (suite / "notes.txt").write_text("mine")
    elif change == "missing":
        (suite / "gen-0-0050.toml").unlink()
    else:
        seed = 1
    before = {p.name: p.read_bytes() for p in suite.iterdir()}
    status, _, err = run_cli("generate", "suite", "--count", 50, "--seed", seed, "--force")
    assert (status, err) == (2, "suite: exists and is not a dubious-sim result folder; "
                                "refusing to replace it, even with --force\n")
    assert {p.name: p.read_bytes() for p in suite.iterdir()} == before


def test_progress_estimates_the_time_left(workdir):
    from dubious_sim import pipeline

    events = []
    pipeline.generate("suite", pipeline.GenerateOptions(count=3, seed=2), progress=events.append)
    assert [(e.done, e.total) for e in events] == [(0, 3), (1, 3), (2, 3)]
    assert events[0].eta_s is None and all(e.eta_s >= 0 for e in events[1:])
