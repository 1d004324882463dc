"""Videos of a run, for studies with people: frames drawn with numpy on a still background,
encoded to H.264 by imageio-ffmpeg's bundled ffmpeg; the only imageio_ffmpeg import.

docs/method.md section 12 describes the frames, docs/formats.md the files.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from dubious_sim.errors import OutputError
from dubious_sim.observers import visibility
from dubious_sim.review import figures, palette
from dubious_sim.world.scenario import Scenario

SIZE = (1280, 720)
"""Frame size (width, height), [px]: 720p, a multiple of H.264's 16-pixel blocks."""
MAP_BOX = (60, 14, 870, 680)
"""The map's area (left, top, right, bottom), [px]."""
STIMULUS_MAP_BOX = (235, 14, 1045, 680)
"""The map's area in a stimulus (no belief panel beside it: centred), [px]."""
PANEL = (890, 1260)
"""The belief panel's left and right edges, [px]."""
MAX_PANEL_OBSERVERS = 6
"""Observers whose beliefs the panel shows (the first ones in file order)."""
MAX_PANEL_GOALS = 8
"""Goals per observer in the panel (the first ones in file order)."""
FPS_RANGE = (1, 120)
"""Frame rates accepted, [1/s]."""
VIEW_CELL = 4
"""A moving observer's view is evaluated on a grid of this many pixels, [px]."""
ROBOT_COLOR: palette.RGB = (31, 80, 200)
TRAIL_COLOR: palette.RGB = (20, 20, 20)
_EMPTY_BAR: palette.RGB = (228, 228, 228)
_VIEW_ALPHA = 0.28


@dataclass(frozen=True)
class RunMotion:
    """What a video shows of a run (read from its files)."""

    scenario: Scenario
    """The world and observers."""
    plan: np.ndarray
    """Planned waypoints, shape (N, 2), [m]."""
    time: np.ndarray
    """Simulation sample times, shape (T,), [s]."""
    executed: np.ndarray
    """Executed positions, shape (T, 2), [m]."""
    heading: np.ndarray
    """The robot's heading (the diff drive's yaw, or the point's direction of motion), shape
    (T,), [rad]."""
    duration: float
    """The run's duration (its trajectory's), [s]."""
    belief_time: np.ndarray
    """Times of the executed (live) beliefs, shape (B,), [s]: every simulation sample, or
    evenly thinned ones for very large runs."""
    beliefs: np.ndarray
    """Executed beliefs per observer at `belief_time`, shape (O, B, G)."""


def frame_count(duration: float, fps: float) -> int:
    """Frames of a video of `duration` [s]: round(duration * fps), at least 2 (the first and
    the last state)."""
    return max(round(duration * fps), 2)


def frame_times(duration: float, fps: float) -> np.ndarray:
    """The times the frames show, shape (F,), [s]: evenly from 0 to `duration`, so that the
    last frame shows the state at the end (of the run, or of a clip at its cut)."""
    return np.linspace(0.0, duration, frame_count(duration, fps))


def motion_heading(velocity: np.ndarray, *, rest: float = 1e-3) -> np.ndarray:
    """The direction of motion, shape (T,), [rad], from velocities (T, 2) [m/s]: held while
    slower than `rest` [m/s] (the first moving sample's before it moves; 0 if it never
    moves)."""
    speed = np.linalg.norm(velocity, axis=1)
    moving = speed >= rest
    if not moving.any():
        return np.zeros(len(velocity))
    index = np.maximum.accumulate(np.where(moving, np.arange(len(speed)), -1))
    index = np.where(index < 0, int(np.argmax(moving)), index)
    return np.arctan2(velocity[index, 1], velocity[index, 0])


