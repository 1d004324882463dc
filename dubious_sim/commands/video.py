"""`video`: a run's motion as videos for studies with people, from the run's files: run.mp4,
the clips cut at fractions of its duration and clips.csv (docs/formats.md section 9)."""

from __future__ import annotations

import io
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dubious_sim import folders, outputs
from dubious_sim.commands.common import ProgressCallback, load, report, review_steps
from dubious_sim.errors import InputError
from dubious_sim.observers import scores
from dubious_sim.world import files, scenario_file
from dubious_sim.world.scenario import Scenario

RUN_INPUTS = ("plan.json", "trajectory.csv", "tracking.json")
"""The run files a video is made from."""
DEFAULT_FPS = 30
"""Frames per second unless --fps says otherwise."""
MAX_VIDEO_FRAMES = 120 * 600 + 1
"""Most frames of one video: 600 s (the simulation cap) at 120 frames per second."""


@dataclass(frozen=True)
class VideoResult:
    """What `video` wrote."""

    out: Path
    """The output folder."""
    files: tuple[Path, ...]
    """run.mp4, then each clip, then clips.csv (with cuts)."""
    frames: int
    """Frames of run.mp4."""
    duration_s: float
    """The run's duration, [s]."""
    clips: tuple[dict[str, float | str], ...]
    """clips.csv's rows."""


def clip_name(fraction: float) -> str:
    """clip-25 for 0.25, clip-12.5 for 0.125: the percentage of the run it shows."""
    return f"clip-{fraction * 100:.6g}"


def check_cuts(cuts: tuple[float, ...]) -> tuple[float, ...]:
    """Cut fractions: each in (0, 1], distinct clip names; in the order given.

    Raises:
        InputError: a bad fraction.
    """
    names: set[str] = set()
    for cut in cuts:
        if not (0.0 < cut <= 1.0):
            raise InputError(f"--cut {cut:g}: expected fractions of the run's duration in "
                             "(0, 1], e.g. --cut 0.25,0.5,0.75")
        if clip_name(cut) in names:
            raise InputError(f"--cut {cut:g}: given twice ({clip_name(cut)})")
        names.add(clip_name(cut))
    return tuple(cuts)


def check_fps(fps: int) -> int:
    """Raises InputError outside `review.video.FPS_RANGE`."""
    from dubious_sim.review.video import FPS_RANGE

    low, high = FPS_RANGE
    if not low <= fps <= high:
        raise InputError(f"--fps {fps}: expected a whole number of frames per second from "
                         f"{low} to {high}")
    return fps


def video(run_dir: str | Path, *, out: str | Path, cuts: tuple[float, ...] = (),
          fps: int = DEFAULT_FPS, scenario: str | Path | None = None,
          force: bool = False, progress: ProgressCallback | None = None) -> VideoResult:
    """Render a run folder's motion to `out`/run.mp4 and, per cut, a clip and a row of
    clips.csv (docs/formats.md section 9).

    Args:
        run_dir: a folder written by `dubious-sim run`.
        out: the output folder (refused if it exists, unless `force`).
        cuts: fractions of the run's duration in (0, 1].
        fps: frames per second.
        scenario: the scenario the run was made from; by default the shipped one named in
            its plan.json.
        force: replace an existing `out` folder.
        progress: called as each video starts (done / total videos).

    Raises:
        InputError: not a run folder, its files do not parse, bad cuts or fps.
        OutputError: the folder or a video cannot be written.
    """
    from dubious_sim.review import video as render

    cuts = check_cuts(tuple(cuts))
    check_fps(fps)
    report(progress, "reading the run and its live beliefs")
    motion = read_run(Path(run_dir), scenario)
    if render.frame_count(motion.duration, fps) > MAX_VIDEO_FRAMES:
        raise InputError(f"{run_dir}: a {motion.duration:.6g} s run at {fps} frames per "
                         f"second is more than {MAX_VIDEO_FRAMES} frames")
    rows: list[dict[str, float | str]] = []
    with folders.output_folder(out, force=force) as work:
        names = ["run.mp4"] + [f"{clip_name(c)}.mp4" for c in cuts]
        for k, (name, fraction) in enumerate(zip(names, (1.0, *cuts), strict=True)):
            report(progress, f"rendering and encoding {name}", k, len(names))
            scratch = work / f".{name}.encoding.mp4"
            # The clips are a study's stimuli: nothing on them gives the true goal away.
            render.encode(render.frames(motion, fps, fraction=fraction,
                                        stimulus=name != "run.mp4"), fps, scratch)
            outputs.write_atomic(work / name, scratch.read_bytes())
            scratch.unlink()
        for cut in cuts:
            rows.append(clip_row(motion, clip_name(cut), cut))
        if cuts:
            outputs.write_atomic(work / "clips.csv", clips_csv(motion.scenario, rows))
            names.append("clips.csv")
    out_path = folders.resolve(out)
    return VideoResult(out=out_path, files=tuple(out_path / n for n in names),
                       frames=render.frame_count(motion.duration, fps),
                       duration_s=motion.duration, clips=tuple(rows))


