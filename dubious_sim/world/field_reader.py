"""The generic field readers of a TOML document's checks: one clear line per bad value."""

from __future__ import annotations

import math
from typing import Any

import shapely

from dubious_sim.errors import ScenarioError
from dubious_sim.world.scenario import MAX_COORDINATE, MAX_NAME_LENGTH, Obstacle


class FieldReader:
    """Reads the fields of one parsed TOML document; a bad one names file, field, expectation."""

    def __init__(self, label: str) -> None:
        self.label = label

    def fail(self, where: str, value: Any, expected: str) -> ScenarioError:
        return ScenarioError(f"{self.label}: {where} = {_show(value)}: {expected}")

    def missing(self, where: str, expected: str) -> ScenarioError:
        return ScenarioError(f"{self.label}: {where}: missing; expected {expected}")

    def table(self, data: Any, where: str, keys: tuple[str, ...]) -> dict[str, Any]:
        if not isinstance(data, dict):
            raise self.fail(where, data, "expected a table")
        unknown = [k for k in data if k not in keys]
        if unknown:
            prefix = f"{where}." if where else ""
            raise ScenarioError(f"{self.label}: unknown key '{prefix}{_key(unknown[0])}' "
                                f"(valid keys: {', '.join(keys)})")
        return data

    def string(self, data: dict[str, Any], key: str, where: str, *, default: str | None = None,
               choices: tuple[str, ...] | None = None) -> str:
        if key not in data:
            if default is not None:
                return default
            raise self.missing(where, "a string")
        value = data[key]
        if not isinstance(value, str):
            raise self.fail(where, value, "expected a string")
        if choices is not None and value not in choices:
            raise self.fail(where, value, f"expected one of {', '.join(choices)}")
        return value

    def name(self, data: dict[str, Any], where: str) -> str:
        value = self.string(data, "name", where)
        if not value.strip():
            raise self.fail(where, value, "expected a non-empty name")
        if not printable_name(value):
            raise self.fail(where, value, "expected a name without control characters")
        if len(value) > MAX_NAME_LENGTH:
            raise self.fail(where, value, f"expected at most {MAX_NAME_LENGTH} characters")
        return value

    def number(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(where, value, "expected a number")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(where, value, "expected a finite number")
        if abs(value) > MAX_COORDINATE:
            raise self.fail(where, value, f"expected a magnitude of at most {MAX_COORDINATE:g}")
        return float(value)

    def positive(self, data: dict[str, Any], key: str, where: str, default: float) -> float:
        if key not in data:
            return default
        value = self.number(data[key], where)
        if value <= 0:
            raise self.fail(where, data[key], "must be > 0")
        return value

    def vector(self, data: dict[str, Any], key: str, where: str, length: int) -> tuple[float, ...]:
        if key not in data:
            raise self.missing(where, f"a list of {length} numbers")
        value = data[key]
        if not isinstance(value, list) or len(value) != length:
            raise self.fail(where, value, f"expected a list of {length} numbers")
        return tuple(self.number(v, f"{where}[{i}]") for i, v in enumerate(value))

    def point(self, data: dict[str, Any], key: str, where: str) -> tuple[float, float]:
        x, y = self.vector(data, key, where, 2)
        return (x, y)

    def items(self, data: dict[str, Any], key: str, where: str) -> list[Any]:
        if key not in data:
            raise self.missing(where, f"one or more [[{key}]] tables")
        value = data[key]
        if not isinstance(value, list):
            raise self.fail(where, value, f"expected one or more [[{key}]] tables")
        return value

    def inside(self, bounds: tuple[float, ...], p: tuple[float, float], where: str) -> None:
        xmin, ymin, xmax, ymax = bounds
        if not (xmin <= p[0] <= xmax and ymin <= p[1] <= ymax):
            raise self.fail(where, list(p), f"must lie inside environment.bounds {list(bounds)}")

    def in_free_space(self, obstacles: tuple[Obstacle, ...], radius: float,
                      p: tuple[float, float], where: str) -> None:
        """The robot's body at p (a disc of `radius`) overlaps no obstacle."""
        point = shapely.Point(p)
        for k, obstacle in enumerate(obstacles):
            gap = shapely.Polygon(obstacle.polygon).distance(point)
            if gap < radius:
                raise self.fail(where, list(p), f"inside obstacles[{k}] ({obstacle.name}) grown "
                                f"by robot.radius = {radius:g} m; expected a point in free "
                                f"space (it is {gap:.3g} m from the obstacle)")

    def optional_positive(self, data: dict[str, Any], key: str, where: str) -> float | None:
        if key not in data:
            return None
        value = self.number(data[key], where)
        if value <= 0:
            raise self.fail(where, data[key], "must be > 0")
        return value

    def heading(self, data: dict[str, Any], where: str) -> float | None:
        """An optional heading [deg]: a finite number, kept as given (any turn is fine)."""
        key = where.rsplit(".", 1)[-1]
        return None if key not in data else self.number(data[key], where)
ZERO_WIDTH_JOINER = "\u200d"
"""Joins emoji into one (a family, a flag): invisible by itself, so Python does not count it
printable, but part of what is drawn."""


def printable_name(text: str) -> bool:
    """Whether a name holds only printable characters, counting a zero-width joiner between
    two of them as printable (emoji sequences such as "\U0001f469\u200d\U0001f52c")."""
    if ZERO_WIDTH_JOINER * 2 in text or text.startswith(ZERO_WIDTH_JOINER) \
            or text.endswith(ZERO_WIDTH_JOINER):
        return False
    return text.replace(ZERO_WIDTH_JOINER, "").isprintable()


def _key(key: str) -> str:
    """A TOML key for a message: escaped when not printable (a quoted key may hold a newline)."""
    text = key if key.isprintable() else repr(key)[1:-1]
    return text if len(text) <= 60 else text[:57] + "..."


def _show(value: Any, depth: int = 0) -> str:
    """A short rendering of a user value for a message (TOML-like, one line).

    Bounded work whatever the value: lists deeper than a few levels show as [...], and a list
    stops rendering once the line is long (a region may hold 1000 vertices, and TOML arrays
    nest as deep as the parser's stack allows).
    """
    if isinstance(value, str):
        return repr(value) if len(value) <= 60 else repr(value[:57] + "...")
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return f"{value:.1f}"
    if isinstance(value, int) and abs(value) >= 10**24:  # TOML integers may have 4300 digits
        digits = len(str(abs(value)))
        return f"{str(value)[:12]}...({digits} digits)"
    if isinstance(value, list):
        if depth >= 4:
            return "[...]"
        parts: list[str] = []
        size = 0
        for v in value:
            parts.append(_show(v, depth + 1))
            size += len(parts[-1]) + 2
            if size > 80:
                break
        text = "[" + ", ".join(parts) + "]"
        return text if len(text) <= 80 else text[:77] + "..."
    if isinstance(value, dict):
        return "{...}"
    return str(value)
