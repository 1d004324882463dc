"""Rerun review: one .rrd per run with an embedded blueprint; the only rerun import.

docs/method.md section 12 describes what it shows.

It makes the file's bytes; `outputs.write_atomic` writes them."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import shapely

from dubious_sim.errors import OutputError
from dubious_sim.observers.visible_set import visible_set
from dubious_sim.review.drawing import CONE_RATE_HZ as CONE_RATE_HZ
from dubious_sim.review.drawing import HATCH_ANGLE_DEG as HATCH_ANGLE_DEG
from dubious_sim.review.drawing import HATCH_LINES as HATCH_LINES
from dubious_sim.review.drawing import LABEL_SPAN as LABEL_SPAN
from dubious_sim.review.drawing import MAX_CONE_DRAWS as MAX_CONE_DRAWS
from dubious_sim.review.drawing import START_RADIUS as START_RADIUS
from dubious_sim.review.drawing import (
    _cone_times,
    _fill_stripes,
    _heading_length,
    _label_spots,
    _map_label_boxes,
    _moving_count,
    _observer_hatch,
    _rings,
    goal_radii,
    label_anchor,
    label_unit,
)
from dubious_sim.review.palette import (
    OBSTACLE_COLOR,
    OBSTACLE_EDGE_COLOR,
    OTHER_PLAN_COLOR,
    PLAN_COLORS,
    REPLANNED_COLOR,
    RGB,
    faded,
    goal_colors,
    goal_labels,
    main_plan,
    observer_color,
    observer_hues,
    same_paths,
)
from dubious_sim.review.review_record import Review
from dubious_sim.review.viewer_checks import RERUN_ENV as RERUN_ENV
from dubious_sim.review.viewer_checks import VIEWER_CONNECT_TIMEOUT_S as VIEWER_CONNECT_TIMEOUT_S
from dubious_sim.review.viewer_checks import VIEWER_URL as VIEWER_URL
from dubious_sim.review.viewer_checks import (
    _disabled,
    _one_line,
    _recording_id,
    _unreachable,
)
from dubious_sim.review.viewer_checks import check_viewer_url as check_viewer_url
from dubious_sim.world import precomputed
from dubious_sim.world.scenario import Observer, Scenario

SIM_TIME = "sim_time"
"""Timeline of the simulation, a duration [s]."""
STOMP_ITER = "stomp_iter"
"""Timeline of the STOMP snapshots, a sequence (iteration number)."""
TRAIL_RATE_HZ = 50.0
"""Rate of the robot's trail segments [Hz]; the position itself keeps the full rate."""
HATCH_STRENGTH = 0.55
"""The hatching is the region's outline colour this much mixed with white (0 white, 1 full)."""


def check_enabled() -> None:
    """Fail now, before any work, if Rerun is disabled and no recording could be written.

    Rerun decides per recording stream from the `RERUN` environment variable: 0, false or off
    (any case) disable it, and a disabled stream ignores every call, the writing of the file
    included. The variable is read here the way Rerun reads it, without making a stream (a
    disabled one prints Rerun's own warnings, on every call and at exit).

    Raises:
        OutputError: Rerun is disabled.
    """
    reason = _disabled()
    if reason is not None:
        raise OutputError(f"{reason}; unset it to write recording.rrd")