def clip_row(motion, name: str, fraction: float) -> dict[str, float | str]:
    """clips.csv's row of a clip: the executed beliefs at the cut time (the last belief
    sample at or before it, the state the clip's last frame shows)."""
    s = motion.scenario
    t = fraction * motion.duration
    i = max(int(np.searchsorted(motion.belief_time, t, side="right")) - 1, 0)
    row: dict[str, float | str] = {"clip": name, "fraction": fraction, "true_goal": s.true_goal}
    for k, obs in enumerate(s.observers):
        for g, goal in enumerate(s.goals):
            row[f"p_{obs.name}_{goal.name}"] = float(motion.beliefs[k, i, g])
    return row


def clips_csv(scenario: Scenario, rows: list[dict[str, float | str]]) -> str:
    """clips.csv: one row per clip; beliefs with 10 significant digits."""
    header = ["clip", "fraction", "true_goal"] + [
        f"p_{o.name}_{g.name}" for o in scenario.observers for g in scenario.goals]
    lines = [",".join(_csv_field(h) for h in header)]
    for row in rows:
        lines.append(",".join(_csv_field(row[h]) if isinstance(row[h], str)
                              else f"{float(row[h]):.10g}" for h in header))
    return "\n".join(lines) + "\n"


def _csv_field(text: str) -> str:
    """A CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180)."""
    return f'"{text.replace(chr(34), 2 * chr(34))}"' if any(c in text for c in ',"\r\n') \
        else text


