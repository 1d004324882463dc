"""`video`: run.mp4 lasts the run, each clip its fraction of it, clips.csv holds the executed
beliefs at each cut, frames show the robot where it was; bad input exits 2 with one line."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

from dubious_sim import cli, folders, pipeline
from dubious_sim.commands import video as command
from dubious_sim.errors import InputError
from dubious_sim.observers import scores
from dubious_sim.review import video
from dubious_sim.world import scenario_file

FPS = 10


def test_frames_run_from_the_start_to_the_end_of_the_motion():
    times = video.frame_times(12.34, 30)
    assert len(times) == round(12.34 * 30) and times[0] == 0.0 and times[-1] == 12.34
    assert len(video.frame_times(0.0, 30)) == 2  # a run that never moves: first and last


def test_the_point_robot_faces_where_it_goes_and_holds_it_at_rest():
    velocity = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])
    assert video.motion_heading(velocity) == pytest.approx(
        [math.pi / 2, math.pi / 2, math.pi / 2, math.pi, math.pi])


def test_clip_names_and_bad_cuts():
    assert command.clip_name(0.25) == "clip-25" and command.clip_name(0.125) == "clip-12.5"
    assert command.check_cuts((0.25, 1.0)) == (0.25, 1.0)
    for bad in ((0.0,), (1.5,), (0.5, 0.5), (float("nan"),)):
        with pytest.raises(InputError, match="--cut"):
            command.check_cuts(bad)


@pytest.mark.parametrize("argv, message", [
    (["video", "{tmp}/nothing", "--out", "{tmp}/v"], "not a run folder"),
    (["video", "{tmp}", "--out", "{tmp}/v", "--cut", "0.5,2"], "2 is not in (0, 1]"),
    (["video", "{tmp}", "--out", "{tmp}/v", "--cut", "half"], "expected fractions"),
    (["video", "{tmp}", "--out", "{tmp}/v", "--fps", "0"], "--fps"),
    (["video", "{tmp}", "--out", "{tmp}/v", "--fps", "121"], "--fps"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, message):
    status = cli.main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err
    assert status == 2
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "v").exists()


DIFF_DRIVE = scenario_file.shipped_text("fig1-decoy").split("[robot]")[0].replace(
    'name = "fig1-decoy"', 'name = "fig1-diff-drive"').replace(
    "start = [-6.0, 0.0]", "start = [-6.0, 0.0]\nstart_heading_deg = 90.0").replace(
    "motive = -1.0\n", 'motive = -1.0\nmodel = "heading"\n') \
    + '[robot]\nmodel = "diff_drive"\n'


@pytest.fixture(scope="module", params=["point", "diff_drive"])
def made(request, tmp_path_factory):
    """A run (100 STOMP iterations) and its video with three clips."""
    root = tmp_path_factory.mktemp(request.param)
    source: str | Path = "fig1-decoy"
    if request.param == "diff_drive":
        source = root / "fig1-diff-drive.toml"
        source.write_text(DIFF_DRIVE)
    run = pipeline.run(source, pipeline.RunOptions(out=root / "run", iterations=100))
    made = pipeline.video(root / "run", out=root / "video", cuts=(0.25, 0.5, 0.75), fps=FPS,
                          scenario=None if request.param == "point" else source)
    return run, made, source


@pytest.mark.slow
def test_the_videos_last_the_run_and_its_fractions(made):
    run, result, _ = made
    duration = run.trajectory.duration
    names = [p.name for p in result.files]
    assert names == ["run.mp4", "clip-25.mp4", "clip-50.mp4", "clip-75.mp4", "clips.csv"]
    for name, fraction in zip(names[:-1], (1.0, 0.25, 0.5, 0.75), strict=True):
        frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(result.out / name))
        assert abs(frames - fraction * duration * FPS) <= 1
        assert abs(seconds - fraction * duration) <= 1.0 / FPS
    manifest = json.loads((result.out / folders.MANIFEST).read_text())
    assert set(manifest["files"]) == set(names)


@pytest.mark.slow
def test_clips_csv_holds_the_executed_beliefs_at_each_cut(made):
    run, result, _ = made
    s, log = run.scenario, run.log
    rows = list(csv.DictReader((result.out / "clips.csv").open()))
    assert [r["clip"] for r in rows] == ["clip-25", "clip-50", "clip-75"]
    # The diff drive's observer reads its real heading (the heading model).
    beliefs = scores.live_evaluation(s, log.executed, log.time, duration=run.trajectory.duration,
                                     n_waypoints=len(run.plan.waypoints),
                                     headings=log.heading).beliefs
    for row in rows:
        fraction = float(row["fraction"])
        step = int(np.searchsorted(log.time, fraction * run.trajectory.duration, "right")) - 1
        assert row["true_goal"] == s.true_goal
        for k, obs in enumerate(s.observers):
            for g, goal in enumerate(s.goals):
                assert float(row[f"p_{obs.name}_{goal.name}"]) == pytest.approx(
                    beliefs[k, step, g], abs=1e-6)


@pytest.mark.slow
def test_the_last_frame_shows_the_robot_at_its_final_position(made):
    run, result, source = made
    motion = command.read_run(run.out, None if source == "fig1-decoy" else source)
    painter = video._Painter(motion)
    sx, ox, sy, oy = painter.affine
    x, y = run.log.executed[-1]
    col, row = round(x * sx + ox), round(y * sy + oy)
    reader = imageio_ffmpeg.read_frames(str(result.out / "run.mp4"))
    meta = next(reader)
    *_, last = reader
    frame = np.frombuffer(last, dtype=np.uint8).reshape(meta["size"][1], meta["size"][0], 3)
    patch = frame[row - 3:row + 4, col - 3:col + 4].reshape(-1, 3).astype(int)
    # The robot's blue (encoded, so approximately) at its centre.
    assert np.abs(patch - np.array(video.ROBOT_COLOR)).sum(axis=1).min() < 60


@pytest.mark.slow
def test_an_existing_video_folder_is_kept_without_force(made, capsys):
    run, result, source = made
    argv = ["video", str(run.out), "--out", str(result.out)]
    if source != "fig1-decoy":
        argv += ["--scenario", str(source)]
    before = (result.out / "run.mp4").read_bytes()
    assert cli.main(argv) == 2
    assert "already exists" in capsys.readouterr().err
    assert (result.out / "run.mp4").read_bytes() == before


@pytest.mark.slow
def test_a_clip_gives_nothing_away_about_the_true_goal(made):
    run, result, source = made
    motion = command.read_run(run.out, None if source == "fig1-decoy" else source)
    sx, ox, sy, oy = video._Painter(motion, stimulus=True).affine
    reader = imageio_ffmpeg.read_frames(str(result.out / "clip-25.mp4"))
    meta = next(reader)
    *_, last = reader
    frame = np.frombuffer(last, dtype=np.uint8).reshape(meta["size"][1], meta["size"][0], 3)
    for goal in motion.scenario.goals:  # every goal the same grey disc
        x, y = goal.position
        centre = frame[round(y * sy + oy), round(x * sx + ox)].astype(int)
        assert np.abs(centre - 140).max() < 30, (goal.name, centre)
    assert (frame[:, video.STIMULUS_MAP_BOX[2] + 5:] > 245).all()  # no belief panel, no clock


@pytest.mark.slow
def test_the_same_run_gives_the_same_video(made, tmp_path):
    run, result, source = made
    again = pipeline.video(run.out, out=tmp_path / "again", fps=FPS,
                           scenario=None if source == "fig1-decoy" else source)
    assert (again.out / "run.mp4").read_bytes() == (result.out / "run.mp4").read_bytes()
