"""Fuzzing `dubious-sim validate` with mutated scenario files (docs/formats.md section 5): every
file either loads
(exit 0, and then it satisfies every rule of docs/method.md section 1) or fails with exit 2 and one
line on stderr
naming the file; never a traceback, never exit 1."""

from __future__ import annotations

import io
import json
import math
import re
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from dubious_sim import cli
from dubious_sim.world import scenario, scenario_file
from dubious_sim.world.scenario import NORMALIZATIONS, STRATEGIES, WEIGHTINGS

SOURCES = ["base", *scenario_file.shipped_ids()]
FUZZ = settings(derandomize=True, deadline=None, database=None, max_examples=60)

KEYS = ["name", "description", "environment", "bounds", "start", "goals", "position", "prior",
        "task", "true_goal", "decoy_goal", "strategy", "observers", "motive", "box", "region",
        "planner", "waypoints", "iterations", "rollouts", "temperature", "noise_divisor",
        "weighting", "normalize", "seed", "tolerance", "robot", "max_velocity",
        "max_acceleration", "max_jerk", "extra", "Name", "x"]
HEADERS = ["[extra]", "[[goals]]", "[[observers]]", "[planner]", "[robot]", "[task]",
           "[environment.sub]", "[[task]]", "[goals]", "[observers.x]", "[[planner]]"]
ASSIGNMENT = re.compile(r"^(\s*[A-Za-z0-9_\"'.-]+\s*=\s*)(.*)$")


def source_text(source: str, base_toml: str) -> str:
    return base_toml if source == "base" else scenario_file.shipped_text(source)


def toml_float(x: float) -> str:
    text = repr(x)
    return text if any(c in text for c in ".eEn") else text + ".0"  # inf/nan carry an "n"


scalars = st.one_of(
    st.integers(-(10**30), 10**30).map(str),
    st.integers(10**308, 10**320).map(str),  # beyond float range: math.isfinite would raise
    st.integers(-3, 1100).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(toml_float),
    st.floats(-2.0, 2.0).map(toml_float),
    st.booleans().map(lambda b: "true" if b else "false"),
    # JSON escapes are TOML basic-string escapes; surrogates are not TOML, so leave them out
    st.text(st.characters(exclude_categories=["Cs"]), max_size=12).map(json.dumps),
    st.sampled_from(['"G1"', '"G3"', '"decoy"', '"ambiguous"', '"auto"', '"softmax"', '""',
                     "'lit'", "1979-05-27", "07:32:00", "1979-05-27T07:32:00Z"]),
)
toml_values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5).map(lambda xs: "[" + ", ".join(xs) + "]"),
        st.dictionaries(st.sampled_from(KEYS), inner, max_size=3).map(
            lambda d: "{" + ", ".join(f"{k} = {v}" for k, v in d.items()) + "}"),
    ),
    max_leaves=10,
)


def validate(path: Path) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        status = cli.main(["validate", str(path)])
    return status, out.getvalue(), err.getvalue()


def check_loaded(s: scenario.Scenario) -> None:
    """What a file that validates must satisfy (docs/method.md sections 1, 6, 11): no bad value
    passes."""
    finite = [*s.bounds, *s.start, *(c for g in s.goals for c in g.position),
              *(c for o in s.observers if o.region is not None for p in o.region for c in p),
              *(c for o in s.observers if o.sensor is not None
                for c in (*o.sensor.position, o.sensor.heading_deg, o.sensor.fov_deg,
                          o.sensor.range)),
              *(c for ob in s.obstacles for p in ob.polygon for c in p),
              *s.robot.max_velocity, *s.robot.max_acceleration, *s.robot.max_jerk,
              s.robot.radius]
    assert all(math.isfinite(v) for v in finite)
    assert scenario.SCENARIO_ID.fullmatch(s.name)
    xmin, ymin, xmax, ymax = s.bounds
    assert xmin < xmax and ymin < ymax

    def inside(p: tuple[float, float]) -> bool:
        return xmin <= p[0] <= xmax and ymin <= p[1] <= ymax

    assert inside(s.start)
    assert len(s.goals) >= 2
    assert len(set(s.goal_names)) == len(s.goals)
    assert len({g.position for g in s.goals}) == len(s.goals)
    assert all(inside(g.position) and g.prior > 0 for g in s.goals)
    assert s.true_goal in s.goal_names and s.start != s.goals[s.true_index].position
    if s.decoy_goal is not None:
        assert s.decoy_goal in s.goal_names and s.decoy_goal != s.true_goal
    assert s.decoy_goal is not None or all(o.positive for o in s.observers)
    assert s.strategy in STRATEGIES
    assert len({o.name for o in s.observers}) == len(s.observers) >= 1
    for o in s.observers:
        assert -1.0 <= o.motive <= 1.0
        if o.sensor is not None:  # a field-of-view observer (docs/formats.md section 1)
            assert 0.0 < o.sensor.fov_deg <= 360.0 and o.sensor.range > 0.0
            continue
        polygon = shapely.Polygon(o.region)
        assert polygon.is_valid and polygon.area > 0, o.region
    for ob in s.obstacles:
        polygon = shapely.Polygon(ob.polygon)
        assert polygon.is_valid and polygon.area > 0, ob.polygon
    assert s.robot.radius > 0
    p = s.planner
    assert p.waypoints >= 3 and p.iterations >= 1 and p.rollouts >= 1 and p.seed >= 0
    assert p.temperature > 0 and p.noise_divisor > 0 and p.tolerance >= 0
    assert p.weighting in WEIGHTINGS and p.normalize in NORMALIZATIONS
    assert min(*s.robot.max_velocity, *s.robot.max_acceleration, *s.robot.max_jerk) > 0


