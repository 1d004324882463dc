"""The recording of a closed loop (replanned paths and moving cones over sim_time) and the live
viewer stream of `run --live` (docs/method.md section 12), tested headless: against a TCP
listener and a Rerun gRPC server the test starts, never a display."""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import shapely
from test_recording import read_recording, synthetic_review

from dubious_sim.errors import InputError
from dubious_sim.execution import schedule
from dubious_sim.observers.visible_set import visible_set
from dubious_sim.review import recording
from dubious_sim.review.recording import Review, rrd_bytes
from dubious_sim.world import scenario_file


@pytest.fixture(scope="module")
def patrol():
    return schedule.scheduled(scenario_file.load("patrol-guard"))


@pytest.fixture(scope="module")
def review(patrol) -> Review:
    base = synthetic_review(patrol)
    path = base.paths["dubious"]
    return Review(**{**base.__dict__, "replans": ((0.0, path), (3.0, path + 0.1),
                                                  (6.5, path + 0.2))})


@pytest.fixture(scope="module")
def content(review, tmp_path_factory) -> dict:
    path = tmp_path_factory.mktemp("live") / "recording.rrd"
    path.write_bytes(rrd_bytes(review))
    return read_recording(path)


def test_each_plan_of_the_closed_loop_is_drawn_from_its_time_on(content, review):
    series = content["world/plan/replanned"]["sim_time"]
    np.testing.assert_array_equal(series["times"], [0, 3_000_000_000, 6_500_000_000])
    for strip, (_, path) in zip(series["LineStrips2D:strips"], review.replans, strict=True):
        np.testing.assert_allclose(np.asarray(strip[0]), path, atol=1e-6)  # float32 in Rerun
    assert [labels[0] for labels in series["LineStrips2D:labels"]] == [
        "initial plan", "replanned at t = 3.00 s", "replanned at t = 6.50 s"]


def test_a_moving_sensor_is_drawn_over_sim_time_at_its_pose(content, review, patrol):
    guard = patrol.observers[0]
    cones = content["world/observers/guard"]["sim_time"]
    times = np.asarray(cones["times"]) / 1e9
    end = review.sim_time[-1]
    np.testing.assert_allclose(times, np.unique(np.r_[np.arange(0.0, end, 0.1), end]),
                               atol=1e-9)
    assert "static" not in content["world/observers/guard"] or \
        "LineStrips2D:strips" not in content["world/observers/guard"]["static"]
    for k in (0, 40, len(times) - 1):  # the drawn cone is the visible set at that time
        drawn = np.asarray(cones["LineStrips2D:strips"][k][0])
        ring = np.asarray(visible_set(guard, patrol, t=times[k]).exterior.coords)
        np.testing.assert_allclose(drawn, ring, atol=1e-5)
    # Hatched as an area at the same times (negative: falling lines), inside its cone.
    area = content["world/observers/guard/area"]["sim_time"]
    np.testing.assert_array_equal(area["times"], cones["times"])
    for k in (0, 40, len(times) - 1):
        shape = visible_set(guard, patrol, t=times[k]).buffer(1e-4)
        hatch = [np.asarray(line) for line in area["LineStrips2D:strips"][k]]
        assert hatch and all(shapely.LineString(line).within(shape) for line in hatch)
        assert all(np.sign(np.diff(line[[0, -1]], axis=0)).prod() < 0 for line in hatch)
    sensor = content["world/observers/guard/sensor"]["sim_time"]
    position, heading = guard.sensor.poses(times)
    np.testing.assert_allclose(np.asarray(sensor["Points2D:positions"]).reshape(-1, 2),
                               position, atol=1e-5)
    vectors = np.asarray(sensor["Arrows2D:vectors"]).reshape(-1, 2)
    np.testing.assert_allclose(np.arctan2(vectors[:, 1], vectors[:, 0]),
                               np.angle(np.exp(1j * heading)), atol=1e-5)


def test_bad_replans_are_refused(review):
    path = review.paths["dubious"]
    with pytest.raises(ValueError, match=r"Review\.replans\[1\]: time 0\.0: expected finite, "
                                         r"increasing times"):
        Review(**{**review.__dict__, "replans": ((0.0, path), (0.0, path))})


@pytest.mark.parametrize("url", ["localhost:9876", "http://127.0.0.1:9876/proxy",
                                 "rerun+http://127.0.0.1:9876", "rerun+http:///proxy"])
