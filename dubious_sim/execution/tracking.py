"""Headless MuJoCo tracking of a timed path -> TrackingLog, TrackingSummary; the only mujoco
import (the MuJoCo-free records and checks live in `tracking_records`, re-exported here).

docs/method.md section 11 describes the tracking, docs/formats.md section 4 its summary."""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

# Headless: nothing here renders. By default `import mujoco` loads its GLFW rendering backend,
# whose loader probes the library in a child Python process and depends on the display setup;
# MUJOCO_GL=disable (read by mujoco/rendering/classic/gl_context.py) loads no GL backend at all.
# A MUJOCO_GL set by the user is kept.
os.environ.setdefault("MUJOCO_GL", "disable")

import mujoco
import numpy as np
from mujoco import rollout

from dubious_sim.errors import SimulationError
from dubious_sim.execution import diff_drive
from dubious_sim.execution.deviation import max_deviation_from_polyline
from dubious_sim.execution.timing import TimedTrajectory
from dubious_sim.execution.tracking_records import MAX_OUTLINE_EDGES as MAX_OUTLINE_EDGES
from dubious_sim.execution.tracking_records import MAX_SIM_SECONDS as MAX_SIM_SECONDS
from dubious_sim.execution.tracking_records import MIN_OUTLINE_EDGE as MIN_OUTLINE_EDGE
from dubious_sim.execution.tracking_records import (
    SUMMARY_DT,
    TrackingLog,
    TrackingSummary,
    _empty_log,
    check_duration,
    drawn_ring,
    min_clearance,
)
from dubious_sim.execution.tracking_records import joined as joined
from dubious_sim.observers.objectives import Objectives
from dubious_sim.observers.visibility import is_box
from dubious_sim.world import free_space, precomputed
from dubious_sim.world.scenario import Scenario, Sensor

Model = mujoco.MjModel
"""The simulation scene, for modules that hold one without importing MuJoCo."""
AXES = ("x", "y")
"""Joint names of the point robot, in column order."""
SERVOS = ("x_servo", "y_servo")
"""Its PID actuators, inputs [pos, vel, ff]."""
FORCE_SENSORS = ("x_force", "y_force")
"""Its actuator-force sensors."""

_LINE = 0.03  # radius of the drawn outlines, [m]
_HEIGHT = 0.01  # height of the drawn outlines above the floor, [m]
_GOAL_COLOURS = {"true": (0.1, 0.4, 1.0, 1.0), "decoy": (1.0, 0.6, 0.0, 1.0),
                 "other": (0.6, 0.6, 0.6, 1.0)}
ROBOT_COLLISION = "robot_collision"
"""The robot's collision sphere (radius robot.radius), added when there are obstacles."""
OBSTACLE_PREFIX = "obstacle_"
"""Obstacle geoms are named obstacle_<name> (a box) or obstacle_<name>#<k> (convex pieces)."""
_OBSTACLE_RGBA = (0.55, 0.55, 0.55, 1.0)
_CONTACT_SCREEN = 1e-3  # steps farther than this beyond r from every obstacle cannot touch one


def scene_path(robot: str = "point") -> Path:
    """Path of the shipped scene of a robot model: scene.xml (it includes point_robot.xml) or
    diff_drive_scene.xml (it includes diff_drive.xml)."""
    name = "diff_drive_scene.xml" if robot == "diff_drive" else "scene.xml"
    return Path(str(resources.files("dubious_sim") / "models" / name))


