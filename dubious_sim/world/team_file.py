"""Reading a scenario file's [[teams]] (docs/formats.md section 1, docs/method.md section 18):
each team checked field by field against the observers already read."""

from __future__ import annotations

from typing import Any

from dubious_sim.errors import ScenarioError
from dubious_sim.world.scenario import MAX_TEAMS, POOLING_RULES, Observer, Team


def teams(parser: Any, top: dict[str, Any], observers: tuple[Observer, ...],
          decoy_goal: str | None) -> tuple[Team, ...]:
    """The scenario's teams, or () without [[teams]].

    Args:
        parser: the `scenario_file.ScenarioParser` reading the file (its field readers and
            label).
        top: the parsed document.
        observers: the observers read from it.
        decoy_goal: task.decoy_goal (a negative team needs one), or None.

    Raises:
        ScenarioError: one line naming the field and the expectation.
    """
    if "teams" not in top:
        return ()
    raw = parser.items(top, "teams", "teams")
    if len(raw) > MAX_TEAMS:
        raise ScenarioError(f"{parser.label}: teams: {len(raw)} given; at most {MAX_TEAMS} "
                            "(hard cap)")
    names = [o.name for o in observers]
    found: list[Team] = []
    owner: dict[str, int] = {}
    for i, item in enumerate(raw):
        where = f"teams[{i}]"
        t = parser.table(item, where, ("name", "members", "motive", "rule", "trust"))
        name = parser.name(t, f"{where}.name")
        if name in names:
            raise parser.fail(f"{where}.name", name,
                              f"duplicate of observers[{names.index(name)}].name")
        for j, other in enumerate(found):
            if other.name == name:
                raise parser.fail(f"{where}.name", name, f"duplicate of teams[{j}].name")
        members = t.get("members")
        if not isinstance(members, list) or len(members) < 2 or \
                not all(isinstance(m, str) for m in members):
            raise parser.fail(f"{where}.members", members,
                              "expected a list of two or more observer names")
        for k, member in enumerate(members):
            if member not in names:
                raise parser.fail(f"{where}.members[{k}]", member,
                                  f"expected an observer's name (one of {', '.join(names)})")
            if members.index(member) != k:
                raise parser.fail(f"{where}.members[{k}]", member, "listed twice")
            if member in owner:
                raise parser.fail(f"{where}.members[{k}]", member,
                                  f"already a member of teams[{owner[member]}]")
            owner[member] = i
        if "motive" not in t:
            raise parser.missing(f"{where}.motive", "a number in [-1, 1]")
        motive = parser.number(t["motive"], f"{where}.motive")
        if not -1.0 <= motive <= 1.0:
            raise parser.fail(f"{where}.motive", t["motive"], "must lie in [-1, 1]")
        if motive < 0 and decoy_goal is None:
            raise parser.missing("task.decoy_goal", f"a goal name, since {where} ({name}) has "
                                 "a negative motive")
        rule = parser.string(t, "rule", f"{where}.rule", default="log_linear",
                             choices=POOLING_RULES)
        trust: tuple[float, ...] = ()
        if "trust" in t:
            value = t["trust"]
            if not isinstance(value, list) or len(value) != len(members):
                raise parser.fail(f"{where}.trust", value,
                                  f"expected a list of {len(members)} numbers (one per member)")
            trust = tuple(parser.number(v, f"{where}.trust[{k}]") for k, v in enumerate(value))
            if any(w < 0 for w in trust) or sum(trust) <= 0:
                raise parser.fail(f"{where}.trust", value,
                                  "expected weights >= 0 with a positive sum")
        found.append(Team(name=name, members=tuple(members), motive=motive, rule=rule,
                          trust=trust))
    return tuple(found)
