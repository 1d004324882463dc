"""Obstacles in MuJoCo: static convex geoms, robot-obstacle contacts only, exact contact counts."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
import shapely
from shapely.ops import nearest_points
from worlds import box, world

from dubious_sim.execution import timing, tracking
from dubious_sim.world import free_space, precomputed, scenario_file
from dubious_sim.world.scenario import Obstacle

L_SHAPE = ((0.0, 0.0), (2.0, 0.0), (2.0, 0.5), (0.5, 0.5), (0.5, 2.0), (0.0, 2.0))
U_SHAPE = ((-4.0, 2.0), (-1.0, 2.0), (-1.0, 5.0), (-2.0, 5.0), (-2.0, 3.0), (-3.0, 3.0),
           (-3.0, 5.0), (-4.0, 5.0))
TRIANGLE = ((2.0, -4.0), (3.5, -1.5), (1.0, -2.5))


@pytest.fixture(scope="module")
def scene():
    s = world([box(-1.0, -3.0, -0.5, 1.0), L_SHAPE, U_SHAPE, TRIANGLE])
    return s, tracking.build_model(s)


def test_obstacles_are_static_geoms_that_touch_only_the_robot(scene):
    s, model = scene
    names = [model.geom(i).name for i in range(model.ngeom)]
    assert "obstacle_o0" in names  # a box geom for the box
    assert model.geom("obstacle_o0").type == mujoco.mjtGeom.mjGEOM_BOX
    pieces = [n for n in names if n.startswith("obstacle_o1#")]
    assert len(pieces) >= 2  # the L shape: convex pieces
    assert all(model.geom(n).type == mujoco.mjtGeom.mjGEOM_MESH for n in pieces)
    robot = model.geom(tracking.ROBOT_COLLISION)
    assert robot.size[0] == s.robot.radius and robot.bodyid == model.body("robot").id
    for i in range(model.ngeom):
        g = model.geom(i)
        if g.name.startswith(tracking.OBSTACLE_PREFIX):
            assert g.bodyid == 0 and (g.contype, g.conaffinity) == (0, 1)
        elif g.name != tracking.ROBOT_COLLISION:
            # Nothing else can collide with anything: neither side's bits match.
            assert not (g.contype & robot.conaffinity or robot.contype & g.conaffinity)
    assert not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    data = mujoco.MjData(model)
    for _ in range(10):
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning)


def test_the_paper_scene_has_no_contacts_or_collision_geoms():
    model = tracking.build_model(scenario_file.load("fig4-decoy"))
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert all(not model.geom(i).name.startswith(tracking.OBSTACLE_PREFIX)
               and model.geom(i).name != tracking.ROBOT_COLLISION for i in range(model.ngeom))


def test_convex_pieces_are_convex_and_cover_the_polygon():
    for ring in (L_SHAPE, U_SHAPE, TRIANGLE):
        pieces = free_space.convex_pieces(Obstacle("x", ring))
        polygons = [shapely.Polygon(p) for p in pieces]
        assert all(p.convex_hull.area <= p.area * (1 + 1e-9) for p in polygons)
        union = shapely.union_all(polygons)
        assert union.symmetric_difference(shapely.Polygon(ring)).area < 1e-9
        assert sum(p.area for p in polygons) == pytest.approx(shapely.Polygon(ring).area)
    assert len(free_space.convex_pieces(Obstacle("x", U_SHAPE))) == 3


def test_mujoco_detects_contact_exactly_at_the_robot_radius(scene):
    s, model = scene
    space = precomputed.of(s).space
    union = shapely.union_all([shapely.Polygon(o.polygon) for o in s.obstacles])
    ring = union.buffer(s.robot.radius, quad_segs=32)
    # Points on F's boundary, then 2 mm outward and 2 mm inward, away from the obstacle.
    boundary = [g.exterior for g in getattr(ring, "geoms", [ring])]
    points = np.vstack([[b.interpolate(t).coords[0]
                         for t in np.linspace(0.0, b.length, 80, endpoint=False)]
                        for b in boundary])
    nearest = np.array([nearest_points(union, shapely.Point(p))[0].coords[0] for p in points])
    normal = (points - nearest) / np.linalg.norm(points - nearest, axis=1)[:, None]
    outward, inward = points + 0.002 * normal, points - 0.002 * normal
    assert np.all(free_space.clearances(space, outward) > s.robot.radius)
    assert np.all(free_space.clearances(space, inward) < s.robot.radius)
    hits_out = [tracking.contact_steps(model, s, q[None]) for q in outward]
    hits_in = [tracking.contact_steps(model, s, q[None]) for q in inward]
    assert sum(hits_out) == 0
    assert sum(hits_in) == len(inward)


def test_a_path_through_a_wall_has_contacts_and_a_negative_clearance(scene):
    s, model = scene
    through = np.linspace([-3.0, -1.0], [1.5, -1.0], 30)
    trajectory = timing.time_parameterize(through, s.robot)
    log = tracking.track(model, trajectory)
    summary = tracking.tracking_summary(log, trajectory, through, model=model, scenario=s)
    assert summary.contacts > 100
    assert summary.min_clearance_m is not None and summary.min_clearance_m < 0.0
    # The wall holds the robot back: contacts are real forces in the simulation.
    assert log.executed[:, 0].max() < -0.5


def test_no_obstacles_no_contacts_and_no_clearance():
    s = scenario_file.load("fig4-decoy")
    model = tracking.build_model(s)
    path = np.linspace(s.start, s.goal_position, 40)
    trajectory = timing.time_parameterize(path, s.robot)
    log = tracking.track(model, trajectory)
    summary = tracking.tracking_summary(log, trajectory, path, model=model, scenario=s)
    assert (summary.contacts, summary.min_clearance_m) == (0, None)


def test_a_larger_robot_gets_a_larger_sphere():
    s = world([box(-1.0, -3.0, -0.5, 1.0)])
    s = dataclasses.replace(s, robot=dataclasses.replace(s.robot, radius=0.4))
    model = tracking.build_model(s)
    assert model.geom(tracking.ROBOT_COLLISION).size[0] == 0.4
    assert model.geom("robot_body").size[0] == 0.4
    far = np.array([[-1.45, 0.0]])  # 0.45 m from the wall: clear of a 0.4 m body
    near = np.array([[-1.35, 0.0]])
    assert tracking.contact_steps(model, s, far) == 0
    assert tracking.contact_steps(model, s, near) == 1