def check(path: Path) -> None:
    """Exit 0 and a valid scenario, or exit 2 and one line naming the file."""
    status, out, err = validate(path)
    assert "Traceback" not in err
    if status == 0:
        assert err == "" and out.startswith(f"{path}: ok (")
        check_loaded(scenario_file.load(path))
        return
    assert status == 2, err
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1 and len(err.splitlines()) == 1, err
    assert err.startswith(f"{path}: "), err


@pytest.fixture(scope="module")
def fuzz_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz") / "s.toml"


def write_and_check(path: Path, text: str) -> None:
    path.write_text(text, encoding="utf-8")
    check(path)


@pytest.mark.parametrize("source", SOURCES)
def test_the_unmutated_sources_load(fuzz_file: Path, base_toml: str, source: str) -> None:
    """The control: the mutations below start from files that validate."""
    fuzz_file.write_text(source_text(source, base_toml), encoding="utf-8")
    assert validate(fuzz_file)[0] == 0


@FUZZ
@given(source=st.sampled_from(SOURCES), data=st.data())
def test_dropping_lines(fuzz_file: Path, base_toml: str, source: str, data: st.DataObject) -> None:
    lines = source_text(source, base_toml).splitlines(keepends=True)
    drop = data.draw(st.sets(st.integers(0, len(lines) - 1), min_size=1, max_size=3))
    write_and_check(fuzz_file, "".join(line for i, line in enumerate(lines) if i not in drop))


@FUZZ
@given(source=st.sampled_from(SOURCES), data=st.data())
def test_retyping_a_value(fuzz_file: Path, base_toml: str, source: str,
                          data: st.DataObject) -> None:
    lines = source_text(source, base_toml).splitlines(keepends=True)
    assignments = [i for i, line in enumerate(lines) if ASSIGNMENT.match(line)]
    for i in data.draw(st.lists(st.sampled_from(assignments), min_size=1, max_size=2)):
        prefix = ASSIGNMENT.match(lines[i]).group(1)  # type: ignore[union-attr]
        lines[i] = prefix + data.draw(toml_values) + "\n"
    write_and_check(fuzz_file, "".join(lines))


NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?![\w.])")
STRING = re.compile(r'"[^"\n]*"')


@FUZZ
@given(source=st.sampled_from(SOURCES), data=st.data())
def test_retyping_one_literal(fuzz_file: Path, base_toml: str, source: str,
                              data: st.DataObject) -> None:
    """One number or string (a coordinate, a name, a choice) replaced by another literal: the
    rest of the file stays valid, so the check that sees it is reached."""
    text = source_text(source, base_toml)
    pattern = data.draw(st.sampled_from([NUMBER, STRING]))
    literal = data.draw(st.sampled_from(list(pattern.finditer(text))))
    write_and_check(fuzz_file, text[:literal.start()] + data.draw(scalars) + text[literal.end():])


