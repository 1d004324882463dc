"""Reading Moving AI grid maps (`.map`) and deceptive path-planning problems (`.GR`).

docs/formats.md section 11 gives both formats, the way a cell becomes a unit square (y up) and
the rules a problem must meet. Every bad input is a `ScenarioError` of one line naming the file,
the line and what was expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dubious_sim.errors import ScenarioError
from dubious_sim.world import files
from dubious_sim.world.scenario import MAX_COORDINATE

PASSABLE = frozenset(".GS")
"""Cells a robot may enter."""
BLOCKED = frozenset("@OTW")
"""Cells it may not (out of bounds, trees, water)."""
MAX_SIDE = 4096
"""Largest width or height read (a 4096 x 4096 grid holds 16.8 million cells)."""
MAX_FILE_BYTES = 32 * 2**20
"""A map or problem file larger than this is refused before it is read."""
MAX_DIGITS = 9
"""An integer in a map, a problem file or a problem's number has at most this many digits."""


def plain_integer(text: str) -> bool:
    """True if `text` is a non-negative integer of ASCII digits, at most `MAX_DIGITS` of them:
    `str.isdigit` also takes digits such as "²" that `int` refuses, and `int` refuses more
    than 4300 digits."""
    return text.isascii() and text.isdigit() and len(text) <= MAX_DIGITS


@dataclass(frozen=True)
class GridMap:
    """An octile grid map."""

    name: str
    """The file's name without `.map`, e.g. "49_low"."""
    blocked: np.ndarray
    """Blocked cells, bool, shape (H, W), indexed [row, col], row 0 the file's top row."""

    @property
    def height(self) -> int:
        """Rows H."""
        return int(self.blocked.shape[0])

    @property
    def width(self) -> int:
        """Columns W."""
        return int(self.blocked.shape[1])

    def centre(self, cell: tuple[int, int]) -> tuple[float, float]:
        """The continuous centre (x, y) [m] of cell (col, row): x = col + 1/2, y = H - row - 1/2."""
        col, row = cell
        return (col + 0.5, self.height - row - 0.5)


@dataclass(frozen=True)
class Problem:
    """One line of a `.GR` file: a start, the real goal and the fake goals, as (col, row)."""

    index: int
    """K: the line's number counting from 1 after the header."""
    map: str
    """The map's name as the line gives it (with or without `.map`)."""
    optimal_cost: float
    """The file's optimal octile cost from start to real goal."""
    start: tuple[int, int]
    """Start cell (col, row)."""
    real: tuple[int, int]
    """The real goal's cell (col, row)."""
    fakes: tuple[tuple[int, int], ...]
    """The fake goals' cells (col, row), one or more."""
    line: int
    """The line of the file it came from (1-based, the header is line 1)."""

    @property
    def map_name(self) -> str:
        """The map's name without `.map`."""
        return self.map[:-4] if self.map.endswith(".map") else self.map


def read_text_file(path: Path, label: str, what: str, limit: int = MAX_FILE_BYTES) -> str:
    """A text file of at most `limit` bytes, UTF-8, read by the bounded reader
    (`files.read_bounded`: a FIFO or a device there is refused, never waited on; an open()
    of a FIFO hung the command)."""
    try:
        raw = files.read_bounded(path, limit)
    except files.ReadRefused as exc:
        if exc.size is None:
            raise ScenarioError(f"{label}: {exc}; expected {what}") from None
        raise ScenarioError(f"{label}: more than {limit} bytes; at most that many") from None
    except OSError as exc:
        raise ScenarioError(f"{label}: cannot read: {exc.strerror}") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ScenarioError(f"{label}: not UTF-8 text; expected {what}") from None


