"""The file formats and the one atomic writer (dubious_sim.outputs)."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import pytest
from paths import cusp

from dubious_sim import outputs
from dubious_sim.errors import OutputError
from dubious_sim.execution import timing, tracking
from dubious_sim.execution.tracking import TrackingLog
from dubious_sim.world import scenario_file


@pytest.fixture(scope="module")
def cusp_log() -> TrackingLog:
    s = scenario_file.load("fig4-decoy")
    return tracking.track(tracking.build_model(s), timing.time_parameterize(cusp(), s.robot))


def test_trajectory_csv_has_the_columns_at_the_simulation_rate(cusp_log):
    text = outputs.trajectory_csv(cusp_log)
    lines = text.splitlines()
    assert lines[0] == "t,x_ref,y_ref,vx_ref,vy_ref,ax_ref,ay_ref,x,y,vx,vy" == outputs.CSV_HEADER
    table = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    assert table.shape == (len(cusp_log.time), 11)
    np.testing.assert_allclose(table[:, 0], cusp_log.time, atol=1e-9)
    np.testing.assert_allclose(table[:, 7:9], cusp_log.executed, atol=1e-8)
    np.testing.assert_allclose(table[:, 5:7], cusp_log.reference_acceleration, atol=1e-8)


def test_trajectory_csv_writes_no_negative_zero():
    zero, row = np.array([[-0.0, -0.0], [0.0, -0.0]]), np.array([[-0.0, 1.5], [-2e-12, -0.0]])
    log = TrackingLog(time=np.array([0.0, 0.002]), reference=row, reference_velocity=zero,
                      reference_acceleration=zero, executed=row, executed_velocity=zero,
                      effort=zero, wall_time=0.0)
    assert outputs.trajectory_csv(log) == (f"{outputs.CSV_HEADER}\n"
                                           "0,0,1.5,0,0,0,0,0,1.5,0,0\n"
                                           "0.002,-2e-12,0,0,0,0,0,-2e-12,0,0,0\n")


def test_write_atomic_replaces_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "plan.json"
    target.write_text("old")
    outputs.write_atomic(target, "new ✓")
    outputs.write_atomic(tmp_path / "b.bin", b"\x00\x01")
    assert target.read_text("utf-8") == "new ✓" and (tmp_path / "b.bin").read_bytes() == b"\0\1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.bin", "plan.json"]
    mask = os.umask(0)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask  # not mkstemp's private 0600


def test_write_atomic_into_a_missing_folder_is_one_line(tmp_path):
    target = tmp_path / "missing" / "trajectory.csv"
    with pytest.raises(OutputError) as caught:
        outputs.write_atomic(target, "x")
    assert str(caught.value) == f"{target}: cannot write: No such file or directory"
    assert not (tmp_path / "missing").exists()


def test_a_failed_write_keeps_the_old_file_whole(tmp_path, monkeypatch):
    target = tmp_path / "recording.rrd"
    target.write_bytes(b"old")

    def full(fd: int, data: bytes) -> None:
        os.write(fd, data[:10])
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(outputs, "_write_all", full)
    with pytest.raises(OutputError, match=r"recording\.rrd: cannot write: No space left"):
        outputs.write_atomic(target, b"x" * 100_000)
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["recording.rrd"]


def test_write_atomic_with_a_long_name(tmp_path):
    target = tmp_path / ("n" * 250 + ".png")
    outputs.write_atomic(target, b"png")
    assert target.read_bytes() == b"png"


def test_engines_write_no_files():
    """One writer: recording, figures and tracking hand their content to `outputs`."""
    root = Path(outputs.__file__).parent
    for module in ("review/recording.py", "review/figures.py", "execution/tracking.py"):
        source = (root / module).read_text()
        for call in ("open(", "os.replace", "savetxt", "savefig(path", ".save("):
            assert call not in source, (module, call)
