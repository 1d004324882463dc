"""What the command line writes as users meet it: figures in the format asked for, and a quiet
exit once nobody reads its output (`dubious-sim scenarios | head`)."""

from __future__ import annotations

import functools
import os
import subprocess
import sys

import pytest
from matplotlib.figure import Figure

from dubious_sim import cli, pipeline
from dubious_sim.errors import InputError
from dubious_sim.experiments import reproduction
from dubious_sim.review import figures

MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "svg": b"<?xml", "pdf": b"%PDF-"}


def test_run_writes_its_figure_in_the_format_asked_for(capsys, tmp_path):
    out = tmp_path / "r"
    assert cli.main(["run", "fig3a", "--iterations", "50", "--out", str(out), "--quiet",
                     "--figure-format", "svg"]) == 0
    stdout = capsys.readouterr().out
    assert f"results in {out}/: plan.json trajectory.csv tracking.json recording.rrd " \
           "figure.svg\n" in stdout
    assert sorted(p.name for p in out.iterdir()) == [
        ".dubious-sim", "figure.svg", "plan.json", "recording.rrd", "tracking.json",
        "trajectory.csv"]
    svg = (out / "figure.svg").read_bytes()
    assert svg.startswith(MAGIC["svg"]) and svg.rstrip().endswith(b"</svg>")


def test_the_default_format_is_png():
    assert pipeline.RunOptions().figure_format == "png"
    assert pipeline.ReproduceOptions().figure_format == "png"
    assert pipeline.run_files() == pipeline.RUN_FILES
    assert pipeline.run_files("pdf")[-1] == "figure.pdf"


@pytest.mark.parametrize("options", [pipeline.RunOptions, pipeline.ReproduceOptions])
def test_an_unknown_format_is_bad_input(options):
    with pytest.raises(InputError) as caught:
        options(figure_format="jpeg")
    assert str(caught.value) == (f"{options.__name__}.figure_format = 'jpeg': expected one of "
                                 "png, svg, pdf")