def build_model(scenario: Scenario) -> mujoco.MjModel:
    """The scene with the scenario's bounds, goals, observers and obstacles (docs/method.md section
    11).

    Drawings are sites (no mass, no contacts): outlines as thin capsules at floor level,
    goals as discs (true goal blue, decoy orange), regions green for M_o >= 0 and red for
    M_o < 0, more opaque with |M_o|; a sensor as a disc with a heading line. Each obstacle is
    a static grey geom: a box geom for an axis-aligned box, else one extruded convex mesh per
    piece of a convex decomposition
    (docs/method.md section 11). With obstacles the robot gets a collision sphere of radius r
    and contacts are enabled, between the robot and the obstacles only (contype 1 /
    conaffinity 0 for the robot, 0 / 1 for obstacles); without obstacles the scene is the
    paper's, contacts off.

    Raises:
        SimulationError: the scene does not compile.
    """
    path = scene_path(scenario.robot.model)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise SimulationError(f"{path}: cannot load the scene: {exc}") from None
    xmin, ymin, xmax, ymax = scenario.bounds
    corners = [(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)]
    _outline(spec, "bounds", corners, (0.9, 0.9, 0.9, 1.0))
    for observer in scenario.observers:
        strength = 0.35 + 0.65 * abs(observer.motive)
        colour = (0.1, 0.8, 0.2, strength) if observer.positive else (0.9, 0.1, 0.1, strength)
        if observer.sensor is None:
            _outline(spec, f"observer_{observer.name}", observer.region, colour)
        else:
            _sensor(spec, f"observer_{observer.name}", observer.sensor, colour)
    for goal in scenario.goals:
        kind = ("true" if goal.name == scenario.true_goal
                else "decoy" if goal.name == scenario.decoy_goal else "other")
        spec.worldbody.add_site(name=f"goal_{goal.name}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                pos=[*goal.position, _HEIGHT], size=[0.25, _HEIGHT, 0],
                                rgba=_GOAL_COLOURS[kind])
    spec.worldbody.add_site(name="start", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                            pos=[*scenario.start, _HEIGHT], size=[0.15, _HEIGHT, 0],
                            rgba=(1.0, 1.0, 1.0, 1.0))
    if scenario.obstacles:
        _add_obstacles(spec, scenario)
    centre, extent = [(xmin + xmax) / 2, (ymin + ymax) / 2], max(xmax - xmin, ymax - ymin)
    spec.geom("floor").pos = [*centre, 0.0]
    spec.geom("floor").size = [(xmax - xmin) / 2 + 1.0, (ymax - ymin) / 2 + 1.0, 0.05]
    spec.stat.center, spec.stat.extent = [*centre, 0.0], extent
    spec.worldbody.add_camera(name="overview", pos=[*centre, 1.1 * extent], quat=[1, 0, 0, 0],
                              fovy=60.0)
    try:
        with _without_qhull_warnings():
            return spec.compile()
    except ValueError as exc:
        raise SimulationError(f"scenario {scenario.name}: the scene does not compile: {exc}") \
            from None


QHULL_WARNING = "qhull precision warning"
"""What Qhull's multi-line warnings (printed by MuJoCo's mesh compiler straight to file
descriptor 2) contain: a nearly flat convex piece of an obstacle, harmless to the hull."""


@contextlib.contextmanager
def _without_qhull_warnings() -> Iterator[None]:
    """Capture what C code writes to file descriptor 2 meanwhile; drop it if it is Qhull's
    warning (6 lines on a successful run), else write it out afterwards as it was."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as captured:
        os.dup2(captured.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            captured.seek(0)
            text = captured.read(1 << 20)
            if text and QHULL_WARNING.encode() not in text:
                os.write(2, text)


def _add_obstacles(spec: mujoco.MjSpec, scenario: Scenario) -> None:
    """Obstacle geoms, the robot's collision sphere, and contacts on."""
    radius = scenario.robot.radius
    robot = spec.body("robot")
    height = float(robot.pos[2])  # the sphere's centre: obstacles reach well above and below
    half = max(height, radius)
    robot.add_geom(name=ROBOT_COLLISION, type=mujoco.mjtGeom.mjGEOM_SPHERE,
                   size=[radius, 0, 0], contype=1, conaffinity=0, group=3,
                   rgba=(0.2, 0.4, 0.9, 0.4))
    body = spec.geom("robot_body")  # drawn at the collision size (a sphere, or a cylinder)
    body.size = [radius, body.size[1], body.size[2]]
    for obstacle in scenario.obstacles:
        ring = obstacle.array
        name = f"{OBSTACLE_PREFIX}{obstacle.name}"
        if is_box(ring):
            low, high = ring.min(axis=0), ring.max(axis=0)
            spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX,
                                    pos=[*((low + high) / 2), height],
                                    size=[*((high - low) / 2), half], contype=0, conaffinity=1,
                                    rgba=_OBSTACLE_RGBA)
            continue
        for k, piece in enumerate(free_space.convex_pieces(obstacle)):
            # A prism over the piece; the mesh's own frame sits at its centroid, so the
            # vertices are given about the centroid and the geom placed there.
            centre = piece.mean(axis=0)
            local = piece - centre
            vertices = np.vstack([np.column_stack([local, np.full(len(local), -half)]),
                                  np.column_stack([local, np.full(len(local), half)])])
            mesh = spec.add_mesh(name=f"{name}#{k}", uservert=vertices.ravel().tolist())
            spec.worldbody.add_geom(name=f"{name}#{k}", type=mujoco.mjtGeom.mjGEOM_MESH,
                                    meshname=mesh.name, pos=[*centre, height], contype=0,
                                    conaffinity=1, rgba=_OBSTACLE_RGBA)
    disabled = int(spec.option.disableflags)
    spec.option.disableflags = disabled & ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT) \
        & ~int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)


