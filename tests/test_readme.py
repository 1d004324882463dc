"""The README's two set-up commands and CI stay in step."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    return re.findall(r"```bash\n(.*?)\n```", (ROOT / "README.md").read_text())


def test_readme_opens_with_two_commands_and_ci_runs_the_second_verbatim():
    text = (ROOT / "README.md").read_text()
    commands = readme_commands()
    assert len(commands) >= 2
    # The two commands come first, before any other section.
    assert text.index(commands[1]) < text.index("\n## ") if "\n## " in text else True
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert commands[1] in ci


@pytest.mark.slow
def test_the_readmes_python_example_runs(tmp_path, monkeypatch):
    """The README's Python example, as printed, runs (in a scratch folder: it writes runs/)."""
    (code,) = re.findall(r"```python\n(.*?)\n```", (ROOT / "README.md").read_text(), re.S)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert sorted(p.name for p in (tmp_path / "runs" / "from-python").iterdir()) == [
        ".dubious-sim", "figure.png", "plan.json", "recording.rrd", "tracking.json",
        "trajectory.csv"]
