"""Tests of the Rerun review recording: read the .rrd back with rerun.chunk.RrdReader."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from dubious_sim.errors import OutputError
from dubious_sim.review import recording
from dubious_sim.review.palette import goal_labels, observer_color
from dubious_sim.review.recording import Review, rrd_bytes
from dubious_sim.world.scenario import Observer, Scenario
from dubious_sim.world.scenario_file import load

RATE_HZ = 500.0


def write_recording(path: Path, review: Review) -> None:
    path.write_bytes(rrd_bytes(review))

SNAPSHOT_ITERATIONS = (80, 480, 700, 1000)


def synthetic_review(scenario: Scenario, duration: float = 12.0) -> Review:
    """A review with straight / bent paths, a wobbly tracking and fake beliefs that sum to 1."""
    start, goal = np.asarray(scenario.start), scenario.goal_position
    s = np.linspace(0.0, 1.0, 40)[:, None]
    straight = start + s * (goal - start)
    bend = np.sin(np.pi * s) * np.array([0.0, 2.5])
    paths = {"dubious": straight + bend, "straight": straight,
             "max-legible": straight - 0.5 * bend, "max-decoy": straight + 1.5 * bend}
    snapshots = {k: straight + bend * k / 1000 for k in SNAPSHOT_ITERATIONS}
    t = np.arange(round(duration * RATE_HZ)) / RATE_HZ
    u = (t / t[-1])[:, None]
    reference = start + u * (goal - start) + np.sin(np.pi * u) * np.array([0.0, 2.5])
    executed = reference + 0.01 * np.column_stack([np.sin(7 * t), np.cos(5 * t)])
    n = len(scenario.goals)
    beliefs = {}
    for k, obs in enumerate(scenario.observers):
        logits = 3.0 * u * (np.arange(n) - k)
        belief = np.exp(logits) / np.exp(logits).sum(axis=1, keepdims=True)
        belief[t < 1.0 + k] = 0.0  # not seen yet
        beliefs[obs.name] = belief
    costs = -1.0 - np.log1p(np.arange(1000.0))  # falling, as STOMP's trace does
    return Review(scenario=scenario, paths=paths, snapshots=snapshots, sim_time=t,
                  reference=reference, executed=executed, beliefs=beliefs,
                  tracking_error=np.linalg.norm(executed - reference, axis=1),
                  stomp_costs=costs)


def read_recording(path: Path) -> dict[str, dict]:
    """The data recording of an .rrd as entity path -> {"static": {component: value},
    timeline: {"times": (rows,) array, component: [row values]}}, rows sorted by time.

    Chunk boundaries and row ids (which depend on batching) are left out on purpose.
    """
    content: dict[str, dict] = {}
    for chunk in RrdReader(path).store().stream():
        batch = chunk.to_record_batch()
        entity = content.setdefault(chunk.entity_path.lstrip("/"), {})
        data = [f.name for f in batch.schema if f.metadata.get(b"rerun:kind") == b"data"]
        if chunk.is_static:
            for name in data:
                entity.setdefault("static", {})[name] = batch.column(name).to_pylist()[-1]
            continue
        (timeline,) = chunk.timeline_names
        series = entity.setdefault(timeline, {"times": []})
        series["times"].extend(batch.column(timeline).cast("int64").to_pylist())
        for name in data:
            series.setdefault(name, []).extend(batch.column(name).to_pylist())
    for entity in content.values():
        for key, series in entity.items():
            if key == "static":
                continue
            order = np.argsort(series["times"], kind="stable")
            for name in series:
                series[name] = [series[name][i] for i in order]
            series["times"] = np.asarray(series["times"])
    return content


@pytest.fixture(scope="module")
def fig4() -> Scenario:
    return load("fig4-decoy")


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory, fig4: Scenario) -> tuple[Review, Path]:
    review = synthetic_review(fig4)
    path = tmp_path_factory.mktemp("rec") / "recording.rrd"
    write_recording(path, review)
    return review, path


@pytest.fixture(scope="module")
def content(written: tuple[Review, Path]) -> dict[str, dict]:
    return read_recording(written[1])


def test_entities_follow_spec_9(content: dict[str, dict], fig4: Scenario) -> None:
    expected = {"world/bounds", "world/goals", "world/start", "world/robot", "world/robot/trail",
                "world/stomp", "tracking/error"}
    expected |= {f"world/observers/{o.name}" for o in fig4.observers}
    expected |= {f"world/plan/{label}" for label in ("dubious", "straight", "max-legible",
                                                     "max-decoy")}
    expected |= {recording.belief_entity(o.name, i, g) for o in fig4.observers
                 for i, g in enumerate(fig4.goal_names)}
    assert expected <= set(content)


def test_no_wall_clock_timelines(content: dict[str, dict]) -> None:
    timelines = {key for entity in content.values() for key in entity if key != "static"}
    assert timelines == {"sim_time", "stomp_iter"}


def test_belief_series_equal_the_input(content: dict[str, dict], written: tuple[Review, Path],
                                       fig4: Scenario) -> None:
    review, _ = written
    t_ns = np.round(review.sim_time * 1e9).astype(np.int64)
    for k, obs in enumerate(fig4.observers):
        # From the moment it first sees the robot (synthetic_review: at 1 + k s): before, it
        # believes nothing, and the plot shows no line.
        seen = review.sim_time >= 1.0 + k
        assert seen.sum() == 6000 - 500 * (k + 1)
        for i, goal in enumerate(fig4.goal_names):
            series = content[recording.belief_entity(obs.name, i, goal)]["sim_time"]
            np.testing.assert_allclose(series["times"], t_ns[seen], rtol=0, atol=1)
            # Scalars are stored as float64: the values are the input, bit for bit.
            values = np.array(series["Scalars:scalars"]).ravel()
            np.testing.assert_array_equal(values, review.beliefs[obs.name][seen, i])


def test_belief_series_are_named_and_coloured_per_goal(content: dict[str, dict],
                                                        fig4: Scenario) -> None:
    for obs in fig4.observers:
        styles = [content[recording.belief_entity(obs.name, i, g)]["static"]
                  for i, g in enumerate(fig4.goal_names)]
        assert [s["SeriesLines:names"] for s in styles] == [[x] for x in goal_labels(fig4)]
        assert len({s["SeriesLines:colors"][0] for s in styles}) == len(fig4.goals)


def test_robot_and_tracking_series(content: dict[str, dict], written: tuple[Review, Path]) -> None:
    review, _ = written
    robot = content["world/robot"]["sim_time"]
    assert len(robot["times"]) == review.sim_time.size
    np.testing.assert_array_equal(np.array([row[0] for row in robot["Points2D:positions"]]),
                                  review.executed.astype(np.float32))
    error = content["tracking/error"]["sim_time"]
    np.testing.assert_array_equal(np.array(error["Scalars:scalars"]).ravel(),
                                  1e3 * review.tracking_error)  # in mm
    assert content["tracking/error"]["static"]["SeriesLines:names"] == ["tracking error [mm]"]
    # The trail: consecutive segments at 50 Hz that join up and follow the executed path.
    trail = np.array(content["world/robot/trail"]["sim_time"]["LineStrips2D:strips"])
    assert trail.shape == (600, 1, 2, 2)
    np.testing.assert_array_equal(trail[1:, 0, 0], trail[:-1, 0, 1])
    np.testing.assert_array_equal(trail[-1, 0, 1], review.executed[-1].astype(np.float32))


def test_stomp_snapshots_over_stomp_iter(content: dict[str, dict],
                                         written: tuple[Review, Path]) -> None:
    review, _ = written
    stomp = content["world/stomp"]["stomp_iter"]
    assert stomp["times"].tolist() == list(SNAPSHOT_ITERATIONS)
    for k, strip in zip(SNAPSHOT_ITERATIONS, stomp["LineStrips2D:strips"], strict=True):
        np.testing.assert_array_equal(np.array(strip[0]), review.snapshots[k].astype(np.float32))
    assert stomp["LineStrips2D:labels"][0] == ["iteration 80"]


def test_map_geometry(content: dict[str, dict], written: tuple[Review, Path],
                      fig4: Scenario) -> None:
    review, _ = written
    (bounds,) = content["world/bounds"]["static"]["LineStrips2D:strips"]
    xmin, ymin, xmax, ymax = fig4.bounds
    assert bounds[0] == bounds[-1] and len(bounds) == 5
    assert {tuple(p) for p in bounds} == {(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)}
    for obs in fig4.observers:
        ring = content[f"world/observers/{obs.name}"]["static"]["LineStrips2D:strips"][0]
        assert ring[0] == ring[-1]
        np.testing.assert_array_equal(np.array(ring[:-1]), obs.region_array)
        name = content[f"world/observers/{obs.name}"]["static"]["Points2D:labels"]
        assert name == [f"{obs.name} (M={obs.motive:+.2f})"]
    goals = content["world/goals"]["static"]
    np.testing.assert_array_equal(np.array(goals["Points2D:positions"]), fig4.goal_positions)
    assert goals["Points2D:labels"] == ["G1 (decoy)", "G2", "G3 (true)"]
    radii = goals["Points2D:radii"]
    assert radii[fig4.true_index] == max(radii) > min(radii)  # the true goal stands out
    for label, waypoints in review.paths.items():
        (strip,) = content[f"world/plan/{label}"]["static"]["LineStrips2D:strips"]
        np.testing.assert_array_equal(np.array(strip), waypoints.astype(np.float32))
    # The DUBIOUS plan is drawn thicker than every baseline (radii < 0 are UI points).
    widths = {label: -content[f"world/plan/{label}"]["static"]["LineStrips2D:radii"][0]
              for label in review.paths}
    assert widths["dubious"] > max(w for k, w in widths.items() if k != "dubious")


def test_observer_colours_by_motive(content: dict[str, dict], fig4: Scenario) -> None:
    def rgb(color: int) -> tuple[int, int, int]:  # Rerun stores 0xRRGGBBAA
        return (color >> 24) & 255, (color >> 16) & 255, (color >> 8) & 255

    green = rgb(content["world/observers/green"]["static"]["LineStrips2D:colors"][0])
    red = rgb(content["world/observers/red"]["static"]["LineStrips2D:colors"][0])
    assert green[1] > green[0] and green[1] > green[2]
    assert red[0] > red[1] and red[0] > red[2]
    square = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0))
    for sign in (1.0, -1.0):
        whiteness = [sum(observer_color(Observer("o", sign * m, square)))
                     for m in (0.0, 0.25, 0.5, 1.0)]
        assert whiteness == sorted(whiteness, reverse=True)  # stronger with |motive|
        assert len(set(whiteness)) == 4


def test_blueprint_has_the_map_and_one_plot_per_observer(written: tuple[Review, Path],
                                                          fig4: Scenario) -> None:
    reader = RrdReader(written[1])
    (recording,) = reader.recordings()
    assert recording.application_id == "dubious-sim"
    (blueprint,) = reader.blueprints()
    views = {}
    for chunk in reader.store(store=blueprint).stream():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:class_identifier" in batch.schema.names:
            kind = batch.column("ViewBlueprint:class_identifier").to_pylist()[-1][0]
            origin = batch.column("ViewBlueprint:space_origin").to_pylist()[-1][0]
            views[origin] = kind
    expected = {f"belief/{o.name}": "TimeSeries" for o in fig4.observers}
    assert views == {"/": "2D", "tracking": "TimeSeries", "stomp": "TimeSeries", **expected}


def test_two_writes_hold_the_same_content(tmp_path: Path, written: tuple[Review, Path],
                                          content: dict[str, dict]) -> None:
    review, first = written
    second = tmp_path / "again.rrd"
    write_recording(second, review)
    assert RrdReader(second).recordings() == RrdReader(first).recordings()  # same recording id
    again = read_recording(second)
    assert again.keys() == content.keys()
    for entity, data in content.items():
        for key, value in data.items():
            if key == "static":
                assert again[entity][key] == value, entity
            else:
                for name, column in value.items():
                    np.testing.assert_array_equal(np.asarray(again[entity][key][name]),
                                                  np.asarray(column), err_msg=entity)


def test_escapes_user_names_into_one_path_part(tmp_path: Path, fig4: Scenario) -> None:
    odd = dataclasses.replace(fig4.observers[0], name="north/gate 1")
    scenario = dataclasses.replace(fig4, observers=(odd, fig4.observers[1]))
    path = tmp_path / "odd.rrd"
    write_recording(path, synthetic_review(scenario, duration=1.0))
    entities = set(read_recording(path))
    assert r"world/observers/north\/gate\ 1" in entities
    assert r"belief/north\/gate\ 1/00-G1" in entities


@pytest.mark.parametrize(("field", "value", "message"), [
    ("executed", np.zeros((10, 2)), r"Review.executed: shape \(10, 2\); expected \(6000, 2\)"),
    ("tracking_error", np.full(6000, np.nan), r"Review.tracking_error: expected finite numbers"),
    ("beliefs", {"blue": np.zeros((6000, 3))},
     r"unknown observer 'blue' \(observers: green, red\)"),
    ("beliefs", {"green": np.zeros((6000, 2))}, r"beliefs\['green'\]: shape \(6000, 2\)"),
    ("sim_time", np.zeros(6000), r"Review.sim_time: expected strictly increasing"),
    ("snapshots", {"80": np.zeros((40, 2))}, r"Review.snapshots: key '80'"),
])
def test_bad_review_is_rejected_up_front(fig4: Scenario, field: str, value: object,
                                         message: str) -> None:
    review = synthetic_review(fig4)
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(review, **{field: value})


def test_size_and_speed_of_a_full_run(tmp_path: Path) -> None:
    # The recording's budget (docs/method.md section 12): 12 s at 500 Hz, 3 observers x 4 goals, <
    # 5 MB, < 0.5 s.
    base = load("fig5-decoy")
    square = ((-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0))
    observers = (*base.observers, Observer("ally", 1.0, square),
                 Observer("bystander", 0.25, square))
    review = synthetic_review(dataclasses.replace(base, observers=observers))
    path = tmp_path / "full.rrd"
    elapsed = []
    for _ in range(3):
        start = time.perf_counter()
        write_recording(path, review)
        elapsed.append(time.perf_counter() - start)
    assert path.stat().st_size < 5_000_000
    assert min(elapsed) < 0.5


def test_disabled_rerun_is_an_output_error(tmp_path: Path, fig4: Scenario,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RERUN", "off")
    with pytest.raises(OutputError, match=r"^cannot make the recording: Rerun is disabled"):
        rrd_bytes(synthetic_review(fig4, duration=1.0))


def test_disabled_rerun_prints_nothing_and_leaves_nothing(tmp_path: Path) -> None:
    # In a fresh interpreter: a disabled Rerun stream prints coloured warnings (on disconnect,
    # flush and at exit); write_recording must fail with its one line before making one.
    code = ("import sys\n"
            "sys.path.insert(0, sys.argv[2])\n"
            "from pathlib import Path\n"
            "from test_recording import synthetic_review\n"
            "from dubious_sim.errors import OutputError\n"
            "from dubious_sim.review.recording import rrd_bytes\n"
            "from dubious_sim.world.scenario_file import load\n"
            "try:\n"
            "    rrd_bytes(synthetic_review(load('fig4-decoy'), 1.0))\n"
            "except OutputError as exc:\n"
            "    print(exc)\n")
    out = tmp_path / "out"
    out.mkdir()
    done = subprocess.run([sys.executable, "-c", code, str(out / "recording.rrd"),
                           str(Path(__file__).parent)], capture_output=True, text=True,
                          env={**os.environ, "RERUN": "off"}, timeout=120, check=True)
    assert done.stderr == ""
    (line,) = done.stdout.splitlines()
    assert line.startswith("cannot make the recording: Rerun is disabled")
    assert not list(out.iterdir())


@pytest.mark.parametrize("value", ["off", "OFF", "0", "false", "False"])
def test_check_enabled_fails_up_front_when_rerun_is_off(monkeypatch: pytest.MonkeyPatch,
                                                        value: str) -> None:
    monkeypatch.setenv("RERUN", value)
    with pytest.raises(OutputError) as caught:
        recording.check_enabled()
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith(f"Rerun is disabled (RERUN={value} in the environment)")
    assert "recording.rrd" in message


@pytest.mark.parametrize("value", [None, "on", "1", "TRUE"])
def test_check_enabled_passes_when_rerun_is_on(monkeypatch: pytest.MonkeyPatch,
                                               value: str | None) -> None:
    if value is None:
        monkeypatch.delenv("RERUN", raising=False)
    else:
        monkeypatch.setenv("RERUN", value)
    recording.check_enabled()


def test_check_enabled_agrees_with_rerun() -> None:
    # Rerun decides per stream from the environment; check_enabled must decide the same way.
    # In a fresh interpreter: disabled streams print warnings at exit.
    values = ["off", "OFF", "0", "false", "FaLsE", "on", "1", "true", "", "bogus", "no"]
    code = ("import json, os, sys\n"
            "import rerun as rr\n"
            "from dubious_sim.errors import OutputError\n"
            "from dubious_sim.review.recording import check_enabled\n"
            "result = {}\n"
            "for value in json.loads(sys.argv[1]):\n"
            "    os.environ['RERUN'] = value\n"
            "    stream = rr.RecordingStream('probe', send_properties=False)\n"
            "    try:\n"
            "        check_enabled()\n"
            "        ours = True\n"
            "    except OutputError:\n"
            "        ours = False\n"
            "    result[value] = [rr.is_enabled(stream), ours]\n"
            "print(json.dumps(result))\n")
    done = subprocess.run([sys.executable, "-c", code, json.dumps(values)], capture_output=True,
                          text=True, timeout=120, check=True)
    result = json.loads(done.stdout.splitlines()[-1])
    assert {value: theirs for value, (theirs, _) in result.items()} == {
        value: value.lower() not in ("off", "0", "false") for value in values}
    assert all(theirs == ours for theirs, ours in result.values()), result


def test_recording_is_made_in_memory(tmp_path: Path, fig4: Scenario,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    # Rerun's file sink hangs or fails with its own log lines on a full disk; the recording is
    # built in memory and written here. A written file must still open as a full recording.
    def no_file_sink(*args: object, **kwargs: object) -> None:
        raise AssertionError("Rerun's file sink was used")

    monkeypatch.setattr(rr.RecordingStream, "save", no_file_sink)
    monkeypatch.setattr(rr.RecordingStream, "set_sinks", no_file_sink)
    path = tmp_path / "recording.rrd"
    write_recording(path, synthetic_review(fig4, duration=1.0))
    reader = RrdReader(path)
    assert len(reader.recordings()) == len(reader.blueprints()) == 1
    assert len(read_recording(path)["world/robot"]["sim_time"]["times"]) == 500


def test_blueprint_is_made_active(written: tuple[Review, Path]) -> None:
    # A viewer reading the recording before its blueprint lays it out by its own heuristics
    # unless the blueprint is made active (a default one is then ignored).
    rerun_cli = Path(sys.executable).with_name("rerun")
    done = subprocess.run([str(rerun_cli), "rrd", "print", str(written[1])], capture_output=True,
                          text=True, timeout=120, check=True)
    (command,) = [line for line in done.stdout.splitlines()
                  if line.startswith("BlueprintActivationCommand")]
    assert "make_active: true" in command and "make_default: true" in command


# ----------------------------------------------------------------------------------------------
# How the map and the plots read (docs/method.md section 12): regions as areas, each label on its
# own line, the error in mm, STOMP's cost on stomp_iter, one colour per observer.


def test_each_region_is_hatched_inside_itself(content: dict[str, dict], fig4: Scenario) -> None:
    import shapely

    size = max(fig4.bounds[2] - fig4.bounds[0], fig4.bounds[3] - fig4.bounds[1])
    directions = {}
    for obs in fig4.observers:
        area = content[f"world/observers/{obs.name}/area"]["static"]
        strips = [np.array(s) for s in area["LineStrips2D:strips"]]
        region = shapely.Polygon(obs.region_array)
        covered = shapely.MultiLineString([s.tolist() for s in strips])
        assert region.buffer(1e-6).contains(covered)  # none spills over the outline
        # Lines `spacing` apart across the whole area: their length is area / spacing.
        spacing = size / recording.HATCH_LINES
        assert covered.length == pytest.approx(region.area / spacing, rel=0.1)
        steps = np.array([s[-1] - s[0] for s in strips])
        long = steps[np.linalg.norm(steps, axis=1) > spacing]  # float32: short ones are rough
        angles = np.degrees(np.arctan2(long[:, 1], long[:, 0])) % 180
        np.testing.assert_allclose(angles, angles[0], atol=0.01)
        directions[obs.positive] = 1.0 if angles[0] < 90 else -1.0
        # A paler shade of the outline's colour, drawn under every outline.
        outline = content[f"world/observers/{obs.name}"]["static"]
        assert area["LineStrips2D:colors"][0] != outline["LineStrips2D:colors"][0]
        assert area["LineStrips2D:draw_order"] < outline["LineStrips2D:draw_order"]
    assert directions == {True: 1.0, False: -1.0}  # where they overlap the hatchings cross


def test_a_sensor_cone_is_hatched_around_its_holes() -> None:
    import shapely

    from dubious_sim.observers.visible_set import visible_set

    scenario = load("guarded-doorway")
    sensors = [o for o in scenario.observers if o.sensor is not None]
    assert sensors
    content = read_recording_of(synthetic_review(scenario, duration=1.0))
    for obs in sensors:
        shape = visible_set(obs, scenario)
        strips = content[f"world/observers/{obs.name}/area"]["static"]["LineStrips2D:strips"]
        hatch = shapely.MultiLineString([np.array(s).tolist() for s in strips])
        assert shape.buffer(1e-6).contains(hatch)
        xmin, ymin, xmax, ymax = scenario.bounds
        spacing = max(xmax - xmin, ymax - ymin) / recording.HATCH_LINES
        assert hatch.length == pytest.approx(shape.area / spacing, rel=0.15)


def read_recording_of(review: Review) -> dict[str, dict]:
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "r.rrd"
        write_recording(path, review)
        return read_recording(path)


def label_spots(content: dict[str, dict], labels) -> dict[str, np.ndarray]:
    spots = {}
    for label in labels:
        plan = content[f"world/plan/{label}"]["static"]
        assert plan["LineStrips2D:show_labels"] == [False]  # not piled at the strips' centres
        (spot,) = plan["Points2D:positions"]
        assert plan["Points2D:show_labels"] == [True]
        spots[label] = np.array(spot)
    return spots


def test_each_path_label_sits_on_its_own_line_apart_from_the_others(
        content: dict[str, dict], written: tuple[Review, Path], fig4: Scenario) -> None:
    review, _ = written
    spots = label_spots(content, review.paths)
    size = max(fig4.bounds[2] - fig4.bounds[0], fig4.bounds[3] - fig4.bounds[1])
    for label, spot in spots.items():
        path = review.paths[label].astype(np.float32)
        assert np.min(np.linalg.norm(path - spot, axis=1)) < 1e-6  # on one of its waypoints
        assert content[f"world/plan/{label}"]["static"]["Points2D:labels"] == [label]
    names = list(spots)
    gaps = [np.linalg.norm(spots[a] - spots[b]) for i, a in enumerate(names)
            for b in names[i + 1:]]
    assert min(gaps) > 0.05 * size


def test_an_identical_path_says_so_and_labels_elsewhere_on_the_shared_line(fig4) -> None:
    review = synthetic_review(fig4, duration=1.0)
    paths = dict(review.paths, **{"max-decoy": review.paths["dubious"].copy()})
    content = read_recording_of(dataclasses.replace(review, paths=paths))
    spots = label_spots(content, paths)
    assert content["world/plan/max-decoy"]["static"]["Points2D:labels"] == [
        "max-decoy (= dubious)"]
    assert content["world/plan/dubious"]["static"]["Points2D:labels"] == ["dubious"]
    assert np.linalg.norm(spots["max-decoy"] - spots["dubious"]) > 1.0


def test_stomp_cost_per_iteration_on_stomp_iter(content: dict[str, dict],
                                                written: tuple[Review, Path]) -> None:
    review, _ = written
    cost = content["stomp/cost"]["stomp_iter"]
    assert cost["times"].tolist() == list(range(len(review.stomp_costs)))
    np.testing.assert_array_equal(np.array(cost["Scalars:scalars"]).ravel(), review.stomp_costs)
    assert "sim_time" not in content["stomp/cost"]


def test_no_cost_plot_without_costs(fig4: Scenario) -> None:
    review = dataclasses.replace(synthetic_review(fig4, duration=1.0), stomp_costs=None)
    assert "stomp/cost" not in read_recording_of(review)
    with pytest.raises(ValueError, match=r"Review.stomp_costs: expected finite numbers"):
        dataclasses.replace(review, stomp_costs=np.array([1.0, np.nan]))


def test_observers_of_one_sign_have_their_own_colours() -> None:
    base = load("fig4-decoy")
    square = ((-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0))
    observers = tuple(Observer(f"o{k}", m, square) for k, m in enumerate((1.0, 1.0, -1.0, -1.0)))
    scenario = dataclasses.replace(base, observers=observers)
    content = read_recording_of(synthetic_review(scenario, duration=1.0))
    colours = [content[f"world/observers/o{k}"]["static"]["LineStrips2D:colors"][0]
               for k in range(4)]
    assert len(set(colours)) == 4
    for colour, obs in zip(colours, observers, strict=True):
        r, g = (colour >> 24) & 255, (colour >> 16) & 255
        assert (g > r) == obs.positive  # still green-ish or red-ish


def test_an_observer_that_never_sees_the_robot_has_no_belief_line(fig4: Scenario) -> None:
    review = synthetic_review(fig4, duration=3.0)  # green sees it from 1 s on
    blind = dict(review.beliefs, red=np.zeros_like(review.beliefs["red"]))
    content = read_recording_of(dataclasses.replace(review, beliefs=blind))
    for i, goal in enumerate(fig4.goal_names):
        red, green = (recording.belief_entity(o, i, goal) for o in ("red", "green"))
        assert "sim_time" not in content[red]  # no row at all, not zeros
        assert content[red]["static"]["SeriesLines:names"]  # still named
        assert len(content[green]["sim_time"]["times"]) > 0


def test_moving_cones_are_drawn_within_a_budget_over_all_sensors():
    """16 moving sensors at 10 Hz over 590 s were 94 400 occluded, hatched cones (290 s and
    1.7 GB); the draws of all sensors together stay within MAX_CONE_DRAWS, ends kept."""
    sim_time = np.linspace(0.0, 590.0, 295_001)
    one = recording._cone_times(sim_time[:8001], 1)  # 16 s: every 0.1 s, end included
    assert len(one) == 161 and one[-1] == 16.0
    for sensors in (16, 64):
        times = recording._cone_times(sim_time, sensors)
        assert sensors * len(times) <= recording.MAX_CONE_DRAWS
        assert times[0] == 0.0 and times[-1] == 590.0 and np.all(np.diff(times) > 0)


def test_belief_series_sort_in_file_order_as_rerun_orders_them():
    """Rerun's legend ordered a plot's series alphabetically by entity path, the figure in file
    order: goals "zeta", "alpha", ..., "G10" came out in different orders."""
    goals = ["zeta", "alpha", "mid", *(f"G{k}" for k in range(3, 64))]
    entities = [recording.belief_entity("o", i, g) for i, g in enumerate(goals)]
    assert sorted(entities) == entities


# ----------------------------------------------------------------------------------------------
# Labels beside what they name: a goal's under its disc, the paths' apart from each other.


def test_each_goal_and_the_start_is_labelled_under_its_disc(content: dict[str, dict],
                                                            fig4: Scenario) -> None:
    goals = content["world/goals"]["static"]
    assert goals["Points2D:show_labels"] == [False]  # the disc's own label hid under it
    labels = content["world/goals/labels"]["static"]
    assert labels["Points2D:show_labels"] == [True]
    assert labels["Points2D:labels"] == goal_labels(fig4)
    for disc, radius, anchor in zip(goals["Points2D:positions"], goals["Points2D:radii"],
                                    labels["Points2D:positions"], strict=True):
        assert anchor[0] == pytest.approx(disc[0])
        assert disc[1] - anchor[1] > radius  # y up: under the disc, clear of it
    start = content["world/start"]["static"]
    (label,) = content["world/start/label"]["static"]["Points2D:positions"]
    (disc,) = start["Points2D:positions"]
    assert start["Points2D:show_labels"] == [False]
    assert disc[1] - label[1] > start["Points2D:radii"][0]


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3])


def test_labels_of_paths_side_by_side_do_not_overlap(fig4: Scenario) -> None:
    from dubious_sim.review import drawing

    # Five paths 5 cm apart, as in a corridor: every waypoint is as far from the others.
    review = synthetic_review(fig4, duration=1.0)
    straight = review.paths["straight"]
    names = ["dubious", "straight", "max-legible", "max-decoy", "shortest"]
    paths = {name: straight + np.array([0.0, 0.05 * k]) for k, name in enumerate(names)}
    content = read_recording_of(dataclasses.replace(review, paths=paths))
    spots = label_spots(content, paths)
    unit = drawing.label_unit(fig4)
    boxes = {name: drawing._label_box(spots[name], len(name), unit)[0] for name in names}
    taken = drawing._map_label_boxes(fig4)
    assert len({tuple(np.round(s, 6)) for s in spots.values()}) == len(names)
    for i, a in enumerate(names):
        assert not any(boxes_overlap(boxes[a], boxes[b]) for b in names[i + 1:]), a
        assert not any(boxes_overlap(boxes[a], box) for box in taken), a


def test_label_boxes_measure_their_overlap():
    from dubious_sim.review import drawing

    box = drawing._label_box(np.array([0.0, 0.0]), 4, 1.0)[0]
    np.testing.assert_allclose(box, [-2.5, -2.5, 2.5, -0.5])  # centred under its anchor
    others = drawing._label_box(np.array([[6.0, 0.0], [4.0, 0.0], [0.0, -3.0]]), 4, 1.0)
    np.testing.assert_allclose(drawing._box_gap(others, box), [1.0, -1.0, 1.0])