def contact_steps(model: mujoco.MjModel, scenario: Scenario, executed: np.ndarray) -> int:
    """Simulation steps at which the robot touches an obstacle (tracking.json `contacts`).

    MuJoCo's own collision detection on the executed positions, step by step (the positions
    the rollout visited: contacts depend on them alone). Steps whose exact clearance leaves
    more than a millimetre beyond r are skipped: nothing can touch there.

    Args:
        model: from `build_model(scenario)`.
        scenario: its obstacles and radius.
        executed: positions, shape (T, 2), [m].
    """
    if not scenario.obstacles:
        return 0
    space = precomputed.of(scenario).space
    p = np.asarray(executed, dtype=float)
    close = np.flatnonzero(free_space.clearances(space, p) < space.radius + _CONTACT_SCREEN)
    if not len(close):
        return 0
    qpos = np.array([model.jnt_qposadr[model.joint(name).id] for name in AXES])
    robot = model.geom(ROBOT_COLLISION).id
    obstacles = {i for i in range(model.ngeom)
                 if model.geom(i).name.startswith(OBSTACLE_PREFIX)}
    data = mujoco.MjData(model)
    touching = 0
    for step in close:
        data.qpos[qpos] = p[step]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        pairs = data.contact.geom[: data.ncon]
        touching += any(robot in pair and (set(pair.tolist()) - {robot}) <= obstacles
                        and dist < 0.0 for pair, dist in zip(pairs, data.contact.dist,
                                                               strict=True))
    return touching



def _sensor(spec: mujoco.MjSpec, name: str, sensor: Sensor, rgba: tuple[float, ...]) -> None:
    """A sensor at its pose at t = 0: a disc site <name> and a 1 m heading line
    <name>_heading (or its range, if shorter)."""
    x, y = sensor.position
    spec.worldbody.add_site(name=name, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                            pos=[x, y, _HEIGHT], size=[0.2, _HEIGHT, 0], rgba=rgba)
    heading = math.radians(sensor.heading_deg)
    reach = min(1.0, sensor.range)
    tip = [x + reach * math.cos(heading), y + reach * math.sin(heading)]
    spec.worldbody.add_site(name=f"{name}_heading", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                            fromto=[x, y, _HEIGHT, *tip, _HEIGHT], size=[_LINE, 0, 0],
                            rgba=rgba)


