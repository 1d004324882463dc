"""pi_d1..pi_d4, the DPP measures and the direct DPP planner on small maps worked by hand
(docs/method.md section 17)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dubious_sim.observers import dpp_measures as dm
from dubious_sim.planning import deceptive_grid as dg
from dubious_sim.planning import dpp_direct
from dubious_sim.world import grid_paths

R2 = math.sqrt(2.0)


@pytest.fixture
def open_map():
    """9 x 5, no walls; S (0, 2), G_R (8, 0), one fake (8, 4).

    d(S, G_R) = d(S, F) = 8 + 2 (sqrt 2 - 1) = 8.828, d(F, G_R) = 4, so rmp = 2. A cell is
    truthful iff it is nearer G_R than F: rows 0 and 1. Row 2 ties: deceptive.
    """
    return dm.grid_truth(np.ones((5, 9), dtype=bool), (0, 2), (8, 0), ((8, 4),))


@pytest.fixture
def wall_map():
    """9 x 7, a wall in column 4 over rows 1..5 (gaps in rows 0 and 6); S (0, 3), G_R (8, 0),
    F (8, 6). rmp = 3, t = (8, 3); the top gap is on the truthful side (rows 0..2)."""
    free = np.ones((7, 9), dtype=bool)
    free[1:6, 4] = False
    return dm.grid_truth(free, (0, 3), (8, 0), ((8, 6),))


def test_grid_costs_are_octile_without_corner_cutting():
    free = np.ones((3, 3), dtype=bool)
    assert grid_paths.distances(free, (0, 0))[2, 2] == pytest.approx(2 * R2)
    free[0, 1] = False  # (col 1, row 0) blocked: the diagonal (0,0) -> (1,1) cuts its corner
    d = grid_paths.distances(free, (0, 0))
    assert d[1, 1] == pytest.approx(2.0)  # round the corner, not across it
    assert d[0, 2] == pytest.approx(4.0)  # (1, 1) -> (2, 0) would cut the same corner
    assert np.isinf(d[0, 1])


def test_the_truthful_cells_ties_and_the_fake_are_deceptive(open_map, wall_map):
    assert open_map.truthful.astype(int).tolist() == [[1] * 9, [1] * 9, [0] * 9, [0] * 9,
                                                       [0] * 9]
    assert not open_map.truthful[4, 8]  # the fake's cell
    assert dm.rmp(open_map, 0) == pytest.approx(2.0)
    assert wall_map.truthful[:3].all() and not wall_map.truthful[3:, [0, 1, 2, 3, 5, 6, 7, 8]].any()
    assert wall_map.truthful[1:6, 4].all()  # blocked cells count as truthful


def test_the_target(open_map, wall_map):
    # g_m's path to G_R runs up column 8; remaining cost 2 = rmp at (8, 2), which ties.
    assert dg.target(open_map) == (8, 2)
    assert dg.target(wall_map) == (8, 3)


def test_pi_d1_goes_to_the_fake_then_to_the_real_goal(open_map):
    path = dg.pi_d1(open_map)
    assert path.cells[0] == (0, 2) and path.cells[-1] == (8, 0) and (8, 4) in path.cells
    assert path.cost == pytest.approx(6 + 2 * R2 + 4)
    cut = path.cells.index((8, 4))
    assert grid_paths.path_cost(list(path.cells[:cut + 1])) == pytest.approx(6 + 2 * R2)


def test_pi_d2_goes_straight_to_the_target(open_map):
    path = dg.pi_d2(open_map)
    assert path.cells == (*((c, 2) for c in range(9)), (8, 1), (8, 0))
    assert path.cost == pytest.approx(10.0) and path.target == (8, 2)


def test_pi_d3_and_pi_d4_keep_to_the_deceptive_side(wall_map):
    d2, d3, d4 = dg.pi_d2(wall_map), dg.pi_d3(wall_map), dg.pi_d4(wall_map)
    optimal = 6 * R2 + 2 + 3  # 3 diagonals to a gap, 2 through, 3 diagonals to t, 3 up
    for path in (d2, d3, d4):
        assert path.cost == pytest.approx(optimal) and path.target == (8, 3)
    # pi_d2's A* takes the top gap (truthful side); pi_d3's inflated heuristic there and pi_d4's
    # deceptive-only search take the bottom gap.
    assert (4, 0) in d2.cells
    for path in (d3, d4):
        leg = path.cells[:path.cells.index((8, 3)) + 1]
        assert (4, 6) in leg and all(not wall_map.truthful[r, c] for c, r in leg)
    # pi_d1: 3 diagonals to the bottom gap, 5 along to F, 6 up to G_R.
    assert dg.pi_d1(wall_map).cost == pytest.approx(3 * R2 + 5 + 6)


def test_the_measures_of_pi_d2_by_hand(open_map):
    q = dg.waypoints(dg.pi_d2(open_map).cells, 5)
    assert q[0].tolist() == [0.5, 2.5] and q[-1].tolist() == [8.5, 4.5]
    m = dm.measures(open_map, q)
    # Length 10: along row 2 (y = 2.5) to x = 8.5, then up; row 2 is left at y = 3 (arc 8.5).
    assert m.length == pytest.approx(10.0)
    assert m.cost_ratio == pytest.approx(10.0 / (8 + 2 * (R2 - 1)))
    assert m.ldp == pytest.approx(0.85) and m.density == pytest.approx(0.85)
    # 10..75 % on row 2 (75 % is x = 8.0, the boundary, which counts as cell 8); 90 % is
    # (8.5, 3.0), row 1; 99 % row 0.
    assert m.truthful == (False, False, False, False, True, True)


def test_the_measures_of_pi_d1_by_hand(open_map):
    m = dm.measures(open_map, dg.waypoints(dg.pi_d1(open_map).cells, 5))
    length = 6 + 2 * R2 + 4
    # Deceptive to the fake (6 + 2 sqrt 2), then up 2.5 to leave row 2.
    assert m.ldp == pytest.approx((6 + 2 * R2 + 2.5) / length)
    assert m.density == pytest.approx(m.ldp)


def test_a_path_truthful_then_deceptive_then_truthful(open_map):
    # Up into row 1 (truthful), along, down into row 2 (deceptive) for 2 m, back up, on to G_R.
    q = np.array([[0.5, 2.5], [0.5, 3.5], [3.5, 3.5], [3.5, 2.5], [5.5, 2.5], [5.5, 3.5],
                  [8.5, 3.5], [8.5, 4.5]])
    m = dm.measures(open_map, q)
    # Segments 1, 3, 1, 2, 1, 3, 1: 12 m. Deceptive: the first 0.5 (row 2 up to y = 3), the
    # last 0.5 of the way down, the 2 along row 2 and the first 0.5 back up: 3.5 m. The last
    # deceptive point: y = 3 on the way back up, arc 1 + 3 + 1 + 2 + 0.5 = 7.5.
    assert m.length == pytest.approx(12.0)
    assert m.density == pytest.approx(3.5 / 12.0)
    assert m.ldp == pytest.approx(7.5 / 12.0)
    # 10 % (arc 1.2) and 25 % (3.0) on row 1; 50 % (6.0) on row 2; 75 % (9.0) on row 1.
    assert m.truthful == (True, True, False, True, True, True)


def test_a_path_with_no_deceptive_point_has_ldp_0(open_map):
    q = np.array([[0.5, 3.5], [8.5, 3.5], [8.5, 4.5]])  # along row 1, then up: all truthful
    m = dm.measures(open_map, q)
    assert (m.ldp, m.density, m.truthful) == (0.0, 0.0, (True,) * 6)
    with pytest.raises(ValueError, match="zero length"):
        dm.measures(open_map, np.array([[0.5, 2.5], [0.5, 2.5]]))


def test_the_direct_planner_never_loses_to_its_reference(open_map, wall_map):
    for truth in (open_map, wall_map):
        for name, strategy in dg.STRATEGIES.items():
            ref = strategy(truth)
            found = dpp_direct.plan(truth, ref)
            ref_m = dm.measures(truth, dg.waypoints(ref.cells, truth.passable.shape[0]))
            assert found.path.cost <= ref.cost + 1e-9, name
            assert found.measures.ldp >= ref_m.ldp - 1e-9, name
            assert found.measures.density >= ref_m.density - 1e-9, name


def test_the_direct_planner_beats_pi_d2_on_the_open_map(open_map):
    # Budget 10 (pi_d2's): deceptive through row 2 and 3 to (7, 2)... then up; a later LDP.
    ref = dg.pi_d2(open_map)
    found = dpp_direct.plan(open_map, ref, budget=dg.pi_d1(open_map).cost)
    assert found.source == "direct"
    assert found.measures.ldp > dm.measures(open_map, dg.waypoints(ref.cells, 5)).ldp
    assert found.path.cells[0] == (0, 2) and found.path.cells[-1] == (8, 0)


def test_the_metrics_json_has_a_dpp_block_on_a_grid_scenario(tmp_path, capsys):
    from dubious_sim import cli
    from dubious_sim.world import scenario_file

    (tmp_path / "open.map").write_text("type octile\nheight 5\nwidth 9\nmap\n"
                                       + ".........\n" * 5)
    (tmp_path / "p.GR").write_text("map,optcost,n,sx,sy,rx,ry,fx,fy\nopen,8.828,1,0,2,8,0,8,4\n")
    toml = tmp_path / "p.toml"
    assert cli.main(["convert", str(tmp_path / "open.map"), "--problem",
                     f"{tmp_path / 'p.GR'}:1", "--out", str(toml)]) == 0
    q = dg.waypoints(dg.pi_d2(dm.grid_of(scenario_file.load(toml))).cells, 5)
    (tmp_path / "q.json").write_text(json.dumps(q.tolist()))
    capsys.readouterr()
    assert cli.main(["evaluate", str(toml), "--waypoints", str(tmp_path / "q.json")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert list(report)[-2:] == ["dpp", "beliefs"]
    block = report["dpp"]
    assert block["ldp"] == pytest.approx(0.85) and block["density"] == pytest.approx(0.85)
    assert block["cost_ratio"] == pytest.approx(10.0 / (6 + 2 * R2))
    assert block["truthful"] == {"10": False, "25": False, "50": False, "75": False,
                                 "90": True, "99": True}
    # A paper scenario has no such block.
    assert dm.grid_of(scenario_file.load("fig1-decoy")) is None
