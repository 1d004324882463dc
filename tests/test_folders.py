"""Result folders (issue 14: data loss): what a run may delete, what --force may replace, full
disks, concurrent runs, symlinks and long names."""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from dubious_sim import cli, folders, outputs
from dubious_sim.errors import OutputError

PLAN = ["plan", "fig3a", "--iterations", "10", "--quiet"]


def plan_into(out: Path, *extra: str) -> int:
    return cli.main([*PLAN, "--out", str(out), *extra])


def make_result(out: Path, content: str = "{}") -> None:
    with folders.output_folder(out) as work:
        outputs.write_atomic(work / "plan.json", content)


def spawn(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "dubious_sim.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


# --- leftovers of killed runs ----------------------------------------------------------------

@pytest.mark.parametrize("name", [".results.old-2023-12", ".results.partial-999999-abcdefgh",
                                  ".results.old-999999-abcdefgh", ".results.partial-1-x",
                                  ".results.partial-99999999999999999999999-abcdefgh"])
def test_a_folder_that_merely_looks_like_a_leftover_is_kept(tmp_path, capsys, name):
    """Issue 14 item 1: a user's folder named like a hidden sibling, whose "process" is gone."""
    mine = tmp_path / name
    mine.mkdir()
    (mine / "thesis.tex").write_text("x")
    assert plan_into(tmp_path / "results") == 0
    assert (mine / "thesis.tex").read_text() == "x"


def test_a_copied_marker_makes_nothing_removable(tmp_path):
    """The marker names its own folder (inode): copied into a look-alike, it does not count."""
    out = tmp_path / "results"
    work = folders._new_work_folder(tmp_path, "results")  # a real marker, in a real sibling
    fake = tmp_path / f".results.partial-{999999}-abcdefgh"
    fake.mkdir()
    marker = json.loads((work / folders.MANIFEST).read_text())
    marker["pid"] = 999999  # as if its creator were gone
    (fake / folders.MANIFEST).write_text(json.dumps(marker))
    (fake / "thesis.tex").write_text("x")
    shutil.rmtree(work)
    assert plan_into(out) == 0
    assert (fake / "thesis.tex").read_text() == "x"


HOLD = """
import sys, time
from dubious_sim import folders, outputs
with folders.output_folder(sys.argv[1]) as work:
    outputs.write_atomic(work / "plan.json", "{}")
    print(work.name, flush=True)
    time.sleep(600)
"""


def test_a_leftover_is_removed_only_once_its_creator_is_gone(tmp_path):
    """A run building the folder keeps its hidden sibling while it lives; SIGKILLed, the next
    run removes it."""
    out = tmp_path / "results"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE,
                              text=True)
    try:
        partial = tmp_path / holder.stdout.readline().strip()
        assert partial.is_dir() and partial.name.startswith(f".results.partial-{holder.pid}-")
        assert plan_into(tmp_path / "results") == 0  # another run into the same folder
        assert (partial / "plan.json").exists(), "removed a live run's folder"
        shutil.rmtree(out)
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    assert partial.is_dir()  # SIGKILL: nothing cleaned up
    assert plan_into(out) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


@pytest.mark.parametrize("content", [None, b"", b'{\n  "format": "dubious-sim result folder 1",'])
def test_a_leftover_killed_before_its_marker_was_whole_is_removed(tmp_path, content):
    """Killed between making the hidden folder and finishing its one-write marker."""
    stale = tmp_path / ".results.partial-999999-abcdefgh"
    stale.mkdir()
    if content is not None:
        (stale / folders.MANIFEST).write_bytes(content)
    assert plan_into(tmp_path / "results") == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_a_leftover_whose_pid_was_reused_is_removed(tmp_path):
    """Same pid, another process (its start time differs): the creator is gone."""
    work = folders._new_work_folder(tmp_path, "results")
    marker = json.loads((work / folders.MANIFEST).read_text())
    assert marker["pid"] == os.getpid() and marker["started"] is not None
    marker["started"] -= 1
    outputs.write_atomic(work / folders.MANIFEST, json.dumps(marker))
    folders._remove_stale_siblings(tmp_path, "results")
    assert not work.exists()