def _outline(spec: mujoco.MjSpec, name: str, vertices: Any, rgba: tuple[float, ...]) -> None:
    """A closed outline of capsule sites named <name>_<k>, one per drawn edge (`drawn_ring`)."""
    ring = drawn_ring(vertices)
    if len(ring) < 2:
        return  # a region smaller than a drawn line: nothing to draw
    for k, (a, b) in enumerate(zip(ring, ring[1:] + ring[:1], strict=True)):
        spec.worldbody.add_site(name=f"{name}_{k}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                                fromto=[*a, _HEIGHT, *b, _HEIGHT], size=[_LINE, 0, 0], rgba=rgba)




def track(model: mujoco.MjModel, trajectory: TimedTrajectory) -> TrackingLog:
    """Simulate the point robot tracking the trajectory, headless, at the model's timestep.

    Each PID actuator gets the reference position and velocity as setpoints and the
    feed-forward force M a_ref (M the joint-space inertia; plus dt kv under an implicit
    integrator), so feedback only corrects the discretisation error. One `mujoco.rollout`
    call runs the whole control sequence (`simulate` in one chunk, from rest at the
    trajectory's start). The log has a sample every timestep from 0 to the first sample at or
    past the end of the trajectory.

    Raises:
        InputError: the trajectory lasts longer than `MAX_SIM_SECONDS` (checked before any
            per-sample array is allocated).
        SimulationError: the model is not the point robot, or MuJoCo raised a warning or diverged.
    """
    check_duration(trajectory.duration)
    position, velocity, _ = trajectory.sample(np.zeros(1))
    log, _ = simulate(model, trajectory, initial_state(model, position[0], velocity[0]))
    return log


DRIVE_JOINTS, MOTORS = ("x", "y", "yaw"), ("left_motor", "right_motor")
"""The diff drive's planar joints and wheel servos (models/diff_drive.xml)."""


def track_diff_drive(model: mujoco.MjModel,
                     reference: diff_drive.DriveReference) -> TrackingLog:
    """Simulate the diff-drive robot tracking `reference` with Kanayama's law (docs/method.md
    section 11), one `mj_step` per timestep from rest at the reference's start pose.

    At every step the reference pose, in the robot's frame, gives (v, omega) by
    `diff_drive.kanayama`, and the wheel servos get omega_{L,R} = (v -+ omega b) / r (b half
    the track, r the wheel radius, read from the model). The log's effort is the wheel torque
    [N m]; it adds the reference and executed headings.

    Raises:
        InputError: the reference lasts longer than `MAX_SIM_SECONDS`.
        SimulationError: the model is not the diff drive, or MuJoCo warned or diverged.
    """
    check_duration(reference.duration)
    try:
        joints = [model.joint(name) for name in DRIVE_JOINTS]
        motors = [model.actuator(name).id for name in MOTORS]
        torque = [model.sensor_adr[model.sensor(n).id] for n in ("left_torque", "right_torque")]
        radius = float(model.geom("left_tyre").size[0])
        half_track = float(abs(model.body("left_wheel").pos[1]))
    except KeyError as exc:
        raise SimulationError(f"model: no {exc.args[0]}; expected the diff drive of "
                              "models/diff_drive.xml") from None
    qpos = [int(model.jnt_qposadr[j.id]) for j in joints]
    dof = [int(model.jnt_dofadr[j.id]) for j in joints]
    dt = model.opt.timestep
    times = np.arange(math.ceil(reference.duration / dt - 1e-9) + 1) * dt
    position, velocity, acceleration = reference.sample(times)
    heading_ref, rate = reference.sample_heading(times)
    speed = np.linalg.norm(velocity, axis=1)
    data = mujoco.MjData(model)
    data.qpos[qpos] = [*position[0], heading_ref[0]]
    mujoco.mj_forward(model, data)
    pose = np.empty((len(times), 5))  # x, y, yaw, vx, vy
    effort = np.empty((len(times), 2))
    x_ref, y_ref, th_ref = position[:, 0].tolist(), position[:, 1].tolist(), heading_ref.tolist()
    v_ref, w_ref = speed.tolist(), rate.tolist()
    with _quiet_mujoco():
        start = time.perf_counter()
        for k in range(len(times)):
            x, y, th = data.qpos[qpos]
            pose[k] = x, y, th, data.qvel[dof[0]], data.qvel[dof[1]]
            error = diff_drive.pose_error((x, y, th), (x_ref[k], y_ref[k], th_ref[k]))
            v, w = diff_drive.kanayama(error, v_ref[k], w_ref[k])
            data.ctrl[motors] = (v - w * half_track) / radius, (v + w * half_track) / radius
            mujoco.mj_step(model, data)
            effort[k] = data.sensordata[torque]
        wall = time.perf_counter() - start
    raised = [(mujoco.mjtWarning(i), w) for i, w in enumerate(data.warning) if w.number > 0]
    if raised or not np.isfinite(pose).all():
        details = "; ".join(f"{kind.name}, count {w.number}" for kind, w in raised)
        raise SimulationError(f"MuJoCo diverged while tracking the diff drive "
                              f"({details or 'non-finite state'})")
    return TrackingLog(time=times, reference=position, reference_velocity=velocity,
                       reference_acceleration=acceleration, executed=pose[:, :2],
                       executed_velocity=pose[:, 3:], effort=effort, wall_time=wall,
                       reference_heading=heading_ref, heading=pose[:, 2])


@dataclass(frozen=True)
class SimulationState:
    """Where a simulation that runs in chunks stands (docs/method.md section 10): MuJoCo's full
    physics state at a sample."""

    step: int
    """The sample's index: it is at time step * timestep, [s]."""
    physics: np.ndarray
    """MuJoCo's full physics state (mjSTATE_FULLPHYSICS), shape (S,)."""
    position: np.ndarray
    """The robot's position (joints x, y), shape (2,), [m]."""
    velocity: np.ndarray
    """The robot's velocity, shape (2,), [m/s]."""

    def __post_init__(self) -> None:
        for value in (self.physics, self.position, self.velocity):
            value.setflags(write=False)


def initial_state(model: mujoco.MjModel, position: np.ndarray,
                  velocity: np.ndarray | None = None) -> SimulationState:
    """The robot at `position` (2,) [m] with `velocity` (2,) [m/s] (None: at rest) at time 0.

    Raises:
        SimulationError: the model is not the point robot.
    """
    joints, _, _, _ = _robot_addresses(model)
    data = mujoco.MjData(model)
    velocity = np.zeros(2) if velocity is None else velocity
    data.qpos[joints[0]] = position
    data.qvel[joints[1]] = velocity
    mujoco.mj_forward(model, data)
    physics = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, physics, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    return SimulationState(0, physics, np.array(position, dtype=float),
                           np.array(velocity, dtype=float))


def simulate(model: mujoco.MjModel, reference: TimedTrajectory, state: SimulationState, *,
             until: float | None = None) -> tuple[TrackingLog, SimulationState]:
    """One chunk of the simulation: the robot tracks `reference` from `state` (docs/method.md
    sections 10, 11).

    The servos get the reference at every sample time from the state's on (as `track`
    describes), in one `mujoco.rollout` call. The chunk ends before the first sample at or past
    `until` (that sample is the returned state, where the next chunk starts, so that a new
    reference can take over there), or, without `until`, at the first sample at or past the
    reference's end (included in the log).

    Args:
        model: from `build_model`.
        reference: the trajectory to track, on the simulation's clock (t = 0 at step 0).
        state: where the chunk starts (`initial_state`, or the previous chunk's end).
        until: end of the chunk, [s]; None: the end of the reference.

    Returns:
        The chunk's log (its samples from the state's on) and the state after it.

    Raises:
        InputError: the simulation would run past `MAX_SIM_SECONDS`.
        SimulationError: the model is not the point robot, or MuJoCo warned or diverged.
    """
    joints, servos, ctrl, sensors = _robot_addresses(model)
    dt = model.opt.timestep
    end = reference.duration if until is None else float(until)
    check_duration(end)
    last = math.ceil(end / dt - 1e-9) + (1 if until is None else 0)  # samples before this
    count = max(last - state.step, 1 if until is None else 0)
    times = (state.step + np.arange(count)) * dt
    if count == 0:
        return _empty_log(), state
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, np.asarray(state.physics),
                       mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(model, data)
    position, velocity, acceleration = reference.sample(times)
    feed_forward = acceleration @ _effective_inertia(model, data, joints[1], servos).T
    control = np.zeros((1, count, model.nu))
    for axis in range(2):  # each servo's inputs, in MuJoCo's canonical order: pos, vel, ff
        control[0, :, ctrl[axis]:ctrl[axis] + 3] = np.column_stack(
            [position[:, axis], velocity[:, axis], feed_forward[:, axis]])
    initial = np.asarray(state.physics)
    with _quiet_mujoco():
        start = time.perf_counter()
        after, sensordata = rollout.rollout(model, data, initial[None], control)
        wall = time.perf_counter() - start
    _check_rollout(data, after[0], times, dt)
    # after[k] is the state after step k: prepend the initial one and drop the last. A full
    # physics state starts with time (1), qpos (nq), qvel (nv).
    states = np.r_[initial[None], after[0, :-1]]
    qpos, qvel = states[:, 1:1 + model.nq], states[:, 1 + model.nq:1 + model.nq + model.nv]
    final = after[0, -1]
    next_state = SimulationState(
        state.step + count, final.copy(),
        final[1 + joints[0]].copy(), final[1 + model.nq + joints[1]].copy())
    log = TrackingLog(time=times, reference=position, reference_velocity=velocity,
                      reference_acceleration=acceleration, executed=qpos[:, joints[0]],
                      executed_velocity=qvel[:, joints[1]], effort=sensordata[0][:, sensors],
                      wall_time=wall)
    return log, next_state



def _robot_addresses(model: mujoco.MjModel) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray,
                                                      np.ndarray, np.ndarray]:
    """qpos and dof addresses of joints x, y; servo ids and first ctrl index; force sensors."""
    try:
        joints = [model.joint(name) for name in AXES]
        servos = [model.actuator(name) for name in SERVOS]
        sensors = [model.sensor(name) for name in FORCE_SENSORS]
    except KeyError as exc:
        raise SimulationError(f"model: no {exc.args[0]}; expected the point robot of "
                              "models/point_robot.xml") from None
    if any(model.actuator_ctrlnum[s.id] != 3 for s in servos):
        raise SimulationError("model: actuators x_servo, y_servo must be <pid input=\"pos vel "
                              "ff\"> (3 inputs each)")
    qpos = np.array([model.jnt_qposadr[j.id] for j in joints])
    dof = np.array([model.jnt_dofadr[j.id] for j in joints])
    ids = np.array([s.id for s in servos])
    return (qpos, dof), ids, model.actuator_ctrladr[ids], model.sensor_adr[[s.id for s in sensors]]


