"""Moving AI maps and .GR problems: reading, hostile input, rectangles, conversion (docs/formats.md
section 10). tests/data/drl holds public maps and problems (MIT, SOURCE.md there)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dubious_sim import cli
from dubious_sim.errors import ScenarioError
from dubious_sim.world import movingai, scenario_file

DRL = Path(__file__).parent / "data" / "drl"
MAP = "type octile\nheight 3\nwidth 4\nmap\n....\n.@T.\n....\n"
GR = "map,optcost,#goals,start_x,start_y,goal0_x,goal0_y,goal1_x,goal1_y\nm,3,1,0,0,3,0,0,2\n"


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    status = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.fixture
def small(tmp_path):
    (tmp_path / "m.map").write_text(MAP)
    (tmp_path / "p.GR").write_text(GR)
    return tmp_path


def test_a_map_is_read_row_0_at_the_top(small):
    grid = movingai.read_map(small / "m.map")
    assert (grid.name, grid.width, grid.height) == ("m", 4, 3)
    assert grid.blocked.tolist() == [[False] * 4, [False, True, True, False], [False] * 4]
    assert grid.centre((0, 0)) == (0.5, 2.5) and grid.centre((3, 2)) == (3.5, 0.5)


def test_the_public_maps_read_and_the_island_is_refused():
    for name in ("empty", "49_low", "49_high", "100_maze"):
        grid = movingai.read_map(DRL / f"{name}.map")
        assert grid.blocked.shape in ((49, 49), (100, 100))
        assert grid.blocked[0].all() and grid.blocked[:, 0].all()  # a wall all round
    with pytest.raises(ScenarioError) as error:
        movingai.read_map(DRL / "100_island.map")
    assert str(error.value) == (f"{DRL / '100_island.map'}: line 5: a row of 99 cells; "
                                "expected width = 100")


def test_the_public_problems_read():
    problems = movingai.read_problems(DRL / "drl.GR")
    assert len(problems) == 40
    first = problems[0]
    assert (first.index, first.map, first.optimal_cost) == (1, "empty", 34.414)
    assert (first.start, first.real, first.fakes) == ((3, 40), (37, 39), ((23, 38), (36, 9)))
    assert len(problems[4].fakes) == 4 and problems[39].line == 41


BAD_MAPS = [
    ("type octile\nheight 3\nwidth 4\nmap\n...\n.@T.\n....\n",
     "line 5: a row of 3 cells; expected width = 4"),
    ("type octile\nheight 3\nwidth 4\nmap\n.....\n.@T.\n....\n",
     "line 5: a row of 5 cells; expected width = 4"),
    ("type octile\nheight 3\nwidth 4\nmap\n....\n....\n", "2 map rows after line 4; expected "
     "height = 3"),
    ("type octile\nheight 3\nwidth 4\nmap\n....\n.x..\n....\n",
     "line 6: cell 1 is 'x'; expected one of . G S (passable) or @ O T W (blocked)"),
    ("type grid\nheight 3\nwidth 4\nmap\n", "line 1: type 'grid': expected 'type octile'"),
    ("type octile\nheight three\nwidth 4\nmap\n", "line 2: height 'three': expected an integer "
     "in 1..4096"),
    ("type octile\nwidth 4\nheight 3\nmap\n", "line 2: 'width 4': expected 'height H'"),
    ("type octile\nheight 3\nwidth 4\n....\n", "line 4: '....': expected 'map'"),
    ("", "line 1: 'end of file': expected 'type octile'"),
]


@pytest.mark.parametrize(("text", "message"), BAD_MAPS, ids=range(len(BAD_MAPS)))
def test_hostile_maps_exit_2_with_one_line(text, message, small, capsys):
    (small / "m.map").write_text(text)
    status, out, err = run_cli(capsys, "convert", small / "m.map", "--problem",
                               f"{small / 'p.GR'}:1", "--out", small / "x.toml")
    assert (status, out, err) == (2, "", f"{small / 'm.map'}: {message}\n")
    assert not (small / "x.toml").exists()


BAD_PROBLEMS = [
    ("m,3,1,0,0,3,0\n", "line 2: 7 fields; expected 'map,optcost,n,sx,sy,rx,ry,f1x,f1y,...' "
     "with n fake goals"),
    ("m,x,1,0,0,3,0,0,2\n", "line 2: optcost 'x': expected a number"),
    ("m,3,1,0,0,3,0,0,-2\n", "line 2: field 9 '-2': expected a non-negative integer"),
    ("m,3,2,0,0,3,0,0,2\n", "line 2: n = 2 fake goals and 2 coordinates after the real goal; "
     "expected 'map,optcost,n,sx,sy,rx,ry,f1x,f1y,...' with n fake goals"),
    ("m,3,1,0,0,4,0,0,2\n", "line 2: real goal (4, 0) lies off the map m (4 x 3); expected "
     "0 <= col < 4, 0 <= row < 3"),
    ("m,3,1,0,0,3,0,1,1\n", "line 2: fake goal 1 (1, 1) is a blocked cell of m; expected a "
     "passable cell"),
    ("m,3,1,0,0,3,0,3,0\n", "line 2: fake goal 1 (3, 0) repeats a cell given before; expected "
     "distinct cells"),
    ("other,3,1,0,0,3,0,0,2\n", "line 2: names the map 'other'; expected m (the map given)"),
    ("", "no problem lines after the header; expected 'map,optcost,n,sx,sy,rx,ry,f1x,f1y,...' "
     "with n fake goals"),
]


@pytest.mark.parametrize(("line", "message"), BAD_PROBLEMS, ids=range(len(BAD_PROBLEMS)))
def test_hostile_problems_exit_2_with_one_line(line, message, small, capsys):
    (small / "p.GR").write_text(GR.splitlines()[0] + "\n" + line)
    status, out, err = run_cli(capsys, "convert", small / "m.map", "--problem",
                               f"{small / 'p.GR'}:1", "--out", small / "x.toml")
    assert (status, out, err) == (2, "", f"{small / 'p.GR'}: {message}\n")


def test_a_goal_walled_off_from_the_start(small, capsys):
    (small / "m.map").write_text("type octile\nheight 3\nwidth 4\nmap\n..@.\n..@.\n..@.\n")
    status, _, err = run_cli(capsys, "convert", small / "m.map", "--problem",
                             f"{small / 'p.GR'}:1", "--out", small / "x.toml")
    assert (status, err) == (2, f"{small / 'p.GR'}: line 2: real goal (3, 0) cannot be reached "
                             "from the start (0, 0) on m; expected cells joined by passable "
                             "steps\n")


def test_a_problem_past_the_last_or_without_k(small, capsys):
    status, _, err = run_cli(capsys, "convert", small / "m.map", "--problem",
                             f"{small / 'p.GR'}:2", "--out", small / "x.toml")
    assert (status, err) == (2, f"{small / 'p.GR'}: problem 2: the file holds 1 problems; "
                             "expected K in 1..1\n")
    status, _, err = run_cli(capsys, "convert", small / "m.map", "--problem",
                             str(small / "p.GR"), "--out", small / "x.toml")
    assert status == 2 and "expected FILE.GR:K" in err
    status, _, err = run_cli(capsys, "convert", small / "m.map", "--out", small / "x.toml")
    assert (status, err) == (2, f"{small / 'm.map'}: a map needs --problem FILE.GR:K (which "
                             "problem on it to convert)\n")


def test_rectangles_cover_the_blocked_cells_exactly_once():
    rng = np.random.default_rng(3)
    for _ in range(20):
        blocked = rng.random((9, 11)) < 0.4
        cover = np.zeros(blocked.shape, dtype=int)
        for c0, r0, c1, r1 in movingai.rectangles(blocked):
            assert blocked[r0:r1 + 1, c0:c1 + 1].all()
            cover[r0:r1 + 1, c0:c1 + 1] += 1
        assert (cover == blocked).all()
    ring = np.ones((49, 49), dtype=bool)
    ring[1:-1, 1:-1] = False
    assert len(movingai.rectangles(ring)) == 4  # a wall all round: four rectangles


def test_convert_a_problem_y_up(small, capsys):
    out = small / "x.toml"
    status, stdout, err = run_cli(capsys, "convert", small / "m.map", "--problem",
                                  f"{small / 'p.GR'}:1", "--out", out)
    assert (status, err) == (0, "")
    assert stdout == f"{out}: scenario m-1 (2 goals, 1 observer, 1 obstacle)\n"
    s = scenario_file.load(out)
    assert s.bounds == (0.0, 0.0, 4.0, 3.0) and s.start == (0.5, 2.5)
    assert [(g.name, g.position) for g in s.goals] == [("real", (3.5, 2.5)),
                                                       ("fake1", (0.5, 0.5))]
    assert (s.true_goal, s.decoy_goal) == ("real", "fake1")
    [observer] = s.observers
    assert observer.model == "cost_difference"
    assert observer.motive == -1.0 and observer.region == ((0.0, 0.0), (4.0, 0.0), (4.0, 3.0),
                                                           (0.0, 3.0))
    # Row 1, columns 1..2 blocked: the unit squares [1, 3] x [1, 2].
    assert [o.polygon for o in s.obstacles] == [((1.0, 1.0), (3.0, 1.0), (3.0, 2.0),
                                                 (1.0, 2.0))]


def test_convert_a_public_problem_and_refuse_one_past_the_obstacle_cap(tmp_path, capsys):
    status, _, err = run_cli(capsys, "convert", DRL / "49_low.map", "--problem",
                             f"{DRL / 'drl.GR'}:9", "--out", tmp_path / "p9.toml")
    assert (status, err) == (0, "")
    s = scenario_file.load(tmp_path / "p9.toml")
    assert s.name == "49_low-9" and len(s.obstacles) == 38 and s.decoy_goal == "fake1"
    status, _, err = run_cli(capsys, "convert", DRL / "49_high.map", "--problem",
                             f"{DRL / 'drl.GR'}:17", "--out", tmp_path / "p17.toml")
    assert (status, err) == (2, f"{DRL / 'drl.GR'}:17: obstacles: 133 given; at most 64 "
                             "(hard cap)\n")
