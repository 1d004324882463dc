"""examples/plugin_planner: a planner package installed with pip is a method everywhere
(`plan`, `run` with the scenario's `[planner] method`, a sweep's grid); without it the method
is unknown, in one line listing the registered ones.

It is installed with the running interpreter's pip into a folder of its own (`--target`) that
the commands see through PYTHONPATH: the same discovery (importlib.metadata reads its
dist-info, the entry point names the class), while the shared environment, which other test
runs may be using at the time, stays as it is.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dubious_sim.world import scenario_file

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "plugin_planner"


def dubious_sim(*args: str, cwd: Path, site: Path | None) -> subprocess.CompletedProcess:
    """`dubious-sim ARGS` in a fresh process (entry points are read once per process)."""
    paths = ([str(site)] if site is not None else []) + [str(ROOT)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    return subprocess.run([sys.executable, "-m", "dubious_sim.cli", *args, "--quiet"],
                          cwd=cwd, env=env, capture_output=True, text=True, check=False)


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example installed by pip (a copy: the build writes beside the sources)."""
    work = tmp_path_factory.mktemp("plugin")
    source = work / "plugin_planner"
    shutil.copytree(EXAMPLE, source)
    target = work / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--no-build-isolation", "--no-index", "--target", str(target),
                    str(source)], check=True, capture_output=True)
    assert (target / "dubious_via_points").is_dir()
    return target


def scenario_with(folder: Path, method: str) -> Path:
    text, count = re.subn(r"^\[planner\][^\n]*\n", lambda m: f'{m[0]}method = "{method}"\n',
                          scenario_file.shipped_text("fig4-decoy"), flags=re.M)
    assert count == 1
    path = folder / "vias.toml"
    path.write_text(text, encoding="utf-8")
    return path


SWEEP = ('scenarios = ["fig4-decoy", "patrol-guard"]\n'
         '[grid]\nmethod = ["via-points", "dubious"]\niterations = [4]\nrollouts = [10]\n')


@pytest.mark.slow
def test_the_installed_plug_in_plans_runs_and_sweeps(site, tmp_path):
    done = dubious_sim("plan", "fig4-decoy", "--method", "via-points", "--iterations", "10",
                       "--out", "p", cwd=tmp_path, site=site)
    assert done.returncode == 0, done.stderr
    assert "strategy decoy, via-points planner" in done.stdout
    record = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert record["method"] == "via-points" and record["direct"] is None
    assert set(record["comparison"]["others"]) >= {"straight", "max-legible", "max-decoy"}

    scenario = scenario_with(tmp_path, "via-points")
    done = dubious_sim("run", str(scenario), "--iterations", "6", "--out", "r", cwd=tmp_path,
                       site=site)
    assert done.returncode == 0, done.stderr
    assert json.loads((tmp_path / "r" / "plan.json").read_text())["method"] == "via-points"
    assert (tmp_path / "r" / "recording.rrd").stat().st_size > 0

    (tmp_path / "sweep.toml").write_text(SWEEP)
    done = dubious_sim("sweep", "sweep.toml", "--out", "s", cwd=tmp_path, site=site)
    assert done.returncode == 0, done.stderr
    records = [json.loads(p.read_text()) for p in (tmp_path / "s" / "jobs").glob("*.json")]
    assert sorted(r["method"] for r in records) == ["dubious", "dubious", "via-points",
                                                    "via-points"]
    assert {r["status"] for r in records} == {"ok"}


@pytest.mark.slow
def test_without_the_plug_in_its_method_is_unknown_in_one_line(tmp_path):
    expected = "expected one of dubious, direct, pi_d1, pi_d2, pi_d3, pi_d4"
    done = dubious_sim("plan", "fig4-decoy", "--method", "via-points", "--out", "p",
                       cwd=tmp_path, site=None)
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr == ("dubious-sim plan: argument --method: 'via-points': "
                           f"{expected} (see dubious-sim plan --help)\n")
    scenario = scenario_with(tmp_path, "via-points")
    done = dubious_sim("run", str(scenario), "--out", "r", cwd=tmp_path, site=None)
    assert (done.returncode, done.stderr) == (
        2, f"{scenario}: planner.method = 'via-points': {expected}\n")
    (tmp_path / "sweep.toml").write_text(SWEEP)
    done = dubious_sim("sweep", "sweep.toml", "--out", "s", cwd=tmp_path, site=None)
    assert (done.returncode, done.stderr) == (
        2, f"sweep.toml: grid.method[0] = 'via-points': {expected}\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.toml", "vias.toml"]