def _effective_inertia(model: mujoco.MjModel, data: mujoco.MjData, dofs: np.ndarray,
                       servos: np.ndarray) -> np.ndarray:
    """The 2 x 2 matrix that turns a reference acceleration into the feed-forward force.

    With the implicit integrators a step solves (M + dt D) dv = dt f, D = -d(force)/d(qvel):
    the servos' kv (gear^2 kv in joint space) acts as added inertia.
    """
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    inertia = inertia[np.ix_(dofs, dofs)]
    implicit = (mujoco.mjtIntegrator.mjINT_IMPLICIT, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    if model.opt.integrator in implicit:
        kv = -model.actuator_biasprm[servos, 2] * model.actuator_gear[servos, 0] ** 2
        inertia = inertia + model.opt.timestep * np.diag(kv)
    return inertia


@contextlib.contextmanager
def _quiet_mujoco() -> Iterator[None]:
    """MuJoCo's default handler neither prints nor writes MUJOCO_LOG.TXT into the working
    folder: its warnings reach the caller as a SimulationError instead."""
    saved = mujoco.MjLogConfig.get()
    quiet = mujoco.MjLogConfig.get()
    quiet.logto_console = quiet.logto_file = False
    quiet.set()
    try:
        yield
    finally:
        saved.set()


_DIVERGED = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
             mujoco.mjtWarning.mjWARN_BADQACC)  # NaN, Inf or huge: MuJoCo reset the data