class _Painter:
    """Draws frames: the still background once, then per frame the moving views, the trail,
    the robot with its heading, and (unless a stimulus) the beliefs and the clock.

    A stimulus (`stimulus=True`, the clips) shows what a study's viewer may see: no plan, no
    true goal or decoy marked, no beliefs, no clock."""

    def __init__(self, motion: RunMotion, *, stimulus: bool = False) -> None:
        s = motion.scenario
        self.motion = motion
        self.stimulus = stimulus
        hues = palette.observer_hues(s)
        shown = list(range(min(len(s.observers), MAX_PANEL_OBSERVERS)))
        goals = list(range(min(len(s.goals), MAX_PANEL_GOALS)))
        self.goal_colours = np.array([palette.goal_colors(s)[g] for g in goals], dtype=float)
        left, right = PANEL
        rows = len(shown) * (len(goals) + 1.5) + 2
        step = float(np.clip((MAP_BOX[3] - MAP_BOX[1] - 40) / rows, 8, 26))
        texts: list[tuple[float, float, str, palette.RGB]] = [
            (left, 24, "what each observer believes: P(goal)", (40, 40, 40))]
        self.bars: list[tuple[int, int, int, int, int]] = []  # observer, goal, x0, y0, y1
        y = 24 + 1.5 * step
        labels = palette.goal_labels(s)
        for k in shown:
            obs = s.observers[k]
            texts.append((left, y, f"{obs.name} (M={obs.motive:+.2f})", hues[k]))
            y += step
            for g in goals:
                texts.append((left + 8, y, labels[g], (60, 60, 60)))
                self.bars.append((k, g, left + 130, round(y - 0.35 * step),
                                  round(y + 0.35 * step)))
                y += step
            y += 0.5 * step
        if len(s.observers) > len(shown):
            texts.append((left, y, f"+ {len(s.observers) - len(shown)} more observers",
                          (90, 90, 90)))
        self.clock = (left, right, MAP_BOX[3] - 14, MAP_BOX[3] - 4)
        texts.append((left, MAP_BOX[3] - 30, f"time 0 to {motion.duration:.1f} s",
                      (60, 60, 60)))
        if stimulus:
            texts, self.bars = [], []
        self.background, (sx, ox, sy, oy) = figures.video_background(
            s, None if stimulus else motion.plan, size=SIZE,
            map_box=STIMULUS_MAP_BOX if stimulus else MAP_BOX, texts=texts)
        self.affine = (sx, ox, sy, oy)
        self.panel_right = right
        self.columns = np.rint(motion.executed[:, 0] * sx + ox).astype(int)
        self.rows = np.rint(motion.executed[:, 1] * sy + oy).astype(int)
        self.radius = max(s.robot.radius * abs(sx), 10.0)
        self.moving = [(k, s.observers[k], palette.observer_color(s.observers[k], hues[k]))
                       for k in range(len(s.observers)) if s.observers[k].moving]
        self.view_model = visibility.view_model(
            replace(s, observers=tuple(o for _, o, _ in self.moving))) if self.moving else None
        self.grid = self._view_grid()
        self._cell = [a.ravel() for a in np.mgrid[0:VIEW_CELL, 0:VIEW_CELL]]
        self.reset()

    def reset(self) -> None:
        """Start a new video: the background without a trail."""
        self.canvas = self.background.copy()
        self.trail = np.zeros(SIZE[::-1], dtype=bool)
        self.drawn = 0

    def _view_grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cell rows and columns of the map area inside the bounds, and their points (M, 2)."""
        sx, ox, sy, oy = self.affine
        xmin, ymin, xmax, ymax = self.motion.scenario.bounds
        c0, c1 = sorted((xmin * sx + ox, xmax * sx + ox))
        r0, r1 = sorted((ymin * sy + oy, ymax * sy + oy))
        cols = np.arange(max(int(c0), 0), min(int(c1) + 1, SIZE[0]), VIEW_CELL)
        rows = np.arange(max(int(r0), 0), min(int(r1) + 1, SIZE[1]), VIEW_CELL)
        cc, rr = np.meshgrid(cols, rows)
        centre = VIEW_CELL / 2
        points = np.column_stack([((cc + centre - ox) / sx).ravel(),
                                  ((rr + centre - oy) / sy).ravel()])
        return rr.ravel(), cc.ravel(), points

    def frame(self, t: float) -> np.ndarray:
        """The frame at time `t` [s], shape (height, width, 3), uint8; frames of one video are
        drawn in time order (the trail grows)."""
        m = self.motion
        i = max(int(np.searchsorted(m.time, t, side="right")) - 1, 0)
        rows, cols = _stamp(self.rows[self.drawn:i + 1], self.columns[self.drawn:i + 1], 1)
        self.canvas[rows, cols] = TRAIL_COLOR  # the trail stays on the canvas
        self.trail[rows, cols] = True
        self.drawn = i
        image = self.canvas.copy()
        if self.view_model is not None:
            self._views(image, t)
            image[self.trail] = TRAIL_COLOR  # over the views
        self._robot(image, i)
        if self.stimulus:
            return image
        self._beliefs(image, max(int(np.searchsorted(m.belief_time, t, side="right")) - 1, 0))
        left, right, top, bottom = self.clock
        image[top:bottom, left:right] = _EMPTY_BAR
        done = left + round((right - left) * min(t / m.duration, 1.0) if m.duration > 0 else 1)
        image[top:bottom, left:done] = (90, 90, 90)
        return image

    def _views(self, image: np.ndarray, t: float) -> None:
        rows, cols, points = self.grid
        seen = visibility.model_masks(self.view_model, points, times=np.full(len(points), t))
        for (_, obs, colour), mask in zip(self.moving, seen, strict=True):
            r = (rows[mask][:, None] + self._cell[0]).ravel()
            c = (cols[mask][:, None] + self._cell[1]).ravel()
            keep = (r < SIZE[1]) & (c < SIZE[0])
            r, c = r[keep], c[keep]
            image[r, c] = (image[r, c] * (1 - _VIEW_ALPHA)
                           + np.array(colour) * _VIEW_ALPHA).astype(np.uint8)
            (position,), (heading,) = obs.sensor.poses(np.array([t]))
            self._disc(image, position, 5.0, colour)
            self._line(image, position, heading, 30.0, colour, 2)

    def _robot(self, image: np.ndarray, i: int) -> None:
        m = self.motion
        centre = m.executed[i]
        self._disc(image, centre, self.radius + 1.5, (15, 15, 15))
        self._disc(image, centre, self.radius, ROBOT_COLOR)
        heading = float(m.heading[i])
        self._line(image, centre, heading, 0.9 * self.radius, (255, 255, 255), 3)
        # An arrowhead past the body: the way the robot faces.
        r, c = self._pixel(centre)
        tip = 2.3 * self.radius
        ahead, side = np.array([-math.sin(heading), math.cos(heading)]), \
            np.array([math.cos(heading), math.sin(heading)])
        base = np.array([r, c]) + ahead * (self.radius + 1.0)
        _triangle(image, np.array([r, c]) + ahead * tip, base + side * 0.6 * self.radius,
                  base - side * 0.6 * self.radius, (15, 15, 15))

    def _beliefs(self, image: np.ndarray, i: int) -> None:
        left = self.panel_right
        for k, g, x0, y0, y1 in self.bars:
            p = float(self.motion.beliefs[k, i, g])
            image[y0:y1, x0:left] = _EMPTY_BAR
            image[y0:y1, x0:x0 + round((left - x0) * p)] = self.goal_colours[g]

    def _pixel(self, p: np.ndarray) -> tuple[float, float]:
        sx, ox, sy, oy = self.affine
        return float(p[1] * sy + oy), float(p[0] * sx + ox)

    def _disc(self, image: np.ndarray, p: np.ndarray, radius: float,
              colour: palette.RGB) -> None:
        r, c = self._pixel(p)
        span = math.ceil(radius)
        rr, cc = np.mgrid[-span:span + 1, -span:span + 1]
        inside = rr**2 + cc**2 <= radius**2
        rows, cols = np.rint(r + rr[inside]).astype(int), np.rint(c + cc[inside]).astype(int)
        keep = (rows >= 0) & (rows < SIZE[1]) & (cols >= 0) & (cols < SIZE[0])
        image[rows[keep], cols[keep]] = colour

    def _line(self, image: np.ndarray, p: np.ndarray, heading: float, length: float,
              colour: palette.RGB, width: int) -> None:
        """A segment from p along `heading` (counter-clockwise from +x), `length` [px]."""
        r, c = self._pixel(p)
        s = np.linspace(0.0, length, max(int(length * 2), 2))
        rows = np.rint(r - s * math.sin(heading)).astype(int)  # rows grow downwards
        cols = np.rint(c + s * math.cos(heading)).astype(int)
        image[_stamp(rows, cols, width // 2)] = colour


def _stamp(rows: np.ndarray, cols: np.ndarray, half: int) -> tuple[np.ndarray, np.ndarray]:
    """The pixels within `half` of each (row, col) (a square), inside the frame."""
    offsets = np.arange(-half, half + 1)
    r = (rows[:, None, None] + offsets[None, :, None]).repeat(len(offsets), 2).ravel()
    c = (cols[:, None, None] + offsets[None, None, :]).repeat(len(offsets), 1).ravel()
    keep = (r >= 0) & (r < SIZE[1]) & (c >= 0) & (c < SIZE[0])
    return r[keep], c[keep]


def _triangle(image: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray,
              colour: palette.RGB) -> None:
    """Fill the triangle of corners (row, col) a, b, c."""
    low = np.floor(np.minimum(np.minimum(a, b), c)).astype(int)
    high = np.ceil(np.maximum(np.maximum(a, b), c)).astype(int)
    rr, cc = np.mgrid[low[0]:high[0] + 1, low[1]:high[1] + 1]
    p = np.stack([rr.ravel(), cc.ravel()], axis=1).astype(float)

    def side(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return (v[0] - u[0]) * (p[:, 1] - u[1]) - (v[1] - u[1]) * (p[:, 0] - u[0])

    d1, d2, d3 = side(a, b), side(b, c), side(c, a)
    inside = ((d1 >= 0) & (d2 >= 0) & (d3 >= 0)) | ((d1 <= 0) & (d2 <= 0) & (d3 <= 0))
    r, q = rr.ravel()[inside], cc.ravel()[inside]
    keep = (r >= 0) & (r < SIZE[1]) & (q >= 0) & (q < SIZE[0])
    image[r[keep], q[keep]] = colour


def frames(motion: RunMotion, fps: float, *, fraction: float = 1.0,
           stimulus: bool = False) -> Iterator[np.ndarray]:
    """The frames of the motion up to `fraction` of its duration (1: the whole run); a
    stimulus shows no plan, goal marks, beliefs or clock (`_Painter`)."""
    painter = _Painter(motion, stimulus=stimulus)
    for t in frame_times(fraction * motion.duration, fps):
        yield painter.frame(float(t))


def encode(images: Iterator[np.ndarray], fps: float, path: Path) -> None:
    """Encode frames to an H.264 MP4 at `path` with the bundled ffmpeg (no download).

    Raises:
        OutputError: ffmpeg failed (one line naming the file).
    """
    import imageio_ffmpeg

    writer = imageio_ffmpeg.write_frames(
        str(path), SIZE, fps=fps, codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
        quality=None, macro_block_size=16, ffmpeg_log_level="error",
        output_params=["-crf", "20", "-preset", "veryfast", "-movflags", "+faststart",
                       "-fflags", "+bitexact", "-flags:v", "+bitexact", "-map_metadata", "-1"])
    try:
        writer.send(None)
        for image in images:
            writer.send(np.ascontiguousarray(image))
        writer.close()
    except (OSError, RuntimeError) as exc:
        writer.close()
        raise OutputError(f"{path}: cannot encode the video: {' '.join(str(exc).split())}") \
            from None


def video_frames(path: Path) -> tuple[int, float]:
    """(frames, seconds) of a video file, counted by ffmpeg."""
    import imageio_ffmpeg

    return imageio_ffmpeg.count_frames_and_secs(str(path))