def read_map(path: str | Path) -> GridMap:
    """Read a Moving AI map: `type octile`, `height H`, `width W`, `map`, then H rows of W cells.

    Raises:
        ScenarioError: a missing or malformed header line, a row shorter or longer than the
            declared width, too few or too many rows, an unknown cell character.
    """
    path = Path(path)
    label = str(path)
    lines = read_text_file(path, label, "a Moving AI .map file").splitlines()
    header: dict[str, str] = {}
    expected = (("type", "type octile"), ("height", "height H"), ("width", "width W"))
    for number, (key, shape) in enumerate(expected, start=1):
        parts = lines[number - 1].split() if number <= len(lines) else []
        if len(parts) != 2 or parts[0] != key:
            shown = lines[number - 1][:60] if number <= len(lines) else "end of file"
            raise ScenarioError(f"{label}: line {number}: {shown!r}: expected '{shape}'")
        header[key] = parts[1]
    if header["type"] != "octile":
        raise ScenarioError(f"{label}: line 1: type {header['type'][:60]!r}: expected 'type "
                            "octile'")
    sides = {}
    for number, key in ((2, "height"), (3, "width")):
        text = header[key]
        if not plain_integer(text) or not 1 <= int(text) <= MAX_SIDE:
            raise ScenarioError(f"{label}: line {number}: {key} {text[:60]!r}: expected an "
                                f"integer in 1..{MAX_SIDE}")
        sides[key] = int(text)
    if len(lines) < 4 or lines[3].strip() != "map":
        shown = lines[3][:60] if len(lines) >= 4 else "end of file"
        raise ScenarioError(f"{label}: line 4: {shown!r}: expected 'map'")
    height, width = sides["height"], sides["width"]
    rows = lines[4:]
    while rows and not rows[-1].strip():
        rows.pop()  # trailing blank lines
    if len(rows) != height:
        raise ScenarioError(f"{label}: {len(rows)} map rows after line 4; expected height = "
                            f"{height}")
    blocked = np.zeros((height, width), dtype=bool)
    for r, row in enumerate(rows):
        row = row.rstrip("\r")
        if len(row) != width:
            raise ScenarioError(f"{label}: line {r + 5}: a row of {len(row)} cells; expected "
                                f"width = {width}")
        unknown = set(row) - PASSABLE - BLOCKED
        if unknown:
            bad = sorted(unknown)[0]
            raise ScenarioError(f"{label}: line {r + 5}: cell {row.index(bad)} is {bad!r}; "
                                "expected one of . G S (passable) or @ O T W (blocked)")
        blocked[r] = np.frombuffer(row.encode("ascii"), dtype=np.uint8) != ord(".")
        for c in "GS":
            blocked[r] &= np.frombuffer(row.encode("ascii"), dtype=np.uint8) != ord(c)
    blocked.flags.writeable = False
    name = path.name[:-4] if path.name.endswith(".map") else path.name
    return GridMap(name=name, blocked=blocked)


def read_problems(path: str | Path) -> list[Problem]:
    """Read a `.GR` file: a header line, then `map,optcost,n,sx,sy,rx,ry,f1x,f1y,...`.

    `n` counts the fake goals; coordinates are (col, row). Blank lines are skipped.

    Raises:
        ScenarioError: a line of the wrong shape, naming the file and the line.
    """
    path = Path(path)
    label = str(path)
    lines = read_text_file(path, label, "a .GR problem file").splitlines()
    problems: list[Problem] = []
    shape = "'map,optcost,n,sx,sy,rx,ry,f1x,f1y,...' with n fake goals"
    for number, text in enumerate(lines[1:], start=2):
        if not text.strip():
            continue
        fields = [f.strip() for f in text.split(",")]
        while fields and fields[-1] == "":
            fields.pop()  # a trailing comma
        where = f"{label}: line {number}"
        if len(fields) < 9:
            raise ScenarioError(f"{where}: {len(fields)} fields; expected {shape}")
        try:
            cost = float(fields[1])
        except ValueError:
            raise ScenarioError(f"{where}: optcost {fields[1][:60]!r}: expected a "
                                "number") from None
        if not math.isfinite(cost) or not 0 <= cost <= MAX_COORDINATE:
            raise ScenarioError(f"{where}: optcost {fields[1][:60]!r}: expected a finite "
                                "number >= 0")
        numbers = []
        for k, f in enumerate(fields[2:], start=3):
            if not plain_integer(f):
                raise ScenarioError(f"{where}: field {k} {f[:60]!r}: expected a non-negative "
                                    "integer")
            numbers.append(int(f))
        n = numbers[0]
        if n < 1 or len(numbers) != 5 + 2 * n:
            raise ScenarioError(f"{where}: n = {n} fake goals and {len(numbers) - 5} "
                                f"coordinates after the real goal; expected {shape}")
        cells = [(numbers[i], numbers[i + 1]) for i in range(1, len(numbers), 2)]
        if not fields[0]:
            raise ScenarioError(f"{where}: field 1: empty; expected the map's name")
        problems.append(Problem(index=len(problems) + 1, map=fields[0], optimal_cost=cost,
                                start=cells[0], real=cells[1], fakes=tuple(cells[2:]),
                                line=number))
    if not problems:
        raise ScenarioError(f"{label}: no problem lines after the header; expected {shape}")
    return problems