def rrd_bytes(review: Review, *, application_id: str = "dubious-sim",
              recording_id: str | None = None) -> bytes:
    """The review of one run as the bytes of a Rerun .rrd file (written by `outputs`).

    The file holds one recording (application `application_id`) and its default blueprint: the
    map (`world/**`) on the left; on the right one belief plot per observer
    (`belief/<observer>`), the tracking error in mm and STOMP's cost per iteration (on the
    `stomp_iter` timeline). Every sample given is kept except the robot's trail, drawn with
    segments at `TRAIL_RATE_HZ`. No wall-clock `log_time` or `log_tick` is
    recorded, so two recordings of the same review hold the same data. Coordinates are logged
    as they are; a static mirror transform on `world` makes y point up in Rerun's 2-D view
    (which draws y downwards).

    The recording is made in memory, never with Rerun's file sink (whose writer thread fails
    with its own log lines, or hangs, when the disk fills up).

    Args:
        review: what to record.
        application_id: Rerun application id; recordings of one id share blueprints in a viewer.
        recording_id: Rerun recording id; by default derived from the scenario name alone, so
            that rewriting a run replaces it in a viewer instead of adding a copy.

    Raises:
        OutputError: Rerun is disabled (`RERUN=off`).
    """
    reason = _disabled()
    if reason is not None:
        raise OutputError(f"cannot make the recording: {reason}; unset it")
    if recording_id is None:
        recording_id = _recording_id(review.scenario)
    rec = rr.RecordingStream(application_id, recording_id=recording_id, send_properties=False)
    if not rr.is_enabled(rec):  # disabled some other way than RERUN: calls would be ignored
        raise OutputError("cannot make the recording: Rerun is disabled")
    try:
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        memory = rec.memory_recording()
        # Made active, not only the default: in memory the recording comes before its blueprint
        # (a file sink writes the blueprint first), and a viewer that meets the recording first
        # lays it out by its own heuristics and keeps that. Active, every file opens with the
        # layout of its own scenario (bounds, one plot per observer).
        rec.send_blueprint(_blueprint(review), make_active=True, make_default=True)
        rec.send_recording_name(review.scenario.name)
        _log_map(rec, review)
        _log_run(rec, review)
        return bytes(memory.drain_as_bytes())  # flushes the stream first
    finally:
        rec.disconnect()


class LiveViewer:
    """A run streamed to a Rerun viewer as it happens (`run --live`, docs/method.md section 12).

    A second recording stream beside the file's, with the same application and recording ids
    (the viewer shows one recording), whose one sink is Rerun's own gRPC sink: to `url`, or to
    a viewer that Rerun spawns. The file never depends on it: when a gRPC connection fails,
    Rerun drops what a stream has buffered for all its sinks, so the .rrd is made on its own
    stream by `rrd_bytes`. The viewer gets the map when the run starts, the simulation and
    each replanned path chunk by chunk during a closed loop, and at the end everything the
    file holds (what was streamed comes again, at the same times: it draws the same).

    Problems with the viewer never stop the run: they are collected in `problems`.
    """

    def __init__(self, scenario: Scenario, *, url: str | None,
                 application_id: str = "dubious-sim", recording_id: str | None = None) -> None:
        """Connect to the viewer at `url`, or spawn one (url None).

        Raises:
            OutputError: Rerun is disabled (`RERUN=off`).
        """
        reason = _disabled()
        if reason is not None:
            raise OutputError(f"cannot stream to a viewer: {reason}; unset it")
        self.scenario = scenario
        self.problems: list[str] = []
        if recording_id is None:
            recording_id = _recording_id(scenario)
        self.rec = rr.RecordingStream(application_id, recording_id=recording_id,
                                      send_properties=False)
        self.rec.set_log_time_enabled(False)
        self.rec.set_log_tick_enabled(False)
        self.url = url
        if url is None and _no_display():
            # Spawned here, the viewer could open no window: it waits 11 s and fails.
            self.problems.append("--live: no display to spawn a Rerun viewer on (DISPLAY and "
                                 "WAYLAND_DISPLAY are unset); pass --live "
                                 "rerun+http://HOST:PORT/proxy to stream to a viewer elsewhere")
            return
        try:
            if url is None:
                self.rec.spawn(hide_welcome_screen=True)  # Rerun's viewer, connected
            else:
                # Rerun's sink connects lazily: to an address where no viewer listens it
                # retries in the background, prints coloured log lines on stderr and holds
                # the run 10-18 s at its end. One bounded connection attempt first.
                problem = _unreachable(url)
                if problem is not None:
                    self.problems.append(problem)
                    return
                self.rec.set_sinks(rr.GrpcSink(url))
        except Exception as exc:  # no viewer binary, a port in use...
            self.problems.append(f"--live: cannot reach a Rerun viewer: {_one_line(exc)}")

    def started(self, paths: dict[str, np.ndarray]) -> None:
        """The map and the plans so far (the blueprint as the file's)."""
        sc = self.scenario
        duration = 0.0 if sc.duration is None else sc.duration

        def log() -> None:
            self.rec.send_blueprint(_blueprint_of(sc, [o.name for o in sc.observers]),
                                    make_active=True, make_default=True)
            self.rec.send_recording_name(sc.name)
            _log_scene(self.rec, sc, _cone_times(np.array([0.0, duration]),
                                                   _moving_count(sc)))
            _log_plans(self.rec, sc, paths)
            _log_styles(self.rec)

        self._guarded(log)

    def chunk(self, sim_time: np.ndarray, reference: np.ndarray, executed: np.ndarray) -> None:
        """A chunk of the simulation: the robot and the tracking error over `sim_time`."""
        if len(sim_time) == 0:
            return
        times = [rr.TimeColumn(SIM_TIME, duration=np.asarray(sim_time, dtype=float))]
        error = np.linalg.norm(np.asarray(executed) - np.asarray(reference), axis=1)

        def log() -> None:
            self.rec.send_columns("world/robot", times,
                                  rr.Points2D.columns(positions=executed), strict=True)
            self.rec.send_columns("tracking/error", times,  # in mm, as the file
                                  rr.Scalars.columns(scalars=1e3 * error), strict=True)

        self._guarded(log)

    def replanned(self, time: float, waypoints: np.ndarray) -> None:
        """A replanned path, from `time` [s] on."""
        def log() -> None:
            self.rec.send_columns(
                REPLANNED, [rr.TimeColumn(SIM_TIME, duration=[float(time)])],
                rr.LineStrips2D.columns(strips=[np.asarray(waypoints, dtype=float)],
                                        labels=[f"replanned at t = {time:.2f} s"]),
                strict=True)

        self._guarded(log)

    def finished(self, review: Review) -> None:
        """Everything the file holds."""
        def log() -> None:
            _log_map(self.rec, review)
            _log_run(self.rec, review)

        self._guarded(log)

    def close(self, *, timeout_s: float = 10.0) -> None:
        """Flush what is left to the viewer (at most `timeout_s`) and disconnect."""
        self._guarded(lambda: self.rec.flush(timeout_sec=timeout_s))  # returns None
        try:
            self.rec.disconnect()
        except Exception as exc:
            self.problems.append(f"--live: {_one_line(exc)}")

    def _guarded(self, log: Callable[[], None]) -> None:
        """Call `log`; a failure of the viewer's stream becomes a problem, not an error."""
        if self.problems:
            return  # the viewer is gone: do not pile up messages
        try:
            log()
        except Exception as exc:
            self.problems.append(f"--live: streaming to the viewer failed: {_one_line(exc)}")