_TIME_TOLERANCE = 0.25  # of a timestep: the rollout's accumulated time may drift this far


def _check_rollout(data: mujoco.MjData, state: np.ndarray, times: np.ndarray, dt: float) -> None:
    """A one-line SimulationError if MuJoCo warned or diverged during the rollout.

    `state` (T, nstate) holds the full physics state after each step; step k starts at
    `times[k]`. `mujoco.rollout` stops stepping at the first warning and repeats the state
    reached to the end, so the warned step is the first of that repeated tail. Without a
    warning, a non-finite state or a simulation time more than a quarter step away from the
    plan (a stopped or reset rollout; rounding in MuJoCo's accumulated time stays far below
    that) also counts as divergence.
    """
    raised = [(mujoco.mjtWarning(i), w) for i, w in enumerate(data.warning) if w.number > 0]
    if raised:
        repeated = np.all(state[1:] == state[:-1], axis=1)
        fresh = np.flatnonzero(~repeated)
        step = int(fresh[-1]) + 1 if len(fresh) else 0
        what = "diverged" if any(kind in _DIVERGED for kind, _ in raised) else "warned"
        details = "; ".join(f"{kind.name}, count {w.number}: "
                            f"{_one_line(mujoco.mju_warningText(int(kind), w.lastinfo))}"
                            for kind, w in raised)
        raise SimulationError(f"MuJoCo {what} while tracking at t = {times[step]:.3f} s "
                              f"({details})")
    finite = np.isfinite(state).all(axis=1)
    on_time = np.abs(state[:, 0] - (times + dt)) <= _TIME_TOLERANCE * dt
    if not (finite.all() and on_time.all()):
        step = int(np.argmax(~(finite & on_time)))
        reason = ("non-finite state" if not finite[step] else
                  f"simulation time {state[step, 0]:.6g} s instead of {times[step] + dt:.6g} s")
        raise SimulationError(f"MuJoCo diverged while tracking at t = {times[step]:.3f} s "
                              f"({reason})")


