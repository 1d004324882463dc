"""`dubious-sim dpp` end to end on small problems (docs/method.md section 17)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from dubious_sim import cli
from dubious_sim.experiments import dpp

MAP = "type octile\nheight 5\nwidth 9\nmap\n" + ".........\n" * 5
WALLS = "type octile\nheight 7\nwidth 9\nmap\n" + "".join(
    ("." * 4 + "@" + "." * 4 if 1 <= r <= 5 else "." * 9) + "\n" for r in range(7))
GR = ("map,optcost,#goals,start_x,start_y,goal0_x,goal0_y,goal1_x,goal1_y\n"
      "open,8.828,1,0,2,8,0,8,4\nwalls.map,13.485,1,0,3,8,0,8,6\n")


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    status = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.fixture
def problems(tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "open.map").write_text(MAP)
    (tmp_path / "maps" / "walls.map").write_text(WALLS)
    (tmp_path / "p.GR").write_text(GR)
    return tmp_path


def test_the_result_folder(problems, capsys):
    out = problems / "out"
    status, stdout, err = run_cli(capsys, "dpp", problems / "p.GR", "--maps", problems / "maps",
                                  "--methods", "pi_d1,pi_d2,pi_d3,pi_d4,direct", "--out", out)
    assert (status, err) == (0, "")
    assert stdout.startswith(f"{out}/: 2 problems x 5 methods in ")
    assert "direct reached the best pi_d's LDP and density on 2 of 2" in stdout
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert list(rows[0]) == list(dpp.COLUMNS) == [
        "problem", "map", "method", "cost_ratio", "ldp", "density", "truthful_10",
        "truthful_25", "truthful_50", "truthful_75", "truthful_90", "truthful_99"]
    assert [(r["problem"], r["map"], r["method"]) for r in rows] == [
        (k, m, method) for k, m in (("1", "open"), ("2", "walls"))
        for method in ("pi_d1", "pi_d2", "pi_d3", "pi_d4", "direct")]
    pi_d2 = rows[1]  # worked by hand in tests/test_deceptive_grid.py
    assert float(pi_d2["ldp"]) == pytest.approx(0.85) and float(pi_d2["density"]) == 0.85
    assert [pi_d2[f"truthful_{p}"] for p in (10, 25, 50, 75, 90, 99)] == [
        "false", "false", "false", "false", "true", "true"]
    paths = sorted(p.name for p in (out / "paths").iterdir())
    assert paths == sorted(f"{k}-{m}.json" for k in (1, 2)
                           for m in ("pi_d1", "pi_d2", "pi_d3", "pi_d4", "direct"))
    q = json.loads((out / "paths" / "1-pi_d2.json").read_text())
    assert q[0] == [0.5, 2.5] and q[-1] == [8.5, 4.5] and len(q) == 11
    summary = (out / "summary.md").read_text()
    assert "| pi_d2 | 2 of 2 |" in summary and "on 2 of 2 problems (100 %)" in summary
    # A second run refuses the folder, --force replaces it (a manifest lists paths/ too).
    assert run_cli(capsys, "dpp", problems / "p.GR", "--maps", problems / "maps",
                   "--methods", "pi_d1", "--out", out)[0] == 2
    assert run_cli(capsys, "dpp", problems / "p.GR", "--maps", problems / "maps",
                   "--methods", "pi_d1", "--problems", "2", "--out", out, "--force")[0] == 0
    assert sorted(p.name for p in (out / "paths").iterdir()) == ["2-pi_d1.json"]


def test_dubious_on_a_grid_scenario(problems, capsys):
    out = problems / "out"
    status, _, err = run_cli(capsys, "dpp", problems / "p.GR", "--maps", problems / "maps",
                             "--methods", "dubious", "--problems", "1", "--out", out)
    assert (status, err) == (0, "")
    [row] = list(csv.DictReader((out / "results.csv").open()))
    assert row["method"] == "dubious" and 1.0 <= float(row["cost_ratio"]) < 1.7
    q = json.loads((out / "paths" / "1-dubious.json").read_text())
    assert q[0] == [0.5, 2.5] and q[-1] == [8.5, 4.5] and len(q) == 40


@pytest.mark.parametrize(("argv", "message"), [
    (["--methods", "pi_d5"], "dubious-sim dpp: argument --methods: 'pi_d5': expected one of "
     "pi_d1, pi_d2, pi_d3, pi_d4, direct, dubious"),
    (["--problems", "3"], "dubious-sim dpp: argument --problems: '3': expected problems in "
     "1..2"),
    (["--problems", "a-b"], "dubious-sim dpp: argument --problems: 'a-b': expected numbers "
     "and ranges such as 1-24,33-40 (numbers of at most 9 digits)"),
    # A digit str.isdigit takes and int refuses, and more digits than int reads: no traceback.
    (["--problems", "\u00b2"], "dubious-sim dpp: argument --problems: '\u00b2': expected "
     "numbers and ranges such as 1-24,33-40 (numbers of at most 9 digits)"),
    # A range without its end was taken as its start alone.
    (["--problems", "1-"], "dubious-sim dpp: argument --problems: '1-': expected numbers and "
     "ranges such as 1-24,33-40 (numbers of at most 9 digits)"),
    (["--problems", "1-" + "9" * 5000], "dubious-sim dpp: argument --problems: '1-" + "9" * 58
     + "': expected numbers and ranges such as 1-24,33-40 (numbers of at most 9 digits)"),
])
def test_bad_options_exit_2(argv, message, problems, capsys):
    status, out, err = run_cli(capsys, "dpp", problems / "p.GR", "--maps", problems / "maps",
                               *argv, "--out", problems / "out")
    assert (status, out, err) == (2, "", message + "\n")
    assert not (problems / "out").exists()


def test_hostile_files_exit_2_before_any_folder(problems, capsys):
    (problems / "maps" / "walls.map").write_text(WALLS.replace(".@....\n", ".@...\n", 1))
    status, out, err = run_cli(capsys, "dpp", problems / "p.GR", "--maps", problems / "maps",
                               "--out", problems / "out")
    assert (status, out) == (2, "")
    assert err == (f"{problems / 'maps' / 'walls.map'}: line 6: a row of 8 cells; expected "
                   "width = 9\n")
    (problems / "p.GR").write_text(GR.replace("0,3,8,0,8,6", "4,3,8,0,8,6"))
    (problems / "maps" / "walls.map").write_text(WALLS)
    status, _, err = run_cli(capsys, "dpp", problems / "p.GR", "--maps", problems / "maps",
                             "--out", problems / "out")
    assert (status, err) == (2, f"{problems / 'p.GR'}: line 3: start (4, 3) is a blocked cell "
                             "of walls; expected a passable cell\n")
    (problems / "maps" / "open.map").unlink()
    status, _, err = run_cli(capsys, "dpp", problems / "p.GR", "--maps", problems / "maps",
                             "--out", problems / "out")
    assert status == 2 and err == (f"{problems / 'p.GR'}: line 2: map 'open': no file "
                                   f"{problems / 'maps' / 'open.map'}; expected it in --maps "
                                   f"{problems / 'maps'}\n")
    assert not (problems / "out").exists()


def test_too_many_problems_exit_2_at_once(problems, capsys):
    """A .GR of 100 000 problems kept planning: problems x methods past the cap is refused
    before any map is read, with nothing written."""
    many = problems / "many.GR"
    many.write_text(GR.splitlines()[0] + "\n" + "open,8.828,1,0,2,8,0,8,4\n" * 100_000)
    (problems / "maps" / "open.map").unlink()  # not read: the count comes first
    status, out, err = run_cli(capsys, "dpp", many, "--maps", problems / "maps",
                               "--methods", "pi_d1,direct", "--out", problems / "out")
    assert (status, out) == (2, "")
    assert err == (f"{many}: problems x methods: 100000 x 2 = 200000 given; at most 2000 "
                   "(hard cap); choose fewer with --problems or --methods\n")
    assert not (problems / "out").exists()


def test_the_run_cap_accepts_its_limit(problems):
    dpp.check_runs("p.GR", 1000, ("pi_d1", "direct"))
    dpp.check_runs("p.GR", dpp.MAX_RUNS, ("pi_d1",))
    with pytest.raises(dpp.InputError, match="1001 x 2 = 2002 given; at most 2000"):
        dpp.check_runs("p.GR", 1001, ("pi_d1", "direct"))


def test_work_past_the_cap_exits_2_before_planning(problems, capsys):
    """Each dubious plan counts 2.5e6 units: 48 on a 5 x 9 map pass 1.2e8 (47 do not)."""
    many = problems / "many.GR"
    many.write_text(GR.splitlines()[0] + "\n" + "open,8.828,1,0,2,8,0,8,4\n" * 48)
    assert 47 * dpp.problem_work(dpp.movingai.read_map(problems / "maps" / "open.map"),
                                 ("dubious",)) <= dpp.MAX_WORK
    status, out, err = run_cli(capsys, "dpp", many, "--maps", problems / "maps",
                               "--methods", "dubious", "--out", problems / "out")
    assert (status, out) == (2, "")
    assert err == (f"{many}: line 49: dpp work 1.20002e+08 given (map cells, x 3 with direct, "
                   "+ 2.5e+06 per dubious plan, over the problems so far); at most 1.2e+08 "
                   "(hard cap, 5 to 7 minutes); choose fewer problems with --problems, "
                   "smaller maps or fewer --methods\n")
    assert not (problems / "out").exists()
    jobs = dpp.prepare(many, problems / "maps", ("dubious",), "1-47")  # at the cap: accepted
    assert len(jobs) == 47


def test_a_large_map_counts_its_cells():
    grid = dpp.movingai.GridMap("big", np.zeros((4096, 4096), dtype=bool))
    assert dpp.problem_work(grid, ("pi_d1",)) == 4096 * 4096
    assert dpp.problem_work(grid, dpp.METHODS) == 3 * 4096 * 4096 + dpp.DUBIOUS_WORK
    assert 7 * dpp.problem_work(grid, ("pi_d1",)) <= dpp.MAX_WORK  # 7 problems: about 5 min
    assert 8 * dpp.problem_work(grid, ("pi_d1",)) > dpp.MAX_WORK


def test_a_run_where_no_method_plans_writes_no_paths_folder(tmp_path, capsys):
    """DUBIOUS alone, on a map of more blocks than a scenario may hold: nothing is planned, and
    the result folder holds results.csv and summary.md only (an empty paths/ was refused by the
    folder's own check after all the work)."""
    rows = ["." * 21 if r % 2 == 0 else "".join("@" if c % 2 else "." for c in range(21))
            for r in range(19)]
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "dots.map").write_text(
        "type octile\nheight 19\nwidth 21\nmap\n" + "\n".join(rows) + "\n")
    (tmp_path / "p.GR").write_text("map,optcost,#goals,start_x,start_y,goal0_x,goal0_y,goal1_x,"
                                   "goal1_y\ndots,20.0,1,0,0,20,0,20,18\n")
    out = tmp_path / "out"
    status, _, err = run_cli(capsys, "dpp", tmp_path / "p.GR", "--maps", tmp_path / "maps",
                                  "--methods", "dubious", "--out", out)
    assert (status, err) == (0, ""), err
    assert sorted(p.name for p in out.iterdir()) == [".dubious-sim", "results.csv", "summary.md"]
    row = next(csv.DictReader((out / "results.csv").open()))
    assert (row["method"], row["ldp"]) == ("dubious", "")
    assert "not planned" in (out / "summary.md").read_text()
