"""Reading a scenario's observers: regions, sensors, their paths, reactions and models."""

from __future__ import annotations

from typing import Any

import shapely

from dubious_sim.errors import ScenarioError
from dubious_sim.world.field_reader import FieldReader, _key
from dubious_sim.world.scenario import (
    MAX_KEYFRAMES,
    MAX_OBSERVERS,
    MAX_REACT_TURN_RATE,
    MAX_REGION_VERTICES,
    Keyframe,
    Observer,
    Obstacle,
    Polygon,
    Reaction,
    Sensor,
)


class ObserverReader(FieldReader):
    """The observer checks of `scenario_file.ScenarioParser`: one method per field."""

    def observers(self, top: dict[str, Any], bounds: tuple[float, ...],
                  obstacles: tuple[Obstacle, ...]) -> tuple[Observer, ...]:
        raw = self.items(top, "observers", "observers")
        if not raw:
            raise ScenarioError(f"{self.label}: observers: none given; expected at least 1")
        if len(raw) > MAX_OBSERVERS:
            raise ScenarioError(f"{self.label}: observers: {len(raw)} given; at most "
                                f"{MAX_OBSERVERS} (hard cap)")
        observers: list[Observer] = []
        for i, item in enumerate(raw):
            where = f"observers[{i}]"
            o = self.table(item, where, ("name", "motive", "box", "region", "sensor", "model",
                                         "model_params", "edge_m"))
            name = self.name(o, f"{where}.name")
            for j, other in enumerate(observers):
                if other.name == name:
                    raise self.fail(f"{where}.name", name, f"duplicate of observers[{j}].name")
            if "motive" not in o:
                raise self.missing(f"{where}.motive", "a number in [-1, 1]")
            motive = self.number(o["motive"], f"{where}.motive")
            if not -1.0 <= motive <= 1.0:
                raise self.fail(f"{where}.motive", o["motive"], "must lie in [-1, 1]")
            if sum(k in o for k in ("box", "region", "sensor")) != 1:
                raise ScenarioError(f"{self.label}: {where}: expected exactly one of box = "
                                    "[xmin, ymin, xmax, ymax], region = [[x, y], ...] or "
                                    "sensor = {position, heading_deg, fov_deg, range}")
            model = self.string(o, "model", f"{where}.model", default="dragan")
            params = self.model_params(o, where)
            edge = self.edge(o, where)
            if "sensor" in o:
                sensor = self.sensor(o["sensor"], f"{where}.sensor", bounds, obstacles)
                observers.append(Observer(name=name, motive=motive, sensor=sensor, model=model,
                                          model_params=params, edge_m=edge))
            else:
                region = self.region(o, where, bounds)
                observers.append(Observer(name=name, motive=motive, region=region, model=model,
                                          model_params=params, edge_m=edge))
        return tuple(observers)

    def edge(self, o: dict[str, Any], where: str) -> float:
        """An observer's edge_m >= 0 [m]: the depth at which it sees for certain (docs/method.md
        section 20); 0, the default, is the certain view."""
        if "edge_m" not in o:
            return 0.0
        value = self.number(o["edge_m"], f"{where}.edge_m")
        if value < 0.0:
            raise self.fail(f"{where}.edge_m", o["edge_m"], "must be >= 0 [m] (0: a certain "
                            "view)")
        return value

    def model_params(self, o: dict[str, Any], where: str) -> tuple[tuple[str, float], ...]:
        """An observer's model_params: a table of numbers, as sorted (name, value) pairs (the
        model registry checks the names and values, docs/formats.md section 1)."""
        if "model_params" not in o:
            return ()
        raw = o["model_params"]
        if not isinstance(raw, dict):
            raise self.fail(f"{where}.model_params", raw, "expected a table of numbers, e.g. "
                            "{beta = 2}")
        return tuple(sorted((str(k), self.number(v, f"{where}.model_params.{_key(k)}"))
                            for k, v in raw.items()))

    def box(self, o: dict[str, Any], where: str) -> Polygon:
        xmin, ymin, xmax, ymax = self.vector(o, "box", f"{where}.box", 4)
        if xmin >= xmax or ymin >= ymax:
            raise self.fail(f"{where}.box", o["box"],
                            "expected xmin < xmax and ymin < ymax (a box with area)")
        return ((xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax))

    def region(self, o: dict[str, Any], where: str, bounds: tuple[float, ...]) -> Polygon:
        """A region observer's polygon, clipped to E (docs/formats.md section 1).

        A region that covers no area of E is an error. One that reaches outside E is cut to
        E where the cut leaves one polygon; a non-convex region that E cuts into several parts
        is kept as given, which sees exactly the same points of E.
        """
        key = "box" if "box" in o else "region"
        vertices = self.box(o, where) if key == "box" else self.polygon(o["region"],
                                                                        f"{where}.region")
        environment = shapely.box(*bounds)
        polygon = shapely.Polygon(vertices)
        if polygon.covered_by(environment):
            return vertices
        seen = polygon.intersection(environment)
        if seen.area <= 1e-12 * environment.area:
            raise self.fail(f"{where}.{key}", o[key], "covers no part of environment.bounds "
                            f"{list(bounds)}; an observer must see some of the map")
        if isinstance(seen, shapely.Polygon):
            ring = shapely.remove_repeated_points(seen.exterior)
            return tuple((float(x), float(y)) for x, y in ring.coords[:-1])
        return vertices

    def polygon(self, raw: Any, field_name: str) -> Polygon:
        """A simple polygon with area from a list of [x, y] (a closing vertex is dropped)."""
        if not isinstance(raw, list) or not raw:
            raise self.fail(field_name, raw, "expected a list of [x, y] vertices (at least 3)")
        if len(raw) > MAX_REGION_VERTICES:
            raise ScenarioError(f"{self.label}: {field_name}: {len(raw)} vertices given; at most "
                                f"{MAX_REGION_VERTICES} (hard cap)")
        pts: list[tuple[float, float]] = []
        for k, v in enumerate(raw):
            if not isinstance(v, list) or len(v) != 2:
                raise self.fail(f"{field_name}[{k}]", v, "expected [x, y]")
            pts.append((self.number(v[0], f"{field_name}[{k}][0]"),
                        self.number(v[1], f"{field_name}[{k}][1]")))
        if len(pts) > 1 and pts[0] == pts[-1]:
            pts.pop()  # an explicitly closed ring is fine
        if len(pts) < 3:
            raise self.fail(field_name, raw, "expected at least 3 distinct vertices")
        if len(set(pts)) != len(pts):
            raise self.fail(field_name, raw, "repeated vertex; expected a simple polygon")
        xmin, ymin, xmax, ymax = shapely.MultiPoint(pts).bounds
        tiny = 1e-12 * max(xmax - xmin, ymax - ymin, 1.0) ** 2
        # Collinear vertices first: their ring doubles back on itself, which is not the
        # self-intersection a user should be told about.
        if shapely.MultiPoint(pts).convex_hull.area <= tiny:
            raise self.fail(field_name, raw, "degenerate (no area); expected a simple polygon")
        if not shapely.LinearRing(pts).is_simple:
            raise self.fail(field_name, raw, "self-intersecting; expected a simple polygon")
        if shapely.Polygon(pts).area <= tiny:
            raise self.fail(field_name, raw, "degenerate (no area); expected a simple polygon")
        return tuple(pts)

    def sensor(self, raw: Any, where: str, bounds: tuple[float, ...],
               obstacles: tuple[Obstacle, ...]) -> Sensor:
        s = self.table(raw, where, ("position", "heading_deg", "fov_deg", "range", "path",
                                    "react"))
        if "fov_deg" not in s:
            raise self.missing(f"{where}.fov_deg", "a number in (0, 360]")
        fov = self.number(s["fov_deg"], f"{where}.fov_deg")
        if not 0.0 < fov <= 360.0:
            raise self.fail(f"{where}.fov_deg", s["fov_deg"], "must lie in (0, 360]")
        if "range" not in s:
            raise self.missing(f"{where}.range", "a number > 0 [m]")
        reach = self.number(s["range"], f"{where}.range")
        if reach <= 0:
            raise self.fail(f"{where}.range", s["range"], "must be > 0")
        if "path" in s:
            for key in ("position", "heading_deg"):
                if key in s:
                    raise ScenarioError(f"{self.label}: {where}.{key}: not allowed with "
                                        f"{where}.path (its first keyframe is the start pose)")
            path = self.keyframes(s["path"], f"{where}.path")
        else:
            position = self.point(s, "position", f"{where}.position")
            if "heading_deg" not in s:
                raise self.missing(f"{where}.heading_deg", "a number [deg]")
            heading = self.number(s["heading_deg"], f"{where}.heading_deg")
            path = (Keyframe(0.0, position, heading),)
        if "path" in s:
            self.path_in_the_open(path, s["path"], f"{where}.path", bounds, obstacles)
        else:
            self.inside(bounds, path[0].position, f"{where}.position")
            inside = self.obstacle_containing(path[0].position, obstacles)
            if inside is not None:
                raise self.fail(f"{where}.position", list(path[0].position),
                                f"inside {inside}; a sensor must stand in the open")
        react = None
        if "react" in s:
            if len(path) < 2:
                raise ScenarioError(f"{self.label}: {where}.react: needs {where}.path (two "
                                    "keyframes or more): a reactive sensor goes back to its "
                                    "path when it loses the robot")
            react = self.reaction(s["react"], f"{where}.react")
        sensor = Sensor(position=path[0].position, heading_deg=path[0].heading_deg,
                        fov_deg=fov, range=reach, path=path if "path" in s else (), react=react)
        return sensor

    def reaction(self, raw: Any, where: str) -> Reaction:
        r = self.table(raw, where, ("turn_rate_deg_s", "after_s"))
        for key in ("turn_rate_deg_s", "after_s"):
            if key not in r:
                raise self.missing(f"{where}.{key}", "a number")
        rate = self.number(r["turn_rate_deg_s"], f"{where}.turn_rate_deg_s")
        if not 0.0 < rate <= MAX_REACT_TURN_RATE:
            raise self.fail(f"{where}.turn_rate_deg_s", r["turn_rate_deg_s"],
                            f"must lie in (0, {MAX_REACT_TURN_RATE:g}] [deg/s]")
        after = self.number(r["after_s"], f"{where}.after_s")
        if after < 0:
            raise self.fail(f"{where}.after_s", r["after_s"], "must be >= 0 [s]")
        return Reaction(turn_rate_deg_s=rate, after_s=after)

    def path_in_the_open(self, path: tuple[Keyframe, ...], raw: list[Any], where: str,
                         bounds: tuple[float, ...], obstacles: tuple[Obstacle, ...]) -> None:
        """Every pose a moving sensor takes lies in E and outside every obstacle: the keyframes,
        and the straight way between consecutive ones, along which the position is
        interpolated (docs/method.md section 10). A message names the keyframe as written."""
        xmin, ymin, xmax, ymax = bounds
        for k, key in enumerate(path):
            at, (x, y) = f"{where}[{k}]", key.position
            if not (xmin <= x <= xmax and ymin <= y <= ymax):
                raise self.fail(at, raw[k], f"must lie inside environment.bounds {list(bounds)}")
            inside = self.obstacle_containing(key.position, obstacles)
            if inside is not None:
                raise self.fail(at, raw[k], f"inside {inside}; a sensor must stand in the open")
            if k == 0 or key.position == path[k - 1].position:
                continue
            way = shapely.LineString([path[k - 1].position, key.position])
            for m, obstacle in enumerate(obstacles):
                # Through the interior: a sensor may move along an obstacle's edge.
                if shapely.relate_pattern(way, shapely.Polygon(obstacle.polygon), "T********"):
                    raise self.fail(at, raw[k], f"the way from {where}[{k - 1}] crosses "
                                    f"obstacles[{m}] ({obstacle.name}); a sensor must stand in "
                                    "the open")

    @staticmethod
    def obstacle_containing(p: tuple[float, float], obstacles: tuple[Obstacle, ...]) -> str | None:
        """'obstacles[m] (name)' for the first obstacle whose interior holds p, or None (a
        sensor on an obstacle's edge, a camera on a wall, stands in the open)."""
        for m, obstacle in enumerate(obstacles):
            if shapely.Polygon(obstacle.polygon).contains(shapely.Point(p)):
                return f"obstacles[{m}] ({obstacle.name})"
        return None

    def keyframes(self, raw: Any, where: str) -> tuple[Keyframe, ...]:
        expected = "expected a list of [t, x, y, heading_deg] keyframes"
        if not isinstance(raw, list) or not raw:
            raise self.fail(where, raw, expected)
        if len(raw) > MAX_KEYFRAMES:
            raise ScenarioError(f"{self.label}: {where}: {len(raw)} keyframes given; at most "
                                f"{MAX_KEYFRAMES} (hard cap)")
        frames: list[Keyframe] = []
        for k, item in enumerate(raw):
            if not isinstance(item, list) or len(item) != 4:
                raise self.fail(f"{where}[{k}]", item, "expected [t, x, y, heading_deg]")
            t, x, y, heading = (self.number(v, f"{where}[{k}][{m}]") for m, v in enumerate(item))
            if k == 0 and t != 0.0:
                raise self.fail(f"{where}[0][0]", item[0], "the first keyframe must be at t = 0")
            if k > 0 and t <= frames[-1].t:
                raise self.fail(f"{where}[{k}][0]", item[0], f"must be later than the "
                                f"previous keyframe's t = {frames[-1].t:g} (strictly increasing)")
            frames.append(Keyframe(t, (x, y), heading))
        return tuple(frames)
