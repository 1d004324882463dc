"""Sensors in review: the occluded cone as the observer's region, its position and heading, in
the figure (a moving sensor at t = 0) and in the recording (a static sensor; a moving one's
cones over sim_time are tested in test_live_recording.py)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch
from matplotlib.text import Annotation
from test_recording import read_recording, synthetic_review

from dubious_sim.observers.visible_set import visible_set
from dubious_sim.review import figures
from dubious_sim.review.recording import rrd_bytes
from dubious_sim.world.scenario import Keyframe, Observer, Obstacle, Scenario, Sensor
from dubious_sim.world.scenario_file import load

PILLAR = Obstacle("pillar", ((-1.0, -1.0), (0.0, -1.0), (0.0, 1.0), (-1.0, 1.0)))


@pytest.fixture(scope="module")
def watched() -> Scenario:
    """fig4's map with a +1 box, a -1 sensor whose cone the pillar notches, and a
    moving +0.5 sensor."""
    base = load("fig4-decoy")
    guard = Observer("guard", -1.0, sensor=Sensor((-4.0, 0.0), 0.0, 90.0, 9.0))
    patrol = Observer("patrol", 0.5, sensor=Sensor((2.0, -5.0), 90.0, 60.0, 6.0, path=(
        Keyframe(0.0, (2.0, -5.0), 90.0), Keyframe(4.0, (6.0, -5.0), 120.0))))
    return dataclasses.replace(base, observers=(base.observers[0], guard, patrol),
                               obstacles=(PILLAR,))


def rings(shape) -> list[np.ndarray]:
    return [np.asarray(r.coords) for p in getattr(shape, "geoms", [shape])
            for r in (p.exterior, *p.interiors)]


def test_the_recording_draws_a_sensor_as_its_occluded_cone(tmp_path: Path, watched: Scenario):
    path = tmp_path / "recording.rrd"
    path.write_bytes(rrd_bytes(synthetic_review(watched)))
    content = read_recording(path)
    for obs in watched.observers[1:2]:  # the static guard: the patrol moves, on sim_time
        strips = content[f"world/observers/{obs.name}"]["static"]["LineStrips2D:strips"]
        expected = rings(visible_set(obs, watched))
        assert len(strips) == len(expected)
        for strip, ring in zip(strips, expected, strict=True):
            np.testing.assert_allclose(np.array(strip), ring, atol=1e-5)  # stored as float32
        sensor = content[f"world/observers/{obs.name}/sensor"]["static"]
        (position,) = sensor["Points2D:positions"]
        np.testing.assert_allclose(position, obs.sensor.position)
        (origin,) = sensor["Arrows2D:origins"]
        (vector,) = sensor["Arrows2D:vectors"]
        np.testing.assert_allclose(origin, obs.sensor.position)
        assert math.degrees(math.atan2(vector[1], vector[0])) == pytest.approx(
            obs.sensor.heading_deg, abs=1e-4)
    guard = visible_set(watched.observers[1], watched)
    assert guard.geom_type == "Polygon" and not guard.contains(shapely.Point(3.0, 0.0))
    # The box observer keeps its region and no sensor entity.
    assert "world/observers/green/sensor" not in content


def test_the_figure_fills_a_sensors_occluded_cone_and_marks_its_pose(watched: Scenario):
    fig = Figure()
    ax = fig.add_subplot()
    handles = figures._draw_map(ax, watched)
    assert [h.get_label() for h in handles[:3]] == ["green (M=+1.00)", "guard (M=-1.00)",
                                                    "patrol (M=+0.50, moving)"]
    guard = handles[1]
    assert isinstance(guard, PathPatch)
    shape = visible_set(watched.observers[1], watched)
    outline = guard.get_path()
    for p in ((-2.0, 0.5), (3.0, 0.0), (2.0, 4.5), (-3.0, -1.5)):
        # Inside the cone and in the open; behind the pillar; outside the cone.
        assert outline.contains_point(p) == shape.contains(shapely.Point(p))
    assert guard.get_facecolor()[3] > 0  # filled
    assert np.allclose(guard.get_facecolor()[:3], np.array(figures.palette.NEGATIVE_COLOR) / 255)
    arrows = [a for a in ax.texts if isinstance(a, Annotation)]
    assert len(arrows) == 2
    starts = sorted(tuple(a.xyann) for a in arrows)
    assert starts == sorted([(-4.0, 0.0), (2.0, -5.0)])
    markers = [line for line in ax.lines if line.get_marker() == "o" and line.get_mfc() == "white"]
    assert sorted((float(m.get_xdata()[0]), float(m.get_ydata()[0])) for m in markers) == [
        (-4.0, 0.0), (2.0, -5.0)]


def test_a_plan_figure_with_sensors_is_written(tmp_path: Path, watched: Scenario):
    review = synthetic_review(watched)
    (tmp_path / "figure.png").write_bytes(figures.plan_figure(watched, review.paths,
                                                              review.beliefs, review.sim_time))
    assert (tmp_path / "figure.png").stat().st_size > 10_000


def test_holes_stay_unfilled_in_the_figure():
    """A sensor that sees all around a pillar: the pillar's shadow is a hole or a notch, never
    filled."""
    base = load("fig4-decoy")
    eye = Observer("eye", 1.0, sensor=Sensor((0.0, 0.0), 0.0, 360.0, 5.0))
    small = Obstacle("post", ((2.0, -0.2), (2.4, -0.2), (2.4, 0.2), (2.0, 0.2)))
    s = dataclasses.replace(base, observers=(eye,), obstacles=(small,))
    fig = Figure()
    patch = figures._draw_map(fig.add_subplot(), s)[0]
    assert not patch.get_path().contains_point((4.0, 0.0))  # in the post's shadow
    assert patch.get_path().contains_point((-4.0, 0.0))
    assert patch.get_path().contains_point((0.0, 4.0))


def test_the_figure_ghosts_a_moving_cone_over_the_run():
    """A moving sensor was drawn at t = 0 only: where it looks later was not in the figure."""
    from dubious_sim.execution import schedule
    from dubious_sim.world import scenario_file

    s = schedule.scheduled(scenario_file.load("patrol-guard"))
    fig = Figure()
    ax = fig.add_subplot()
    figures._draw_map(ax, s)
    dashed = [p for p in ax.patches if isinstance(p, PathPatch) and p.get_linestyle() == "--"]
    assert len(dashed) == figures.GHOST_POSES
    guard = s.observers[0]
    last = visible_set(guard, s, t=s.duration)
    assert np.allclose(dashed[-1].get_path().vertices.min(axis=0), np.array(last.bounds[:2]))
