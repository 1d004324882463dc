"""Shared fixtures: a valid base scenario text to break one field at a time, and an in-process
`dubious-sim` runner that checks a failed command leaves nothing behind."""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import settings

from dubious_sim import cli

BASE_TOML = """\
name = "base"
description = "A valid scenario; each bad-input test breaks it in one place."

[environment]
bounds = [-8.0, -6.0, 8.0, 6.0]
start = [-6.0, 0.0]

[[goals]]
name = "G1"
position = [4.0, 4.0]

[[goals]]
name = "G2"
position = [4.0, 0.0]

[[goals]]
name = "G3"
position = [4.0, -4.0]

[task]
true_goal = "G3"
decoy_goal = "G1"
strategy = "decoy"

[[observers]]
name = "green"
motive = 1.0
box = [-3.0, -5.0, 1.0, 5.0]

[[observers]]
name = "red"
motive = -1.0
region = [[-1.0, -4.0], [3.0, -4.0], [3.0, 4.0], [-1.0, 4.0]]

[planner]
waypoints = 40
iterations = 1000
rollouts = 100
temperature = 0.1
noise_divisor = 10000.0
weighting = "softmax"
normalize = "count"
seed = 0

[robot]
max_velocity = [1.0, 1.0]
max_acceleration = [2.0, 2.0]
max_jerk = [10.0, 10.0]
"""


# The suite plans with the cache of existing paths off (a test that wants it gives it a
# folder of its own): no test reads what another wrote, and none writes to ~/.cache.
os.environ.setdefault("DUBIOUS_SIM_CACHE_DIR", "off")


def edit(text: str, *edits: tuple[str, str]) -> str:
    """Apply (old, new) replacements; each `old` must occur exactly once, so a typo in a test
    fails loudly instead of silently testing the unedited file."""
    for old, new in edits:
        assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times, expected once"
        text = text.replace(old, new)
    return text


@pytest.fixture(scope="session")
def base_toml() -> str:
    """The valid base scenario (session-scoped so hypothesis tests may use it)."""
    return BASE_TOML


@pytest.fixture(scope="session")
def edited() -> Callable[..., str]:
    """edited(*edits, text=BASE_TOML) -> the text with each (old, new) applied (see `edit`)."""

    def apply(*edits: tuple[str, str], text: str = BASE_TOML) -> str:
        return edit(text, *edits)

    return apply


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """tmp_path as the current folder, so messages name files as the tests wrote them."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def scenario_file(workdir: Path) -> Callable[..., str]:
    """write(*edits, text=BASE_TOML, name="s.toml") -> the file name, relative to `workdir`."""

    def write(*edits: tuple[str, str], text: str = BASE_TOML, name: str = "s.toml") -> str:
        (workdir / name).write_text(edit(text, *edits), encoding="utf-8")
        return name

    return write


@pytest.fixture
def run_cli(workdir: Path, capsys: pytest.CaptureFixture[str]) -> Callable[..., tuple]:
    """run(*args) -> (status, stdout, stderr) of `dubious-sim ARGS`, in-process, in `workdir`.

    On a non-zero status it also checks that no file or folder appeared (docs/formats.md section 5).
    """

    def run(*args: object) -> tuple[int, str, str]:
        before = set(workdir.rglob("*"))
        capsys.readouterr()
        status = cli.main([str(a) for a in args])
        out, err = capsys.readouterr()
        if status != 0:
            assert set(workdir.rglob("*")) == before, "a failed command left files behind"
        return status, out, err

    return run


@pytest.fixture(scope="session")
def reproduced(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, str, Path]:
    """`dubious-sim reproduce --quiet` run once for the session (about a minute and a half):
    (status, stdout, stderr, output folder)."""
    out = tmp_path_factory.mktemp("reproduce") / "rep"
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = cli.main(["reproduce", "--out", str(out), "--quiet"])
    return status, stdout.getvalue(), stderr.getvalue(), out


# CI runs hypothesis derandomized: the same examples every run, so a green run stays green;
# locally each run explores new examples.
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    settings.load_profile("ci")