def test_a_viewer_address_rerun_would_not_take_is_refused_before_any_work(url):
    with pytest.raises(InputError, match=r"^--live .*: expected a Rerun viewer's address, "
                                         r"rerun\+http://HOST:PORT/proxy"):
        recording.check_viewer_url(url)
    recording.check_viewer_url("rerun+http://127.0.0.1:9876/proxy")
    recording.check_viewer_url("rerun://viewer.lab:9000/proxy")


def _listener() -> tuple[socket.socket, int, list[bytes]]:
    """A TCP listener on a free local port that keeps the first bytes a client sends (a
    connection that sends nothing, as `--live`'s reachability probe, is skipped)."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(4)
    received: list[bytes] = []

    def accept() -> None:
        try:
            while not received:
                client, _ = server.accept()
                client.settimeout(10)
                data = client.recv(64)
                client.close()
                if data:
                    received.append(data)
        except OSError:
            pass

    threading.Thread(target=accept, daemon=True).start()
    return server, server.getsockname()[1], received


def test_the_live_stream_goes_to_the_viewer_address_over_grpc(patrol, review):
    """Rerun's own gRPC sink: the viewer's port is contacted with HTTP/2, gRPC's transport.
    The listener does not speak gRPC, so the viewer is lost: that is a problem reported, not
    an error."""
    server, port, received = _listener()
    try:
        live = recording.LiveViewer(patrol, url=f"rerun+http://127.0.0.1:{port}/proxy")
        live.started({"dubious": review.paths["dubious"]})
        live.chunk(review.sim_time[:100], review.reference[:100], review.executed[:100])
        live.replanned(3.0, review.paths["dubious"])
        live.finished(review)
        live.close(timeout_s=5.0)
    finally:
        server.close()
    assert received and received[0].startswith(b"PRI * HTTP/2.0")
    assert all(p.startswith("--live: ") for p in live.problems)


@pytest.mark.slow
def test_run_live_streams_to_a_rerun_server_and_writes_the_same_recording(tmp_path: Path):
    """`run --live URL` against a real Rerun gRPC server started here (what a viewer runs):
    no problem is reported, and recording.rrd holds what a run without --live writes."""
    from dubious_sim import pipeline

    server = rr.RecordingStream("test-server")
    url = server.serve_grpc(grpc_port=_free_port())
    options = {"iterations": 100, "replan": 1.0}
    try:
        live = pipeline.run("patrol-guard", pipeline.RunOptions(
            out=tmp_path / "live", live=url, **options))
    finally:
        server.disconnect()
    plain = pipeline.run("patrol-guard", pipeline.RunOptions(out=tmp_path / "plain", **options))
    assert live.warnings == ()
    assert live.tracking.replans == plain.tracking.replans > 0
    with_viewer = read_recording(tmp_path / "live" / "recording.rrd")
    without = read_recording(tmp_path / "plain" / "recording.rrd")
    assert with_viewer.keys() == without.keys()
    for entity in ("world/robot", "world/plan/replanned", "world/observers/guard"):
        for key, series in without[entity].items():
            for name, values in series.items():
                np.testing.assert_array_equal(np.asarray(with_viewer[entity][key][name],
                                                         dtype=object),
                                              np.asarray(values, dtype=object))


def _free_port() -> int:
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    return port


def test_without_a_display_no_viewer_is_spawned_and_the_run_is_told(patrol, review,
                                                                    monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(recording.sys, "platform", "linux")
    live = recording.LiveViewer(patrol, url=None)
    live.started({"dubious": review.paths["dubious"]})
    live.finished(review)
    live.close(timeout_s=1.0)
    assert live.problems == [
        "--live: no display to spawn a Rerun viewer on (DISPLAY and WAYLAND_DISPLAY are unset); "
        "pass --live rerun+http://HOST:PORT/proxy to stream to a viewer elsewhere"]



def test_an_unreachable_viewer_costs_one_line_and_no_wait(patrol, review, capfd):
    """--live to an address where nothing listens added 10-18 s and Rerun's coloured log
    lines on stderr; now one bounded connection attempt and one problem line."""
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    capfd.readouterr()
    began = time.monotonic()
    live = recording.LiveViewer(patrol, url=url)
    live.started({"dubious": review.paths["dubious"]})
    live.finished(review)
    live.close(timeout_s=10.0)
    elapsed = time.monotonic() - began
    assert len(live.problems) == 1
    assert live.problems[0].startswith("--live: no Rerun viewer answers at 127.0.0.1:")
    assert live.problems[0].endswith("; the run goes on without it (recording.rrd has "
                                     "everything)")
    assert elapsed < recording.VIEWER_CONNECT_TIMEOUT_S + 2.0
    assert capfd.readouterr() == ("", "")