def test_a_leftover_for_another_folder_is_left_to_that_folder(tmp_path):
    work = folders._new_work_folder(tmp_path, "other")
    marker = json.loads((work / folders.MANIFEST).read_text())
    marker["started"] -= 1  # its creator is gone
    outputs.write_atomic(work / folders.MANIFEST, json.dumps(marker))
    folders._remove_stale_siblings(tmp_path, "results")
    assert work.exists()
    folders._remove_stale_siblings(tmp_path, "other")
    assert not work.exists()


# --- --force and the manifest ------------------------------------------------------------------

def edit_in_place(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[2] = ord("X") if data[2] != ord("X") else ord("Y")  # same size, other content
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("change, reason", [
    (edit_in_place, "'plan.json' changed since dubious-sim wrote it"),
    (lambda p: p.write_text(p.read_text() + " "), "'plan.json' changed since dubious-sim wrote it"),
    (lambda p: p.unlink(), "'plan.json' is missing since dubious-sim wrote the folder"),
    (lambda p: (p.parent / "notes.txt").write_text("mine"),
     "holds 'notes.txt', which dubious-sim did not write"),
    (lambda p: (p.parent / "sub").mkdir(), "holds 'sub', which dubious-sim did not write"),
])
def test_force_refuses_a_result_folder_that_changed(tmp_path, capsys, change, reason):
    """Issue 14 item 2: an edit of plan.json (even one keeping its size) is never lost."""
    out = tmp_path / "r"
    assert plan_into(out) == 0
    change(out / "plan.json")
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    capsys.readouterr()
    assert plan_into(out, "--force") == 2
    assert capsys.readouterr().err == f"{out}: {reason}; refusing to replace it, even with " \
                                      "--force\n"
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


@pytest.mark.parametrize("manifest", [
    "thesis.tex\n",  # the old format: names only
    "{}",
    "not json",
    None,  # a valid manifest of another folder, copied
])
def test_a_hand_written_or_copied_manifest_never_makes_force_delete(tmp_path, capsys, manifest):
    result, mine = tmp_path / "result", tmp_path / "mine"
    make_result(result)
    mine.mkdir()
    (mine / "plan.json").write_text("{}")  # the same name and bytes as the result's file
    if manifest is None:
        shutil.copy(result / folders.MANIFEST, mine / folders.MANIFEST)
    else:
        (mine / folders.MANIFEST).write_text(manifest)
    assert plan_into(mine, "--force") == 2
    assert capsys.readouterr().err == f"{mine}: exists and is not a dubious-sim result " \
                                      "folder; refusing to replace it, even with --force\n"
    assert (mine / "plan.json").read_text() == "{}"


def test_a_folder_moved_whole_stays_replaceable(tmp_path):
    """The manifest belongs to the folder (its inode), not to its path: `mv` keeps it valid."""
    make_result(tmp_path / "a")
    (tmp_path / "a").rename(tmp_path / "b")
    with folders.output_folder(tmp_path / "b", force=True) as work:
        outputs.write_atomic(work / "plan.json", "new")
    assert (tmp_path / "b" / "plan.json").read_text() == "new"


# --- full disk ---------------------------------------------------------------------------------

def fail_writing(monkeypatch, name: str, containing: bytes = b"") -> None:
    """Make the one writer hit a full disk (after half the bytes) on files called `name` whose
    content holds `containing`."""
    write_all = outputs._write_all

    def full(fd: int, data: bytes) -> None:
        written = os.readlink(f"/proc/self/fd/{fd}")
        if Path(written).name.startswith(f".{name}.") and containing in data:
            write_all(fd, data[:len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        write_all(fd, data)

    monkeypatch.setattr(outputs, "_write_all", full)


@pytest.mark.parametrize("name", ["plan.json", "trajectory.csv", "tracking.json",
                                  "recording.rrd", "figure.png", ".dubious-sim"])
def test_a_full_disk_while_writing_any_file_of_run_is_exit_2(tmp_path, capsys, monkeypatch,
                                                              name):
    fail_writing(monkeypatch, name, b'"state": "complete"' if name == ".dubious-sim" else b"")
    out = tmp_path / "new" / "r"
    assert cli.main(["run", "fig3a", "--iterations", "10", "--quiet", "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"{out / name}: cannot write: No space left on device\n"
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_while_replacing_with_force_keeps_the_old_result(tmp_path, capsys,
                                                                      monkeypatch):
    out = tmp_path / "r"
    assert plan_into(out) == 0
    before = (out / "plan.json").read_bytes()
    fail_writing(monkeypatch, "plan.json")
    assert plan_into(out, "--force", "--seed", "4") == 2
    assert (out / "plan.json").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def _tmpfs_works(folder: Path) -> bool:
    probe = subprocess.run(["unshare", "-m", "sh", "-c",
                            f"mount -t tmpfs -o size=64k tmpfs '{folder}'"],
                           capture_output=True, check=False)
    return probe.returncode == 0


def in_small_tmpfs(folder: Path, pages: int, *command: str, inodes: int = 100
                   ) -> tuple[int, str, list[str]]:
    """Run `dubious-sim COMMAND` with `folder` a private tmpfs of `pages` 4 KiB pages and
    `inodes` inodes; return its status, stderr and what it left in the tmpfs."""
    script = (f"mount -t tmpfs -o size={pages * 4}k,nr_inodes={inodes} tmpfs \"$1\" || exit 99; "
              "shift; "
              "\"$@\" 2>\"$0.err\"; status=$?; ls -A \"$0\" > \"$0.left\"; exit $status")
    done = subprocess.run(["unshare", "-m", "sh", "-c", script, str(folder), str(folder),
                           sys.executable, "-m", "dubious_sim.cli", *command],
                          capture_output=True, text=True, check=False)
    err = Path(f"{folder}.err").read_text()
    left = Path(f"{folder}.left").read_text().split()
    return done.returncode, err, left


@pytest.mark.slow
def test_a_really_full_disk_is_exit_2_naming_the_file(tmp_path):
    """A real ENOSPC, from a tmpfs too small for plan.json, then for the manifest."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if not _tmpfs_works(disk):
        pytest.skip("cannot mount a private tmpfs here (needs unshare -m and mount)")
    status, err, left = in_small_tmpfs(disk, 2, *PLAN, "--out", str(disk / "r"))
    assert (status, err, left) == (2, f"{disk / 'r' / 'plan.json'}: cannot write: No space "
                                      "left on device\n", [])
    reference = tmp_path / "reference"
    assert plan_into(reference) == 0
    pages = -(-(reference / "plan.json").stat().st_size // 4096)
    status, err, left = in_small_tmpfs(disk, 1 + pages, *PLAN, "--out", str(disk / "r"))
    assert (status, err, left) == (2, f"{disk / 'r' / '.dubious-sim'}: cannot write: No space "
                                      "left on device\n", [])
    # No inode left for the marker of the hidden folder: the very first write fails.
    status, err, left = in_small_tmpfs(disk, 100, *PLAN, "--out", str(disk / "r"), inodes=2)
    assert (status, err, left) == (2, f"{disk / 'r'}: cannot create the output folder: No space "
                                      "left on device\n", [])


# --- concurrent runs ---------------------------------------------------------------------------

def test_force_replacements_racing_in_threads_all_succeed(tmp_path):
    """Six replacements of one folder released at the same instant, thirty times over: none
    may fail with a raw OS error (FileNotFoundError, ENOTEMPTY), nor refuse: each replaces a
    whole result that another one put there."""
    out = tmp_path / "r"
    make_result(out)
    errors: list[BaseException] = []

    def replace(k: int, barrier: threading.Barrier) -> None:
        try:
            with folders.output_folder(out, force=True) as work:
                outputs.write_atomic(work / "plan.json", str(k))
                barrier.wait()
        except BaseException as exc:
            errors.append(exc)

    for _ in range(30):
        barrier = threading.Barrier(6)
        threads = [threading.Thread(target=replace, args=(k, barrier)) for k in range(6)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    assert errors == []
    assert folders._unchanged_result(out) is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


@pytest.mark.slow
def test_concurrent_force_runs_into_one_folder_never_fail_with_an_os_error(tmp_path):
    """Issue 14 item 10: several `plan --force` at once into one folder, three times over."""
    out = tmp_path / "r"
    for _ in range(3):
        runs = [spawn(*PLAN, "--out", str(out), "--force", "--seed", str(k)) for k in range(4)]
        for proc in runs:
            _, stderr = proc.communicate(timeout=120)
            assert proc.returncode in (0, 2), stderr
            if proc.returncode == 2:  # lost a race: one line, ours, not the OS's
                assert stderr.startswith(f"{out}: ") and stderr.count("\n") == 1, stderr
                assert "Error" not in stderr and "internal" not in stderr, stderr
        assert any(p.returncode == 0 for p in runs)
        assert folders._unchanged_result(out) is None  # one whole result, intact
        assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


@pytest.mark.slow
def test_concurrent_runs_into_a_new_folder_leave_one_result(tmp_path):
    out = tmp_path / "deep" / "er" / "r"
    runs = [spawn(*PLAN, "--out", str(out), "--seed", str(k)) for k in range(4)]
    outcomes = []
    for proc in runs:
        _, stderr = proc.communicate(timeout=120)
        outcomes.append(proc.returncode)
        assert proc.returncode in (0, 2), stderr
        assert proc.returncode == 0 or stderr.count("\n") == 1, stderr
    assert outcomes.count(0) >= 1
    assert folders._unchanged_result(out) is None


# --- where --out points ------------------------------------------------------------------------

def test_out_through_a_symlink_and_dotdot_lands_where_the_shell_looks(tmp_path, monkeypatch):
    """`link/../r` is the `r` beside the link's target, as for `ls link/../r`."""
    (tmp_path / "real" / "sub").mkdir(parents=True)
    (tmp_path / "link").symlink_to(tmp_path / "real" / "sub")
    monkeypatch.chdir(tmp_path)
    assert cli.main([*PLAN, "--out", "link/../r"]) == 0
    assert (tmp_path / "real" / "r" / "plan.json").is_file()
    assert not (tmp_path / "r").exists()
    assert Path("link/../r/plan.json").is_file()  # as the OS resolves it


def test_a_long_folder_name_is_not_refused_because_of_the_hidden_name(tmp_path):
    name = "r" * 250  # NAME_MAX is 255: ".<name>.partial-<pid>-<random>" would not fit
    out = tmp_path / name
    assert plan_into(out) == 0
    assert plan_into(out, "--force") == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


@pytest.mark.slow
def test_a_killed_run_with_a_long_name_is_cleaned_up(tmp_path):
    out = tmp_path / ("r" * 250)
    proc = spawn(*PLAN, "--out", str(out))
    deadline = time.monotonic() + 60
    while not any(p.name.startswith(".rrr") for p in tmp_path.iterdir()):
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    if not out.exists():  # killed while building: the sibling is left, and removed next time
        assert plan_into(out) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]


def test_a_write_into_a_missing_folder_names_it():
    with pytest.raises(OutputError, match=r"^/nonexistent/x\.json: cannot write: No such file"):
        outputs.write_atomic(Path("/nonexistent/x.json"), "{}")


def test_a_name_under_100_characters_but_over_200_bytes_fits(tmp_path):
    """NAME_MAX counts bytes: 60 four-byte emoji are 240 bytes, and the hidden sibling's name
    (prefix, pid, random suffix) must still fit, cut between characters."""
    name = "\U0001f600" * 60
    out = tmp_path / name
    assert plan_into(out) == 0
    assert plan_into(out, "--force") == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    stem = folders._stem(name)
    assert len(stem.encode()) <= 100 and stem.startswith("\U0001f600" * 22)  # whole characters
    assert folders._sibling_pattern(name).fullmatch(f".{stem}.partial-1-abcdefgh")


def test_a_sweep_folder_with_a_long_multibyte_name(tmp_path):
    from dubious_sim.experiments import sweep_file, sweep_folder

    (tmp_path / "s.toml").write_text('scenarios = ["fig3a"]\n[grid]\nseed = [0]\n')
    name = "\u00e9" * 120  # 240 bytes
    folder = sweep_folder.open_folder(tmp_path / name, sweep_file.load(tmp_path / "s.toml"),
                                      resume=False)
    assert folder.is_dir() and (folder / "sweep.json").is_file()
    outputs.write_atomic(folder / ("\u00e9" * 125 + ".json"), "{}")  # 255 bytes: fits


def test_names_with_zero_width_joiners_are_printable(base_toml):
    from dubious_sim.world import scenario_file

    family = "\U0001f469\u200d\U0001f52c"  # woman scientist: three code points, one glyph
    s = scenario_file.loads(base_toml.replace('name = "green"', f'name = "{family}"'))
    assert s.observers[0].name == family
    for bad in ("\u200d", "a\u200d", "\u200da", "a\u200d\u200db", "a\x1bb"):
        assert not scenario_file.printable_name(bad)
