"""Reading the DUBIOUS authors' experiment files (`experiment_configs/exp_*.json`) as scenarios.

docs/formats.md section 10 gives the mapping and the quirks met in the published files. The JSON
is checked field by field (messages name the JSON's own fields, `env.observers[1][2]`), mapped
to the document a scenario TOML file would hold (`document`), and that document goes through
the TOML reader's checks, so a JSON file and its converted TOML give the same `Scenario`. The
reader's checks come in as its parser (`scenario_file.ScenarioParser`), which calls this module
for a `.json` file: the one way the two depend on each other.
"""

from __future__ import annotations

import json
from typing import Any

from dubious_sim.errors import ScenarioError
from dubious_sim.world.scenario import SCENARIO_ID, Scenario

Parser = Any
"""`scenario_file.ScenarioParser`: its field readers (`fail`, `table`, `vector`, ...) and its
`scenario` check, for the file being read."""

KEYS = ("id", "english", "seed", "env", "stomp", "planner", "legibility")
"""Top-level keys of an authors' file."""
ENV_KEYS = ("bounds", "goals", "observers", "obstacles")
STOMP_KEYS = ("n_waypoints", "k_noisy_paths", "r_inv_scaling", "lambda_reg", "max_iter")
PLANNER_KEYS = ("start_position", "goal_idx")
LEGIBILITY_KEYS = ("alpha_opp", "alpha_pathlength", "decoy_goal_idx")
STOMP_FIELDS = {"n_waypoints": "waypoints", "k_noisy_paths": "rollouts",
                "r_inv_scaling": "noise_divisor", "lambda_reg": "temperature",
                "max_iter": "iterations"}
"""Their STOMP settings and the `[planner]` fields they become."""
NO_OBSERVER = "nobody"
"""The observer a file without observers gets: motive 0 over all of E (it adds no cost)."""


def loads(text: str, parser: Parser, *, stem: str | None = None) -> Scenario:
    """Parse an authors' JSON file and check it as a scenario.

    Args:
        text: the file's text.
        parser: the scenario reader's parser for this file (its label names the file).
        stem: the file's name without `.json`; names the scenario when it differs from `id`.

    Raises:
        ScenarioError: one line naming the file, the field and what was expected.
    """
    return parser.scenario(document(parse(text, parser.label), parser, stem=stem))


def parse(text: str, label: str) -> Any:
    """The JSON value of `text`; malformed JSON is a `ScenarioError`."""
    try:
        data = json.loads(text, parse_constant=_no_constant, object_pairs_hook=_object)
    except ValueError as exc:
        raise ScenarioError(f"{label}: not valid JSON: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{label}: not valid JSON: nested too deeply") from None
    where = _surrogate(data)
    if where is not None:  # a scenario file is UTF-8: it cannot hold one (it was a traceback)
        raise ScenarioError(f"{label}: {where or 'the document'}: expected text; a lone "
                            "surrogate escape such as \\ud800 is not a character")
    where = _repeated(data)
    if where is not None:  # json keeps the last silently; the TOML reader refuses a repeat
        raise ScenarioError(f"{label}: {where}: given twice; expected each key once in an "
                            "object")
    return data


class _Repeats(dict):
    """A JSON object in which a key is given more than once (`repeated`, the first such)."""

    repeated: str


def _object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """json's object_pairs_hook: the object, a `_Repeats` if a key comes twice."""
    found = dict(pairs)
    if len(found) == len(pairs):
        return found
    seen: set[str] = set()
    marked = _Repeats(found)
    marked.repeated = next(k for k, _ in pairs if k in seen or seen.add(k))
    return marked


def _repeated(data: Any) -> str | None:
    """The key path (`env.goals`, `planner.goal_idx`) of a key given twice in an object, the
    outermost such object first, then in document order; None if there is none."""
    stack: list[tuple[str, Any]] = [("", data)]
    while stack:
        path, value = stack.pop()
        if isinstance(value, _Repeats):
            return _key_path(path, value.repeated)
        if isinstance(value, dict):
            stack.extend((_key_path(path, key), item)
                         for key, item in reversed(list(value.items())))
        elif isinstance(value, list):
            stack.extend((f"{path}[{k}]", item) for k, item in reversed(list(enumerate(value))))
    return None


def _key_path(path: str, key: str) -> str:
    """`path.key`, the key quoted (escapes shown) unless it is a plain name."""
    shown = key if key.isidentifier() and key.isascii() else repr(key)
    return f"{path}.{shown}" if path else shown


def _surrogate(data: Any) -> str | None:
    """Where the first string (or key) holding a lone surrogate (a JSON escape \\ud800 .. \\udfff
    without its pair) is, as a field path such as `env.goals[0]`; None if there is none."""
    stack: list[tuple[str, Any]] = [("", data)]
    while stack:
        path, value = stack.pop()
        if isinstance(value, str):
            if any("\ud800" <= c <= "\udfff" for c in value):
                return path
        elif isinstance(value, dict):
            for key, item in reversed(list(value.items())):
                inner = f"{path}.{key}" if path else str(key)
                if any("\ud800" <= c <= "\udfff" for c in key):
                    return path or "a key"
                stack.append((inner, item))
        elif isinstance(value, list):
            stack.extend((f"{path}[{k}]", item) for k, item in reversed(list(enumerate(value))))
    return None


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")