def _one_line(text: str) -> str:
    """MuJoCo's text with every run of whitespace (newlines included) collapsed to one space."""
    return " ".join(text.split())



def tracking_summary(log: TrackingLog, trajectory: TimedTrajectory | diff_drive.DriveReference,
                     waypoints: np.ndarray, *,
                     model: mujoco.MjModel | None = None,
                     scenario: Scenario | None = None,
                     executed: Objectives | None = None) -> TrackingSummary:
    """The tracking.json record (docs/formats.md section 4).

    Errors come from the log; the deviation (distance of the reference to the waypoint
    polyline) and the per-axis peaks [x, y] of velocity, acceleration and jerk (finite
    differences of the acceleration) from the reference sampled every `SUMMARY_DT`.
    """
    times, position, velocity, acceleration = trajectory.sample_uniform(SUMMARY_DT)
    jerk = np.diff(acceleration, axis=0) / SUMMARY_DT
    error = log.error
    polyline = np.asarray(waypoints, dtype=float)

    def axes(values: np.ndarray) -> tuple[float, float]:
        x, y = (np.abs(values).max(axis=0) if len(values) else np.zeros(2)).tolist()
        return (x, y)

    return TrackingSummary(
        duration_s=trajectory.duration,
        max_error_m=float(error.max()),
        rms_error_m=float(np.sqrt(np.mean(error**2))),
        max_deviation_m=max_deviation_from_polyline(position, times, polyline,
                                                    trajectory.waypoint_times),
        peak_velocity=axes(velocity), peak_acceleration=axes(acceleration),
        peak_jerk=axes(jerk), sim_wall_s=log.wall_time,
        contacts=0 if model is None or scenario is None else contact_steps(model, scenario,
                                                                           log.executed),
        min_clearance_m=None if scenario is None else min_clearance(scenario, log.executed),
        executed_objective=None if executed is None else float(executed.J),
        executed_objectives=None if executed is None else executed.to_json(),
        **diff_drive.heading_summary(log.reference_heading, log.heading, log.lateral_speed))