@FUZZ
@given(source=st.sampled_from(SOURCES), data=st.data())
def test_corrupting_characters(fuzz_file: Path, base_toml: str, source: str,
                               data: st.DataObject) -> None:
    text = source_text(source, base_toml)
    alphabet = st.sampled_from(list("[]{}=\"'.,#\n -+0123456789eE_abcdfilnrstux\t\\"))
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(text)))
        op = data.draw(st.sampled_from(["insert", "delete", "replace"]))
        char = data.draw(alphabet)
        if op == "insert":
            text = text[:at] + char + text[at:]
        elif op == "delete":
            text = text[:at] + text[at + 1:]
        else:
            text = text[:at] + char + text[at + 1:]
    write_and_check(fuzz_file, text)


@FUZZ
@given(source=st.sampled_from(SOURCES), data=st.data())
def test_extending_with_keys_and_tables(fuzz_file: Path, base_toml: str, source: str,
                                        data: st.DataObject) -> None:
    lines = source_text(source, base_toml).splitlines(keepends=True)
    for _ in range(data.draw(st.integers(1, 3))):
        at = data.draw(st.integers(0, len(lines)))
        if data.draw(st.booleans()):
            key = data.draw(st.sampled_from(KEYS) | st.from_regex(r"[a-z_]{1,8}", fullmatch=True)
                            | st.text(max_size=6).map(json.dumps))  # quoted keys: "a\nb"
            lines.insert(at, f"{key} = {data.draw(toml_values)}\n")
        else:
            lines.insert(at, data.draw(st.sampled_from(HEADERS)) + "\n")
    write_and_check(fuzz_file, "".join(lines))


@FUZZ
@given(source=st.sampled_from(SOURCES), cut=st.floats(0.0, 1.0), noise=st.binary(max_size=64))
def test_random_bytes(fuzz_file: Path, base_toml: str, source: str, cut: float,
                      noise: bytes) -> None:
    text = source_text(source, base_toml).encode("utf-8")
    at = int(cut * len(text))
    fuzz_file.write_bytes(text[:at] + noise + text[at:])
    check(fuzz_file)


@settings(derandomize=True, deadline=None, database=None, max_examples=40)
@given(noise=st.binary(max_size=300))
def test_pure_random_bytes(fuzz_file: Path, noise: bytes) -> None:
    fuzz_file.write_bytes(noise)
    check(fuzz_file)


# --- job records on --resume (docs/formats.md section 8) ---------------------------------------

JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10, 10) | st.floats(allow_nan=True)
    | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner,
                                                                max_size=3),
    max_leaves=6)


@pytest.fixture(scope="module")
def job_and_record():
    """A real job (a shipped scenario at 5 iterations) and its record as read back."""
    from dubious_sim.experiments import sweep, sweep_file, sweep_folder

    overrides = (("seed", 0), ("iterations", 5), ("rollouts", 10))
    text = scenario_file.shipped_text("fig3a")
    job = sweep_file.Job(id=sweep_file.job_id(text, overrides, False), index=0,
                         scenario="fig3a", source="fig3a", text=text, overrides=overrides,
                         simulate=False)
    record = json.loads(json.dumps(sweep.run_job(job)))
    assert sweep_folder.whole(record, job)
    return job, record


def _paths(value, prefix=()):
    """Every (path of keys and indices) inside a JSON value."""
    yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value[:3]):
            yield from _paths(v, (*prefix, i))


@FUZZ
@given(data=st.data())
def test_a_mutated_record_is_whole_or_runs_again_and_never_breaks_the_rows(job_and_record,
                                                                           data) -> None:
    """A record with a key dropped or a value replaced (any JSON, NaN too) is either judged
    not whole (the job runs again) or is one that results.csv and the summary read without an
    error and without a non-finite number."""
    import copy

    from dubious_sim.experiments import sweep_folder, sweep_summary

    job, record = job_and_record
    mutated = copy.deepcopy(record)
    paths = [p for p in _paths(mutated) if p]
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(paths))
        holder = mutated
        try:
            for key in path[:-1]:
                holder = holder[key]
            if data.draw(st.booleans()) and isinstance(holder, dict):
                holder.pop(path[-1], None)
            else:
                holder[path[-1]] = data.draw(JSON_VALUES)
        except (KeyError, IndexError, TypeError):
            continue
    if not sweep_folder.whole(mutated, job):
        return
    row = sweep_summary.row(mutated)
    line = sweep_summary.results_csv([mutated])
    assert "nan" not in line.lower().split(",") and "inf" not in line.lower().split(",")
    sweep_summary.summary_markdown([sweep_summary.brief(mutated)], title="t")
    assert row["job"] == job.id
