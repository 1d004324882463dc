"""The MuJoCo-free half of the tracking: the log and summary records, the cap on simulated time,
the drawn outlines, the clearance to obstacles (`tracking` re-exports every name)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from dubious_sim.errors import InputError
from dubious_sim.execution import diff_drive
from dubious_sim.world import free_space, precomputed
from dubious_sim.world.scenario import Scenario

SUMMARY_DT = 0.001
"""Sampling period of the reference for the deviation and the peaks of `tracking_summary`, [s]."""
MAX_SIM_SECONDS = 600.0
"""Hard cap on the simulated time of one `track` call, [s]: 300 000 samples at the 2 ms
timestep. Every sample costs memory in the control, state and log arrays (and downstream in
trajectory.csv and the recording), so a trajectory lasting longer is refused up front."""

MAX_OUTLINE_EDGES = 16
"""Most edges drawn per outline (a region of 1000 vertices is simplified): the sites have no
mass and no contacts, only a look in a viewer, but MuJoCo places every site at every step
(about 13 ns each: 64 observers x 1000 edges made a 600 s simulation take 16 s, and the scene
12 s to compile) and only the drawing is simplified, never what an observer sees."""
MIN_OUTLINE_EDGE = 1e-6
"""Shorter edges of an outline are not drawn, [m] (MuJoCo refuses them below about 1e-7 m)."""


@dataclass(frozen=True)
class TrackingLog:
    """What the simulated robot did, sampled at the simulation rate."""

    time: np.ndarray
    """Simulation time, shape (T,), [s]."""
    reference: np.ndarray
    """Reference position from the timed trajectory, shape (T, 2), [m]."""
    reference_velocity: np.ndarray
    """Reference velocity, shape (T, 2), [m/s]."""
    reference_acceleration: np.ndarray
    """Reference acceleration, shape (T, 2), [m/s^2]."""
    executed: np.ndarray
    """Executed position (joints x, y), shape (T, 2), [m]."""
    executed_velocity: np.ndarray
    """Executed velocity, shape (T, 2), [m/s]."""
    effort: np.ndarray
    """Actuator force applied from each sample to the next, shape (T, 2), [N]."""
    wall_time: float
    """Wall-clock time of the simulation (the rollout), [s]."""
    reference_heading: np.ndarray | None = None
    """Diff drive: reference heading, shape (T,), [rad] (unwrapped); None for the point."""
    heading: np.ndarray | None = None
    """Diff drive: executed heading (joint yaw), shape (T,), [rad]; None for the point."""

    def __post_init__(self) -> None:
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    @property
    def error(self) -> np.ndarray:
        """Tracking error ||executed - reference||, shape (T,), [m]."""
        return np.linalg.norm(self.executed - self.reference, axis=1)

    @property
    def lateral_speed(self) -> np.ndarray | None:
        """Diff drive: executed velocity across the heading (side slip), shape (T,), [m/s]."""
        return None if self.heading is None else diff_drive.lateral_speed(
            self.executed_velocity, self.heading)


def min_clearance(scenario: Scenario, executed: np.ndarray) -> float | None:
    """Smallest distance of the executed positions (T, 2) to an obstacle minus r, [m]
    (tracking.json `min_clearance_m`; negative inside one); None without obstacles."""
    if not scenario.obstacles:
        return None
    space = precomputed.of(scenario).space
    return float(free_space.clearances(space, executed).min() - space.radius)


def drawn_ring(vertices: Any) -> list[tuple[float, float]]:
    """The vertices of an outline as the scene draws it: at most `MAX_OUTLINE_EDGES` edges
    (a finer region is simplified, within a tolerance as small as that allows), none shorter
    than `MIN_OUTLINE_EDGE` (MuJoCo refuses a capsule whose ends are about 1e-7 m apart).

    Only the drawing: visibility always uses the region exactly as given.
    """
    ring = [(float(x), float(y)) for x, y in vertices]
    if len(ring) > MAX_OUTLINE_EDGES:
        polygon = shapely.Polygon(ring)
        extent = max(polygon.bounds[2] - polygon.bounds[0], polygon.bounds[3] - polygon.bounds[1])
        tolerance = extent * 1e-4
        simple = polygon
        while len(simple.exterior.coords) - 1 > MAX_OUTLINE_EDGES:
            simple = polygon.simplify(tolerance, preserve_topology=True)
            tolerance *= 2.0
        ring = [(float(x), float(y)) for x, y in simple.exterior.coords[:-1]]
    kept = [ring[0]]
    for point in ring[1:]:
        if math.dist(point, kept[-1]) >= MIN_OUTLINE_EDGE:
            kept.append(point)
    while len(kept) > 1 and math.dist(kept[-1], kept[0]) < MIN_OUTLINE_EDGE:
        kept.pop()
    return kept


def check_duration(seconds: float, *, at_least: bool = False, limit: str | None = None) -> None:
    """Refuse a simulation longer than `MAX_SIM_SECONDS` (also NaN), one line, exit status 2.

    Args:
        seconds: the trajectory's duration [s], or a lower bound on it with `at_least`.
        at_least: say "at least": lets the pipeline refuse before planning.
        limit: the robot limit that binds (`timing.binding_limit`), named in the message.
    """
    if not seconds <= MAX_SIM_SECONDS:
        advice = f"raise {limit}" if limit is not None else "raise the robot's limits"
        raise InputError(f"trajectory lasts {'at least ' if at_least else ''}{seconds:.10g} s: "
                         f"longer than the {MAX_SIM_SECONDS:g} s cap on simulated time; "
                         f"{advice} or use a smaller map")


def _empty_log() -> TrackingLog:
    empty = np.zeros((0, 2))
    return TrackingLog(time=np.zeros(0), reference=empty, reference_velocity=empty,
                       reference_acceleration=empty, executed=empty, executed_velocity=empty,
                       effort=empty, wall_time=0.0)


def joined(logs: list[TrackingLog]) -> TrackingLog:
    """The logs of consecutive chunks as one (their wall times added)."""
    fields = ("time", "reference", "reference_velocity", "reference_acceleration", "executed",
              "executed_velocity", "effort")
    return TrackingLog(**{name: np.concatenate([getattr(log, name) for log in logs])
                          for name in fields},
                       wall_time=float(sum(log.wall_time for log in logs)))


@dataclass(frozen=True)
class TrackingSummary:
    """What tracking.json reports about one simulated run (docs/formats.md section 4)."""

    duration_s: float
    """Duration of the timed trajectory, [s]."""
    max_error_m: float
    """Largest tracking error ||executed - reference|| over the run, [m]."""
    rms_error_m: float
    """Root mean square of the tracking error, [m]."""
    max_deviation_m: float
    """Largest distance of the reference from the waypoint polyline, [m]."""
    peak_velocity: tuple[float, float]
    """Largest |velocity| of the reference per axis (x, y), [m/s]."""
    peak_acceleration: tuple[float, float]
    """Largest |acceleration| of the reference per axis (x, y), [m/s^2]."""
    peak_jerk: tuple[float, float]
    """Largest |jerk| of the reference per axis (x, y), [m/s^3] (finite differences)."""
    sim_wall_s: float
    """Wall-clock time of the simulation, [s] (differs between identical runs)."""
    contacts: int = 0
    """Simulation steps with a robot-obstacle contact (docs/method.md section 9)."""
    min_clearance_m: float | None = None
    """Smallest executed distance to an obstacle minus the robot's radius, [m]; None without
    obstacles."""
    executed_objective: float | None = None
    """J of the executed trajectory at N uniform times (docs/method.md section 11)."""
    executed_objectives: dict[str, float | None] | None = None
    """{J, J_decoy, J_ambiguous} of the executed trajectory."""
    replans: int = 0
    """Replans of the closed loop (docs/method.md section 10); 0 in the open loop."""
    replan_ms: dict[str, float] | None = None
    """Wall time of a replan, {median, max}, [ms]; None without replans (differs between
    identical runs)."""
    max_heading_error_deg: float | None = None
    """Diff drive: largest |heading_ref - heading| (wrapped), [deg]; None for the point."""
    max_lateral_speed: float | None = None
    """Diff drive: largest executed speed across the heading (side slip), [m/s]."""
    observer_poses: dict[str, list[list[float]]] | None = None
    """Every moving observer's pose [t, x, y, heading_deg] every 0.1 s, reactive sensors as
    they turned (docs/method.md section 10); None when no observer moves."""
    executed_observers: list[dict[str, Any]] | None = None
    """Per observer, the metrics of the executed trajectory at N uniform times, the records
    of plan.json's `observers` (final beliefs included); None when not scored."""
    executed_outcomes: dict[str, dict[str, Any]] | None = None
    """Per observer, the outcome of the executed trajectory, as plan.json's `outcomes`
    (docs/method.md section 16); None when not scored."""