def _log_styles(rec: rr.RecordingStream) -> None:
    """How the series streamed chunk by chunk are drawn (as `_log_run` and `_log_replans` draw
    them in the file)."""
    rec.log("world/robot", rr.Points2D.from_fields(colors=[(255, 190, 0)], radii=[0.18],
                                                   draw_order=50.0), static=True, strict=True)
    rec.log("tracking/error", rr.SeriesLines(colors=[(200, 60, 0)],
                                             names=["tracking error [mm]"], widths=[1.5]),
            static=True, strict=True)
    _log_replanned_style(rec)


def _no_display() -> bool:
    """True on Linux with neither an X nor a Wayland display (a server, a container, CI)."""
    return sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                     or os.environ.get("WAYLAND_DISPLAY"))


# ----------------------------------------------------------------------------------------------
# Data


def _log_map(rec: rr.RecordingStream, review: Review) -> None:
    """The static scene: y up, bounds, observer regions, goals, start and the plans."""
    _log_scene(rec, review.scenario, _cone_times(review.sim_time,
                                                      _moving_count(review.scenario)))
    _log_plans(rec, review.scenario, review.paths)


def _log_scene(rec: rr.RecordingStream, sc: Scenario, cone_times: np.ndarray) -> None:
    """Everything of the map but the plans: moving sensors drawn at `cone_times` [s]."""
    # Rerun's 2-D views draw y downwards (rerun issue #1387); mirror the map so that y is up.
    rec.log("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True, strict=True)
    xmin, ymin, xmax, ymax = sc.bounds
    ring = [[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax], [xmin, ymin]]
    rec.log("world/bounds", rr.LineStrips2D([ring], colors=[(60, 60, 60)],
                                            radii=rr.Radius.ui_points(1.5), draw_order=5.0),
            static=True, strict=True)
    for obs, hue in zip(sc.observers, observer_hues(sc), strict=True):
        if obs.moving:
            _log_moving_observer(rec, sc, obs, cone_times, hue)
        else:
            _log_observer(rec, sc, obs, hue)
    _log_obstacles(rec, sc)
    # Each label on a point of its own under its disc (`label_anchor`): anchored on the
    # disc's centre, Rerun drew the text over the disc.
    radii = goal_radii(sc)
    unit = label_unit(sc)
    rec.log("world/goals", rr.Points2D(sc.goal_positions, colors=goal_colors(sc), radii=radii,
                                       labels=goal_labels(sc), show_labels=False,
                                       draw_order=40.0),
            static=True, strict=True)
    rec.log("world/goals/labels",
            rr.Points2D(label_anchor(sc.goal_positions, radii, unit),
                        colors=goal_colors(sc), radii=[0.0] * len(sc.goals),
                        labels=goal_labels(sc), show_labels=True, draw_order=41.0),
            static=True, strict=True)
    rec.log("world/start", rr.Points2D([sc.start], colors=[(0, 0, 0)], radii=[START_RADIUS],
                                       labels=["S"], show_labels=False, draw_order=40.0),
            static=True, strict=True)
    rec.log("world/start/label",
            rr.Points2D(label_anchor(np.asarray([sc.start]), START_RADIUS, unit),
                        colors=[(0, 0, 0)], radii=[0.0], labels=["S"], show_labels=True,
                        draw_order=41.0),
            static=True, strict=True)


def _log_plans(rec: rr.RecordingStream, sc: Scenario, paths: dict[str, np.ndarray]) -> None:
    """The plans, `world/plan/<label>`, the main plans (`main_plan`) bold, each labelled on
    its own line, clear of the other labels (`_label_spots`)."""
    same = same_paths(paths)
    spots = _label_spots(paths, same, unit=label_unit(sc), taken=_map_label_boxes(sc))
    for label, waypoints in paths.items():
        bold = main_plan(label)
        color = PLAN_COLORS.get(label, OTHER_PLAN_COLOR)
        text = f"{label} (= {same[label]})" if label in same else label
        # The label on a point of its own line, not where Rerun puts a strip's label (the middle
        # of its bounding box, where the paths of one start and goal all meet).
        rec.log(f"world/plan/{_part(label)}",
                rr.LineStrips2D([waypoints], colors=[color],
                                radii=rr.Radius.ui_points(2.5 if bold else 1.2), labels=[text],
                                show_labels=False, draw_order=25.0 if bold else 20.0),
                rr.Points2D([spots[label]], colors=[color], radii=rr.Radius.ui_points(3.0),
                            labels=[text], show_labels=True, draw_order=30.0),
                static=True, strict=True)


def _log_observer(rec: rr.RecordingStream, sc: Scenario, obs: Observer, hue: RGB) -> None:
    """What the observer sees, as closed outlines in its colour (`hue`, paler towards M_o = 0):
    its region, or a sensor's occluded cone (its rings, holes included), hatched as
    `/area`; a sensor also shows its position and heading under `/sensor`, at t = 0 when it
    moves."""
    entity = f"world/observers/{_part(obs.name)}"
    if obs.sensor is None:
        rings = [obs.region_array]
        shape = shapely.Polygon(obs.region_array)
    else:
        shape = visible_set(obs, sc)
        rings = _rings(shape)
    color, radius = observer_color(obs, hue), rr.Radius.ui_points(1.0 + 2.5 * abs(obs.motive))
    hatch = _observer_hatch(shape, obs, sc)
    if hatch:  # under every outline (draw order 10)
        rec.log(f"{entity}/area", rr.LineStrips2D(hatch, colors=[faded(color, HATCH_STRENGTH)],
                                                  radii=rr.Radius.ui_points(1.0),
                                                  draw_order=9.0),
                static=True, strict=True)
    label = f"{obs.name} (M={obs.motive:+.2f})"
    archetypes: list = []
    if rings:
        every = np.vstack(rings)
        # The name sits at the top-left vertex, not at the centre: nested regions (fig. 6)
        # share a centre and their labels would overlap there.
        corner = every[np.lexsort((every[:, 0], -every[:, 1]))[0]]
        archetypes = [rr.LineStrips2D([np.vstack([r, r[:1]]) for r in rings], colors=[color],
                                      radii=radius, draw_order=10.0),
                      rr.Points2D([corner], colors=[color], radii=radius, labels=[label],
                                  show_labels=True, draw_order=10.0)]
    if archetypes:
        rec.log(entity, *archetypes, static=True, strict=True)
    if obs.sensor is None:
        return
    position, heading = obs.sensor.poses(np.zeros(1))
    length = _heading_length(obs, sc)
    rec.log(f"{entity}/sensor",
            rr.Points2D(position, colors=[color], radii=rr.Radius.ui_points(6.0),
                        labels=[obs.name], show_labels=not rings, draw_order=45.0),
            rr.Arrows2D(origins=position, vectors=length * np.column_stack(
                [np.cos(heading), np.sin(heading)]), colors=[color],
                        radii=rr.Radius.ui_points(2.0), draw_order=45.0),
            static=True, strict=True)


def _log_moving_observer(rec: rr.RecordingStream, sc: Scenario, obs: Observer,
                         times: np.ndarray, hue: RGB) -> None:
    """A moving sensor over `sim_time` (docs/method.md section 12): its occluded cone at each
    of `times` as `world/observers/<name>` (an outline, labelled as a static one), and its
    position and heading as `world/observers/<name>/sensor`."""
    assert obs.sensor is not None
    entity = f"world/observers/{_part(obs.name)}"
    color, radius = observer_color(obs, hue), rr.Radius.ui_points(1.0 + 2.5 * abs(obs.motive))
    label = f"{obs.name} (M={obs.motive:+.2f})"
    strips, lengths, hatches, hatch_lengths = [], [], [], []
    for t in times:
        shape = visible_set(obs, sc, t=float(t))
        rings = _rings(shape)
        strips += [np.vstack([r, r[:1]]) for r in rings]
        lengths.append(len(rings))
        hatch = _observer_hatch(shape, obs, sc)  # an area, as a static region's
        hatches += hatch
        hatch_lengths.append(len(hatch))
    column = [rr.TimeColumn(SIM_TIME, duration=times)]
    rec.log(entity, rr.LineStrips2D.from_fields(colors=[color], radii=radius, labels=[label],
                                                show_labels=False, draw_order=10.0),
            static=True, strict=True)
    rec.send_columns(entity, column, rr.LineStrips2D.columns(strips=strips).partition(lengths),
                     strict=True)
    rec.log(f"{entity}/area", rr.LineStrips2D.from_fields(
        colors=[faded(color, HATCH_STRENGTH)], radii=rr.Radius.ui_points(1.0), draw_order=9.0),
        static=True, strict=True)
    rec.send_columns(f"{entity}/area", column,
                     rr.LineStrips2D.columns(strips=hatches).partition(hatch_lengths),
                     strict=True)
    position, heading = obs.sensor.poses(times)
    length = _heading_length(obs, sc)
    rec.log(f"{entity}/sensor",
            rr.Points2D.from_fields(colors=[color], radii=rr.Radius.ui_points(6.0),
                                    labels=[obs.name], show_labels=True, draw_order=45.0),
            rr.Arrows2D.from_fields(colors=[color], radii=rr.Radius.ui_points(2.0),
                                    draw_order=45.0),
            static=True, strict=True)
    rec.send_columns(f"{entity}/sensor", column, [
        *rr.Points2D.columns(positions=position),
        *rr.Arrows2D.columns(origins=position, vectors=length * np.column_stack(
            [np.cos(heading), np.sin(heading)]))], strict=True)


OBSTACLE_FILL_STRIPES = 150
"""Stripes across the map's larger side that fill an obstacle (Rerun's 2-D views draw no
filled polygons; thick overlapping lines do); finer in an obstacle less than 6 stripes wide."""


def _log_obstacles(rec: rr.RecordingStream, sc: Scenario) -> None:
    """Each obstacle filled grey as `world/obstacles/<name>` (its fill, outline and name), and
    the obstacles grown by the robot's radius, the edge of free space, as
    `world/obstacles/grown` (docs/method.md section 12)."""
    if not sc.obstacles:
        return
    xmin, ymin, xmax, ymax = sc.bounds
    for obstacle in sc.obstacles:
        ring = obstacle.array
        size = ring.max(axis=0) - ring.min(axis=0)
        width = min(max(xmax - xmin, ymax - ymin) / OBSTACLE_FILL_STRIPES, size.min() / 6)
        stripes = _fill_stripes(obstacle, width)
        rec.log(f"world/obstacles/{_part(obstacle.name)}",
                rr.LineStrips2D([*stripes, np.vstack([ring, ring[:1]])],
                                colors=[OBSTACLE_COLOR] * len(stripes) + [OBSTACLE_EDGE_COLOR],
                                radii=[0.55 * width] * len(stripes) + [rr.Radius.ui_points(1.0)],
                                draw_order=15.0),
                rr.Points2D([ring.mean(axis=0)], colors=[OBSTACLE_EDGE_COLOR],
                            radii=rr.Radius.ui_points(1.0), labels=[obstacle.name],
                            show_labels=True, draw_order=15.0),
                static=True, strict=True)
    grown = precomputed.of(sc).space.grown()
    rings = [np.asarray(r.coords) for part in getattr(grown, "geoms", [grown])
             for r in (part.exterior, *part.interiors)]
    rec.log("world/obstacles/grown", rr.LineStrips2D(rings, colors=[OBSTACLE_EDGE_COLOR],
                                                     radii=rr.Radius.ui_points(0.6),
                                                     draw_order=14.0),
            static=True, strict=True)


def _log_heading(rec: rr.RecordingStream, review: Review, t: np.ndarray,
                 keep: np.ndarray) -> None:
    """The robot's heading: an arrow from its centre, twice its radius, at the trail's rate."""
    heading = np.asarray(review.heading, dtype=float)[keep]
    length = 2.0 * review.scenario.robot.radius
    rec.log("world/robot/heading", rr.Arrows2D.from_fields(
        colors=[(20, 20, 20)], radii=rr.Radius.ui_points(2.0), draw_order=51.0),
        static=True, strict=True)
    rec.send_columns("world/robot/heading", [rr.TimeColumn(SIM_TIME, duration=t[keep])],
                     rr.Arrows2D.columns(
                         origins=np.asarray(review.executed, dtype=float)[keep],
                         vectors=length * np.column_stack([np.cos(heading), np.sin(heading)])),
                     strict=True)


def _log_run(rec: rr.RecordingStream, review: Review) -> None:
    """The series: robot, beliefs and tracking error over sim_time; STOMP over stomp_iter."""
    sc = review.scenario
    t = np.asarray(review.sim_time, dtype=float)
    times = [rr.TimeColumn(SIM_TIME, duration=t)]
    rec.log("world/robot", rr.Points2D.from_fields(colors=[(255, 190, 0)], radii=[0.18],
                                                   draw_order=50.0), static=True, strict=True)
    rec.send_columns("world/robot", times, rr.Points2D.columns(positions=review.executed),
                     strict=True)
    if t.size >= 2:
        stride = max(1, round(1.0 / (TRAIL_RATE_HZ * float(np.median(np.diff(t))))))
        keep = np.unique(np.r_[np.arange(0, t.size, stride), t.size - 1])
        xy = np.asarray(review.executed, dtype=float)[keep]
        segments = np.stack([xy[:-1], xy[1:]], axis=1)  # (S, 2, 2): one segment per row
        rec.log("world/robot/trail", rr.LineStrips2D.from_fields(
            colors=[(230, 160, 0)], radii=rr.Radius.ui_points(2.0), draw_order=28.0),
            static=True, strict=True)
        rec.send_columns("world/robot/trail", [rr.TimeColumn(SIM_TIME, duration=t[keep[1:]])],
                         rr.LineStrips2D.columns(strips=segments), strict=True)
        if review.heading is not None:
            _log_heading(rec, review, t, keep)
    colors = goal_colors(sc)
    belief_time = t if review.belief_time is None else np.asarray(review.belief_time,
                                                                   dtype=float)
    for obs in [*sc.observers, *sc.teams]:  # a team's pooled belief after its members'
        if obs.name not in review.beliefs:
            continue
        belief = np.asarray(review.beliefs[obs.name], dtype=float)
        # Only the samples after the observer first saw the robot: before, it believes
        # nothing (its beliefs are all 0), which a plot at 0 would misstate.
        seen = np.any(belief > 0, axis=1)
        for i, goal in enumerate(sc.goals):
            entity = belief_entity(obs.name, i, goal.name)
            rec.log(entity, rr.SeriesLines(colors=[colors[i]], names=[goal_labels(sc)[i]],
                                           widths=[2.0]), static=True, strict=True)
            if seen.any():
                rec.send_columns(entity, [rr.TimeColumn(SIM_TIME, duration=belief_time[seen])],
                                 rr.Scalars.columns(scalars=belief[seen, i]), strict=True)
    # In mm: the error is a fraction of a millimetre, which in metres reads as 7e-5.
    rec.log("tracking/error", rr.SeriesLines(colors=[(200, 60, 0)],
                                             names=["tracking error [mm]"], widths=[1.5]),
            static=True, strict=True)
    rec.send_columns("tracking/error", times, rr.Scalars.columns(
        scalars=1e3 * np.asarray(review.tracking_error, dtype=float)), strict=True)
    if review.stomp_costs is not None and len(review.stomp_costs):
        costs = np.asarray(review.stomp_costs, dtype=float)
        rec.log("stomp/cost", rr.SeriesLines(colors=[(8, 48, 107)],
                                             names=["sum_j F(j) of the DUBIOUS path"],
                                             widths=[1.5]), static=True, strict=True)
        rec.send_columns("stomp/cost",
                         [rr.TimeColumn(STOMP_ITER, sequence=np.arange(costs.size))],
                         rr.Scalars.columns(scalars=costs), strict=True)
    if review.replans:
        _log_replans(rec, review.replans)
    if review.snapshots:
        iterations = sorted(int(k) for k in review.snapshots)
        ramp = np.linspace(0.0, 1.0, len(iterations))[:, None]
        # Early snapshots light blue, late ones dark blue: the over-optimisation reads as a drift.
        shades = np.round((1 - ramp) * [158, 202, 225] + ramp * [8, 48, 107]).astype(np.uint8)
        # Labels on hover only: with every snapshot up to the cursor drawn, they would pile up.
        rec.log("world/stomp", rr.LineStrips2D.from_fields(radii=rr.Radius.ui_points(2.0),
                                                           show_labels=False, draw_order=26.0),
                static=True, strict=True)
        rec.send_columns(
            "world/stomp", [rr.TimeColumn(STOMP_ITER, sequence=iterations)],
            rr.LineStrips2D.columns(strips=[review.snapshots[k] for k in iterations],
                                    colors=shades, labels=[f"iteration {k}" for k in iterations]),
            strict=True)


REPLANNED = "world/plan/replanned"
"""The closed loop's current plan over `sim_time`: the initial one at 0, each replan's from its
time on (docs/method.md section 10)."""


def _log_replanned_style(rec: rr.RecordingStream) -> None:
    """How the closed loop's current plan is drawn, in the file and in a live viewer."""
    rec.log(REPLANNED, rr.LineStrips2D.from_fields(colors=[REPLANNED_COLOR],
                                                   radii=rr.Radius.ui_points(2.0),
                                                   show_labels=False, draw_order=27.0),
            static=True, strict=True)


def _log_replans(rec: rr.RecordingStream, replans: tuple[tuple[float, np.ndarray], ...]
                 ) -> None:
    """Each plan of the closed loop at the time it was made (latest-at: the plan in force)."""
    times = np.array([t for t, _ in replans], dtype=float)
    _log_replanned_style(rec)
    rec.send_columns(REPLANNED, [rr.TimeColumn(SIM_TIME, duration=times)],
                     rr.LineStrips2D.columns(strips=[p for _, p in replans], labels=[
                         "initial plan" if k == 0 else f"replanned at t = {t:.2f} s"
                         for k, (t, _) in enumerate(replans)]), strict=True)


# ----------------------------------------------------------------------------------------------
# Blueprint


def _blueprint(review: Review) -> rrb.Blueprint:
    """The map on the left; one belief plot per observer, the tracking error and STOMP's cost
    on the right."""
    return _blueprint_of(review.scenario, list(review.beliefs), sim_time=review.sim_time,
                         stomp_costs=review.stomp_costs)


def _blueprint_of(sc: Scenario, believers: list[str], *, sim_time: np.ndarray | None = None,
                  stomp_costs: np.ndarray | None = None) -> rrb.Blueprint:
    """`_blueprint` for a scenario, the observers whose beliefs are plotted, the run's times
    (None: not known yet, as a live viewer starts) and STOMP's costs (None: no cost plot)."""
    xmin, ymin, xmax, ymax = sc.bounds
    pad = 0.05 * max(xmax - xmin, ymax - ymin)
    world_map = rrb.Spatial2DView(
        origin="/", contents="world/**", name=f"map: {sc.name}",
        # The view sees the mirrored map (see _log_map): y in [-ymax, -ymin].
        visual_bounds=rrb.VisualBounds2D(x_range=[xmin - pad, xmax + pad],
                                         y_range=[-ymax - pad, -ymin + pad]),
        # Everything up to the time cursor: the robot leaves a trail, and on stomp_iter every
        # snapshot so far stays drawn, so the drift of over-optimisation is seen at once.
        overrides={"world/robot/trail": _up_to_cursor(SIM_TIME),
                   "world/stomp": _up_to_cursor(STOMP_ITER)})
    # Every sim_time plot spans the whole run: a belief series starts where its observer first
    # sees the robot, and fitted to its own data each plot would start elsewhere.
    t = np.asarray(sim_time if sim_time is not None else [], dtype=float)
    whole_run = None if not t.size else rrb.TimeAxis(view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.absolute(seconds=float(t[0])),
        end=rrb.TimeRangeBoundary.absolute(seconds=float(t[-1]))))
    plots = [rrb.TimeSeriesView(origin=f"belief/{_part(obs.name)}",
                                name=f"belief of {obs.name} (M={obs.motive:+.2f})",
                                axis_x=whole_run, axis_y=rrb.ScalarAxis(range=(-0.02, 1.02)),
                                plot_legend=rrb.Corner2D.LeftTop)
             for obs in [*sc.observers, *sc.teams] if obs.name in believers]
    plots.append(rrb.TimeSeriesView(origin="tracking", name="tracking error [mm]",
                                    axis_x=whole_run, plot_legend=rrb.PlotLegend(visible=False)))
    if stomp_costs is not None and len(stomp_costs):
        # A plot shows the timeline the viewer is on: this one fills on stomp_iter.
        plots.append(rrb.TimeSeriesView(origin="stomp",
                                        name="STOMP cost per iteration (timeline stomp_iter)",
                                        plot_legend=rrb.PlotLegend(visible=False)))
    return rrb.Blueprint(
        rrb.Horizontal(world_map, rrb.Vertical(*plots), column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=SIM_TIME, state="collapsed"),
    )


def _up_to_cursor(timeline: str) -> rrb.VisibleTimeRanges:
    """Show every row of `timeline` from the start up to the time cursor."""
    return rrb.VisibleTimeRanges(timeline=timeline, start=rrb.TimeRangeBoundary.infinite(),
                                 end=rrb.TimeRangeBoundary.cursor_relative())


# ----------------------------------------------------------------------------------------------
# Helpers


def belief_entity(observer: str, index: int, goal: str) -> str:
    """The entity of an observer's belief in the goal at `index` (file order):
    belief/<observer>/<index>-<goal>, the index of two digits so that Rerun, which orders a
    plot's series by entity path, keeps the file's order of goals (as the figure does)."""
    return f"belief/{_part(observer)}/{index:02d}-{_part(goal)}"


def _part(name: str) -> str:
    """One entity-path part for a user-chosen name (escapes '/', spaces, ...)."""
    return rr.escape_entity_path_part(name)