def read_run(run_dir: Path, scenario: str | Path | None):
    """The motion of a run folder (`review.video.RunMotion`): its scenario, plan, executed
    positions and headings, duration, and the live beliefs recomputed on the executed
    positions as `run` computes them.

    Raises:
        InputError: not a run folder, or a file that does not parse (one line naming it).
    """
    from dubious_sim.execution.schedule import MAX_SIM_SECONDS
    from dubious_sim.review.video import RunMotion, motion_heading

    shown = scenario_file.printable_label(str(run_dir))
    if not run_dir.is_dir() or not (run_dir / folders.MANIFEST).is_file() or \
            any(not (run_dir / name).is_file() for name in RUN_INPUTS):
        raise InputError(f"{shown}: not a run folder (expected {', '.join(RUN_INPUTS)} and "
                         f"{folders.MANIFEST} from dubious-sim run)")
    plan = _json(run_dir / "plan.json")
    tracking = _json(run_dir / "tracking.json")
    try:
        name = str(plan["scenario"])
        waypoints = np.asarray(plan["waypoints"], dtype=float).reshape(-1, 2)
        duration = float(tracking["duration_s"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{shown}: plan.json or tracking.json is not a run's (expected "
                         "scenario, waypoints and duration_s)") from None
    if not (len(waypoints) >= 2 and np.all(np.isfinite(waypoints))):
        raise InputError(f"{shown}/plan.json: waypoints: expected two or more finite [x, y] "
                         "points")
    # A run lasts more than 0 s and at most the cap on simulated time: 1e308 s overflowed the
    # frame count (a traceback) and 0 s divided by zero in the beliefs' step index.
    if not (math.isfinite(duration) and 0 < duration <= MAX_SIM_SECONDS):
        raise InputError(f"{shown}/tracking.json: duration_s {duration!r}: expected a run's "
                         f"duration, > 0 and at most {MAX_SIM_SECONDS:g} s")
    if scenario is None:
        if name not in scenario_file.shipped_ids():
            raise InputError(f"{shown}/plan.json: scenario {name!r} is not a shipped one; pass "
                             "--scenario FILE (the file the run was made from)")
        scenario = name
    s = load(scenario)
    if s.name != name:
        raise InputError(f"{shown}/plan.json: made for scenario {name!r}, not {s.name!r} "
                         "(--scenario)")
    table = _trajectory(run_dir / "trajectory.csv", shown)
    time, executed = table["t"], np.column_stack([table["x"], table["y"]])
    heading = table["heading"] if "heading" in table else \
        motion_heading(np.column_stack([table["vx"], table["vy"]]))
    # Thinned as `run` thins them (at most MAX_REVIEW_VALUES values).
    steps = review_steps(len(time), len(s.observers), len(s.goals))
    beliefs = scores.live_evaluation(
        s, executed[steps], time[steps], duration=duration, n_waypoints=len(waypoints),
        headings=table["heading"][steps] if "heading" in table else None).beliefs
    return RunMotion(scenario=s, plan=waypoints, time=time, executed=executed,
                     heading=heading, duration=duration, belief_time=time[steps],
                     beliefs=beliefs)


MAX_RUN_JSON_BYTES = 1 << 26
"""plan.json and tracking.json of a run folder: larger ones are not `run`'s (a plan at every
cap holds a few megabytes)."""
MAX_TRAJECTORY_BYTES = 1 << 28
"""trajectory.csv of a run folder: 300 000 steps (the simulated-time cap) of 13 columns in
full precision take about 100 MB."""


def _json(path: Path) -> dict:
    try:
        data = json.loads(files.read_bounded(path, MAX_RUN_JSON_BYTES).decode("utf-8"))
    except (OSError, files.ReadRefused, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InputError(f"{scenario_file.printable_label(str(path))}: cannot read it: "
                         f"{' '.join(str(exc).split())}") from None
    if not isinstance(data, dict):
        raise InputError(f"{scenario_file.printable_label(str(path))}: expected a JSON object")
    return data


def _trajectory(path: Path, shown: str) -> dict[str, np.ndarray]:
    """trajectory.csv's columns by name (docs/formats.md section 4)."""
    try:
        text = files.read_bounded(path, MAX_TRAJECTORY_BYTES).decode("utf-8")
        header = text.split("\n", 1)[0].strip().split(",")
        with warnings.catch_warnings():  # no rows: refused below, not warned about on stderr
            warnings.simplefilter("ignore", UserWarning)
            values = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    except (OSError, files.ReadRefused, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{shown}/trajectory.csv: cannot read it: "
                         f"{' '.join(str(exc).split())}") from None
    needed = {"t", "x", "y", "vx", "vy"}
    if not needed <= set(header) or values.shape[1] != len(header) or len(values) < 1 \
            or not np.isfinite(values).all() or np.any(np.diff(values[:, 0]) <= 0):
        raise InputError(f"{shown}/trajectory.csv: expected the columns of "
                         f"docs/formats.md section 4 (t increasing, finite numbers)")
    return {name: values[:, k] for k, name in enumerate(header)}