def document(data: Any, p: Parser, *, stem: str | None = None) -> dict[str, Any]:
    """The scenario document (TOML-shaped) of an authors' file, docs/formats.md section 10.

    Args:
        data: the parsed JSON.
        p: the scenario reader's parser for this file, for its field readers and messages.
        stem: the file's name without `.json`, or None.
    """
    top = _table(p, data, "", KEYS, required=KEYS[:1] + KEYS[3:])
    ident = p.string(top, "id", "id")
    name = ident if stem is None or stem == ident or not SCENARIO_ID.fullmatch(stem) else stem
    description = p.string(top, "english", "english", default="").strip()
    if name != ident:
        description = f"{description} (file {stem}.json, id {ident})".strip()
    env = _table(p, top["env"], "env", ENV_KEYS, required=ENV_KEYS[:3])
    stomp = _table(p, top["stomp"], "stomp", STOMP_KEYS, required=STOMP_KEYS)
    plan = _table(p, top["planner"], "planner", PLANNER_KEYS, required=PLANNER_KEYS)
    legibility = _table(p, top["legibility"], "legibility", LEGIBILITY_KEYS,
                        required=LEGIBILITY_KEYS)
    xmin, xmax, ymin, ymax = p.vector(env, "bounds", "env.bounds", 4)
    goals = _list(p, env, "goals", "env.goals")
    goal_docs = [{"name": f"G{i + 1}", "position": list(p.point({"g": g}, "g", f"env.goals[{i}]"))}
                 for i, g in enumerate(goals)]
    true_index = _index(p, plan, "goal_idx", "planner.goal_idx", len(goals))
    task: dict[str, Any] = {"true_goal": f"G{true_index + 1}"}
    decoy = legibility["decoy_goal_idx"]
    if decoy is not None:
        k = _index(p, legibility, "decoy_goal_idx", "legibility.decoy_goal_idx", len(goals))
        task["decoy_goal"] = f"G{k + 1}"
    alpha = p.number(legibility["alpha_opp"], "legibility.alpha_opp")
    if alpha not in (1.0, -1.0):
        raise p.fail("legibility.alpha_opp", legibility["alpha_opp"],
                     "expected 1 (mislead: decoy) or -1 (avoid: ambiguous)")
    task["strategy"] = "decoy" if alpha == 1.0 else "ambiguous"
    observers = [_observer(p, raw, i) for i, raw in enumerate(_list(p, env, "observers",
                                                                    "env.observers"))]
    if not observers:
        observers = [{"name": NO_OBSERVER, "motive": 0.0, "box": [xmin, ymin, xmax, ymax]}]
    planner: dict[str, Any] = {STOMP_FIELDS[k]: stomp[k] for k in STOMP_KEYS}
    planner["normalize"] = "motive"  # the authors' cost divides by the seeing observers' |M|
    if "seed" in top:
        planner["seed"] = top["seed"]
    weight = p.number(legibility["alpha_pathlength"], "legibility.alpha_pathlength")
    if weight < 0:
        raise p.fail("legibility.alpha_pathlength", legibility["alpha_pathlength"],
                     "must be >= 0")
    planner["path_length_weight"] = weight
    doc: dict[str, Any] = {"name": name}
    if description:
        doc["description"] = description
    doc["environment"] = {"bounds": [xmin, ymin, xmax, ymax],
                          "start": list(p.point(plan, "start_position",
                                                "planner.start_position"))}
    doc["goals"] = goal_docs
    doc["task"] = task
    doc["observers"] = observers
    obstacles = _list(p, env, "obstacles", "env.obstacles") if "obstacles" in env else []
    if obstacles:
        doc["obstacles"] = [{"name": f"obstacle{k + 1}",
                             "polygon": _vertices(p, raw, f"env.obstacles[{k}]")}
                            for k, raw in enumerate(obstacles)]
    doc["planner"] = planner
    return doc


def _table(p: Parser, data: Any, where: str, keys: tuple[str, ...], *,
           required: tuple[str, ...]) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise p.fail(where or "the file", data, "expected a JSON object")
    table = p.table(data, where, keys)
    for key in required:
        if key not in table:
            raise p.missing(f"{where}.{key}" if where else key, "a value (see docs/formats.md "
                            "section 10)")
    return table


def _list(p: Parser, data: dict[str, Any], key: str, where: str) -> list:
    value = data[key]
    if not isinstance(value, list):
        raise p.fail(where, value, "expected a JSON list")
    return value


def _index(p: Parser, data: dict[str, Any], key: str, where: str,
           n: int) -> int:
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < n:
        raise p.fail(where, value, f"expected a goal index in 0..{n - 1}")
    return value


def _vertices(p: Parser, raw: Any, where: str) -> list[list[float]]:
    if not isinstance(raw, list):
        raise p.fail(where, raw, "expected a list of [x, y] vertices")
    return [list(p.point({"v": v}, "v", f"{where}[{k}]")) for k, v in enumerate(raw)]


def _observer(p: Parser, raw: Any, i: int) -> dict[str, Any]:
    """[x, y, motive, vertex, vertex, ...] -> an observer with a region (x, y are not used:
    the authors' view test is the polygon alone)."""
    where = f"env.observers[{i}]"
    if not isinstance(raw, list) or len(raw) < 6:
        raise p.fail(where, raw, "expected [x, y, motive, [x, y], [x, y], [x, y], ...] "
                     "(at least 3 vertices)")
    p.number(raw[0], f"{where}[0]")
    p.number(raw[1], f"{where}[1]")
    motive = p.number(raw[2], f"{where}[2]")
    vertices = [list(p.point({"v": v}, "v", f"{where}[{k + 3}]")) for k, v in enumerate(raw[3:])]
    return {"name": f"O{i + 1}", "motive": motive, "region": vertices}