def check_problem(grid: GridMap, problem: Problem, label: str) -> None:
    """Every cell of the problem on the map and passable, the cells distinct, and every goal
    reachable from the start.

    Raises:
        ScenarioError: naming the file, the line and the cell.
    """
    where = f"{label}: line {problem.line}"
    named = [("start", problem.start), ("real goal", problem.real)]
    named += [(f"fake goal {i + 1}", cell) for i, cell in enumerate(problem.fakes)]
    for what, (col, row) in named:
        if not (0 <= col < grid.width and 0 <= row < grid.height):
            raise ScenarioError(f"{where}: {what} ({col}, {row}) lies off the map {grid.name} "
                                f"({grid.width} x {grid.height}); expected 0 <= col < "
                                f"{grid.width}, 0 <= row < {grid.height}")
        if grid.blocked[row, col]:
            raise ScenarioError(f"{where}: {what} ({col}, {row}) is a blocked cell of "
                                f"{grid.name}; expected a passable cell")
    cells = [cell for _, cell in named]
    for i, (what, cell) in enumerate(named):
        if cell in cells[:i]:
            raise ScenarioError(f"{where}: {what} {cell} repeats a cell given before; expected "
                                "distinct cells")
    from dubious_sim.world import grid_paths  # the compiled search; imported when needed

    reach = grid_paths.distances(~grid.blocked, problem.start)
    for what, (col, row) in named[1:]:
        if not np.isfinite(reach[row, col]):
            raise ScenarioError(f"{where}: {what} ({col}, {row}) cannot be reached from the "
                                f"start {problem.start} on {grid.name}; expected cells joined "
                                "by passable steps")


def rectangles(blocked: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the blocked cells with few rectangles, greedily: from each uncovered blocked cell
    in row-major order, as far right as the run goes, then down while the whole span is blocked
    and uncovered.

    Args:
        blocked: bool, shape (H, W).

    Returns:
        (col0, row0, col1, row1) per rectangle, inclusive, disjoint, covering every blocked cell.
    """
    todo = np.array(blocked, dtype=bool)
    height, width = todo.shape
    found = []
    for r in range(height):
        while todo[r].any():
            c0 = int(np.argmax(todo[r]))
            c1 = c0
            while c1 + 1 < width and todo[r, c1 + 1]:
                c1 += 1
            r1 = r
            while r1 + 1 < height and todo[r1 + 1, c0:c1 + 1].all():
                r1 += 1
            todo[r:r1 + 1, c0:c1 + 1] = False
            found.append((c0, r, c1, r1))
    return found


def scenario_document(grid: GridMap, problem: Problem, *, source: str) -> dict[str, Any]:
    """The scenario document (TOML-shaped) of one problem, docs/formats.md section 11.

    Args:
        grid: the problem's map (checked with `check_problem`).
        problem: the problem.
        source: the problem file as the user named it, for the description.
    """
    height = grid.height
    goals = [{"name": "real", "position": list(grid.centre(problem.real))}]
    goals += [{"name": f"fake{i + 1}", "position": list(grid.centre(cell))}
              for i, cell in enumerate(problem.fakes)]
    nearest = nearest_fake(grid, problem)
    bounds = [0.0, 0.0, float(grid.width), float(height)]
    doc: dict[str, Any] = {
        "name": f"{grid.name}-{problem.index}",
        "description": (f"Deceptive path-planning problem {problem.index} of {source} on the "
                        f"map {grid.name}: start {problem.start}, real goal {problem.real}, "
                        f"fakes {', '.join(map(str, problem.fakes))} (col, row; row 0 at the top)"),
        "environment": {"bounds": bounds, "start": list(grid.centre(problem.start))},
        "goals": goals,
        "task": {"true_goal": "real", "decoy_goal": f"fake{nearest + 1}", "strategy": "decoy"},
        "observers": [{"name": "observer", "motive": -1.0, "box": bounds,
                       "model": "cost_difference"}],
    }
    obstacles = []
    for k, (c0, r0, c1, r1) in enumerate(rectangles(grid.blocked)):
        obstacles.append({"name": f"block{k + 1}",
                          "box": [float(c0), float(height - r1 - 1), float(c1 + 1),
                                  float(height - r0)]})
    if obstacles:
        doc["obstacles"] = obstacles
    return doc


def nearest_fake(grid: GridMap, problem: Problem) -> int:
    """Index in `problem.fakes` of g_m, the fake goal nearest the real one by grid path cost
    (the first on a tie)."""
    from dubious_sim.world import grid_paths  # the compiled search; imported when needed

    to_real = grid_paths.distances(~grid.blocked, problem.real)
    costs = [to_real[row, col] for col, row in problem.fakes]
    return int(np.argmin(costs))