def test_an_unknown_format_on_the_command_line_is_one_line(capsys, tmp_path):
    assert cli.main(["run", "--figure-format", "gif", "--out", str(tmp_path / "r")]) == 2
    assert capsys.readouterr().err == ("dubious-sim run: argument --figure-format: 'gif': "
                                       "expected one of png, svg, pdf (see dubious-sim run "
                                       "--help)\n")
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_reproduce_writes_every_figure_in_the_format_asked_for(capsys, tmp_path, monkeypatch):
    # Two paper scenarios, no world ones: fig. 1's DUBIOUS plans are its baselines, bit for
    # bit (one full-observability observer), and fig1-legible carries the STOMP snapshots.
    monkeypatch.setattr(reproduction, "run", functools.partial(
        reproduction.run, ("fig1-legible", "fig1-decoy")))
    monkeypatch.setattr(reproduction, "run_world", functools.partial(reproduction.run_world, ()))
    monkeypatch.setattr(reproduction, "run_moving", functools.partial(reproduction.run_moving, ()))
    monkeypatch.setattr(reproduction, "run_teams", functools.partial(reproduction.run_teams, ()))
    drawn: list[Figure] = []
    save = figures._saved
    monkeypatch.setattr(figures, "_saved", lambda fig, fmt: drawn.append(fig) or save(fig, fmt))
    out = tmp_path / "rep"
    assert cli.main(["reproduce", "--out", str(out), "--quiet", "--figure-format", "pdf"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [".dubious-sim", "fig1-decoy.pdf", "fig1-legible.pdf",
                     "over-optimisation.pdf", "table.json", "table.md"]
    for name in names:
        if name.endswith(".pdf"):
            assert (out / name).read_bytes().startswith(MAGIC["pdf"])
    legible, decoy = ([t.get_text() for t in fig.axes[0].get_legend().get_texts()]
                      for fig in drawn[:2])
    # Each figure draws the direct plan beside DUBIOUS's (docs/method.md section 13).
    assert legible[-5:] == ["straight", "max-legible (= dubious)", "max-decoy", "dubious",
                            "direct"]
    assert decoy[-5:] == ["straight", "max-legible", "max-decoy (= dubious)", "dubious",
                          "direct"]


def run_into_a_closed_pipe(*argv: str, unbuffered: bool) -> subprocess.CompletedProcess:
    """`dubious-sim ARGV` with its stdout a pipe that nobody reads any more."""
    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first byte is written
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    if unbuffered:
        env["PYTHONUNBUFFERED"] = "1"
    try:
        return subprocess.run([sys.executable, "-m", "dubious_sim.cli", *argv], stdout=write,
                              stderr=subprocess.PIPE, env=env, timeout=300, check=False)
    finally:
        os.close(write)


@pytest.mark.slow
@pytest.mark.parametrize("unbuffered", [False, True])
@pytest.mark.parametrize("argv", [("scenarios",), ("scenarios", "--show", "fig4-decoy"),
                                  ("--version",), ("evaluate", "fig3a", "--waypoints", "LINE")])
def test_a_closed_stdout_is_a_quiet_exit(tmp_path, argv, unbuffered):
    line = tmp_path / "line.json"
    line.write_text(str([[-6 + 10 * j / 39, -4 * j / 39] for j in range(40)]))
    done = run_into_a_closed_pipe(*(str(line) if a == "LINE" else a for a in argv),
                                  unbuffered=unbuffered)
    assert done.stderr == b""  # no "internal error", no "Exception ignored" at exit
    assert done.returncode == cli.CLOSED_STDOUT == 141


def test_a_broken_pipe_elsewhere_is_still_an_internal_error(capsys, monkeypatch):
    def fail(args, bar):
        raise BrokenPipeError(32, "Broken pipe")  # stdout itself is fine

    monkeypatch.setitem(cli.COMMANDS, "validate", fail)
    assert cli.main(["validate", "fig3a"]) == 1
    assert capsys.readouterr().err == ("dubious-sim: internal error: BrokenPipeError: "
                                       "[Errno 32] Broken pipe\n")


def test_a_note_prints_enough_digits_to_show_that_one_value_is_below_another():
    """ "J_decoy 1.194 is below that of ... 1.194": values that print equal said nothing."""
    from types import SimpleNamespace

    from dubious_sim import cli
    from dubious_sim.outputs import Comparison

    near = Comparison("J_decoy", 1.19401, {"straight": 1.19438, "max-decoy": 1.5})
    record = SimpleNamespace(comparison=near, method="dubious", direct=None)
    assert cli.notes("s", record) == [
        "s: note: the dubious plan's J_decoy 1.1940 is below that of straight 1.1944, "
        "max-decoy 1.5000 (plan.json: comparison)"]
    far = Comparison("J_decoy", 1.1, {"straight": 1.2})
    record = SimpleNamespace(comparison=far, method="dubious", direct=None)
    assert cli.notes("s", record) == ["s: note: the dubious plan's J_decoy 1.100 is below that "
                                      "of straight 1.200 (plan.json: comparison)"]


def test_control_characters_reach_stdout_escaped(run_cli, scenario_file, workdir) -> None:
    """A file name (or a description) with an escape sequence was copied raw into stdout,
    where a terminal obeys it."""
    from dubious_sim import cli

    assert cli._printable("a\x1b[2Jb\tc\u200bd") == "a\\x1b[2Jb\\tc\\u200bd"
    assert cli._printable("plain é") == "plain é"
    name = "s\x1b[31m.toml"
    (workdir / name).write_text((workdir / scenario_file()).read_text())
    status, out, _ = run_cli("validate", name)
    assert status == 0 and out.startswith("s\\x1b[31m.toml: ok (") and "\x1b" not in out
