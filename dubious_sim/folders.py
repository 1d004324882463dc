"""Result folders (docs/formats.md section 7): built whole in a hidden sibling, then renamed.

A folder this tool wrote carries a manifest, `.dubious-sim`, with the size and SHA-256 of every
file and the folder's own inode, so that `--force` replaces only a folder that is exactly as
this tool left it, and a copied or hand-written manifest never makes it delete anything. The
hidden sibling `.<name>.partial-<pid>-<random>` carries the same file, marked "partial", from
the moment it is made: a later run removes a leftover only when it matches that pattern, holds
that marker for this very folder and its creator is gone, or when it holds a complete, unchanged
result (an old one that a killed `--force` run had swapped out).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import json
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from dubious_sim.errors import DubiousError, OutputError
from dubious_sim.outputs import dumps, name_head, write_atomic
from dubious_sim.world import files

MANIFEST = ".dubious-sim"
"""The manifest's name inside every result folder (and the marker inside a hidden sibling)."""
FORMAT = "dubious-sim result folder 1"
"""The manifest's `format` field; anything else is not a manifest this tool wrote."""
MAX_MANIFEST_BYTES = 1 << 20
"""A larger `.dubious-sim` is not one of ours (a result holds a few dozen files)."""

_PARTIAL = "partial"
_NOT_OURS = "exists and is not a dubious-sim result folder"
_NAME_MAX = 255
"""The longest name of a file or folder, in bytes, on Linux's file systems (NAME_MAX)."""
_STEM_BYTES = 100  # longer folder names are shortened in the hidden sibling's name (NAME_MAX)
_REPLACE_ATTEMPTS = 5  # concurrent runs into one folder: give up after this many lost races
_RENAME_NOREPLACE, _RENAME_EXCHANGE = 1, 2  # renameat2(2) flags (Linux)
_AT_FDCWD = -100


def _refusal(shown: Path, reason: str) -> OutputError:
    return OutputError(f"{shown}: {reason}; refusing to replace it, even with --force")


def _stem(name: str) -> str:
    """The folder name as it appears in its hidden sibling's name: the name itself, or for a
    long one (in UTF-8 bytes, what NAME_MAX counts) its start, cut between characters, and a
    hash, so that the sibling's name stays within NAME_MAX."""
    encoded = name.encode("utf-8", "surrogateescape")
    if len(encoded) <= _STEM_BYTES:
        return name
    return f"{name_head(name, _STEM_BYTES - 9)}~{hashlib.sha256(encoded).hexdigest()[:8]}"


def _sibling_pattern(name: str) -> re.Pattern[str]:
    """Exactly the names `tempfile.mkdtemp` gives the hidden siblings of folder `name`."""
    return re.compile(rf"\.{re.escape(_stem(name))}\.{_PARTIAL}-(\d+)-[a-z0-9_]{{8}}")


def _start_time(pid: int) -> int | None:
    """When process `pid` started, in clock ticks since boot (Linux), or None if unknown."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rfind(")") + 2:].split()  # the command name may hold spaces
    return int(fields[19]) if len(fields) > 19 and fields[19].isdigit() else None


def _alive(pid: int, started: int | None) -> bool:
    """Whether the process that made a folder still runs (not merely one with its pid)."""
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):  # no such process (a pid past pid_max)
        return False
    except PermissionError:
        pass  # someone else's process: alive
    now = _start_time(pid)
    return started is None or now is None or now == started


def _read_manifest(folder: Path) -> dict[str, Any] | None:
    """The folder's manifest if it is one this tool wrote for this very folder, else None."""
    try:
        info = os.lstat(folder)
        raw = files.read_bounded(folder / MANIFEST, MAX_MANIFEST_BYTES, follow=False)
        data = json.loads(raw.decode("utf-8"))
    except (OSError, files.ReadRefused, UnicodeDecodeError, ValueError, RecursionError):
        return None
    ok = (isinstance(data, dict) and data.get("format") == FORMAT
          and data.get("folder_inode") == info.st_ino)
    return data if ok else None


def _sha256(path: Path) -> str | None:
    """The file's SHA-256, or None unless it is a regular file (not followed if a symlink;
    opened without blocking, so that a FIFO put there meanwhile cannot hang the command)."""
    digest = hashlib.sha256()
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC)
    with open(fd, "rb") as handle:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _unchanged_result(folder: Path) -> str | None:
    """Why `folder` is not a result folder exactly as this tool left it, or None if it is."""
    if folder.is_symlink() or not folder.is_dir():
        return _NOT_OURS
    manifest = _read_manifest(folder)
    if manifest is None or manifest.get("state") != "complete":
        return _NOT_OURS
    listed = manifest.get("files")
    if not isinstance(listed, dict):
        return _NOT_OURS
    try:
        entries = _entries(folder)
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    for name in entries:
        if name not in listed:
            return f"holds {name!r}, which dubious-sim did not write"
    if any(not isinstance(n, str) or n.startswith("/") or ".." in n.split("/") for n in listed):
        return _NOT_OURS
    for name, expected in listed.items():
        path = folder / name
        try:
            info = os.lstat(path)
            regular = path.is_file() and not path.is_symlink()
            same = (regular and isinstance(expected, dict) and info.st_size == expected.get("size")
                    and _sha256(path) == expected.get("sha256"))
        except FileNotFoundError:
            return f"{name!r} is missing since dubious-sim wrote the folder"
        except OSError as exc:
            return f"{name!r} cannot be read ({exc.strerror})"
        if not same:
            return f"{name!r} changed since dubious-sim wrote it"
    return None


def _remove_stale_siblings(parent: Path, name: str) -> None:
    """Remove the hidden siblings of folder `name` that killed runs left behind.

    Only an entry whose name matches the pattern exactly, that is a real folder, whose creator
    is gone, and that either holds this tool's "partial" marker for this very folder (its own
    inode, its creator's pid and start time, the target's name) or is a complete, unchanged
    result folder. Anything else that merely looks like one is left alone.
    """
    pattern = _sibling_pattern(name)
    try:
        candidates = [e for e in parent.iterdir() if pattern.fullmatch(e.name)]
    except OSError:
        return
    for folder in candidates:
        pid = int(pattern.fullmatch(folder.name).group(1))  # type: ignore[union-attr]
        if folder.is_symlink() or not folder.is_dir():
            continue
        manifest = _read_manifest(folder)
        if manifest is None:
            _remove_if_empty(folder, pid)
            continue
        if manifest.get("state") == _PARTIAL:
            ours = manifest.get("pid") == pid and manifest.get("target") == name
            if not ours or _alive(pid, manifest.get("started")):
                continue
        elif _alive(pid, None) or _unchanged_result(folder) is not None:
            continue
        shutil.rmtree(folder, ignore_errors=True)


def _remove_if_empty(folder: Path, pid: int) -> None:
    """Remove a hidden sibling whose creator died before its marker was whole: only while it
    holds nothing, or nothing but an empty or cut-off marker (no data of anyone's)."""
    if _alive(pid, None):
        return
    try:
        entries = [e.name for e in folder.iterdir()]
        if entries == [MANIFEST]:
            marker = files.read_bounded(folder / MANIFEST, MAX_MANIFEST_BYTES, follow=False)
            if marker and FORMAT.encode() not in marker:
                return
            (folder / MANIFEST).unlink()
        folder.rmdir()  # fails unless empty
    except (OSError, files.ReadRefused):
        pass


def _rename(source: Path, target: Path, flags: int) -> bool:
    """renameat2(2) with RENAME_NOREPLACE or RENAME_EXCHANGE: atomic, or False where the OS or
    file system does not offer it. Raises OSError (e.g. EEXIST, ENOENT) as rename does."""
    try:
        function = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    function.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                         ctypes.c_uint]
    if function(_AT_FDCWD, os.fsencode(source), _AT_FDCWD, os.fsencode(target), flags) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(source))


def _move_into_place(work: Path, out: Path, shown: Path, force: bool) -> None:
    """Rename the finished `work` onto `out`: atomically, never over anything but an unchanged
    result folder (and that only with `force`), and checked after the swap, not only before,
    so that a folder that appears or changes meanwhile is put back, never deleted.

    On return `work` no longer exists; on an error it still holds the new result (or, if a
    folder that changed meanwhile could not be put back, the message says where it is).
    """
    for _ in range(_REPLACE_ATTEMPTS):
        if not os.path.lexists(out):
            try:
                if not _rename(work, out, _RENAME_NOREPLACE):
                    if os.path.lexists(out):
                        continue
                    os.rename(work, out)  # replaces at most an empty folder made meanwhile
                return
            except OSError as exc:
                if exc.errno in (errno.EEXIST, errno.ENOTEMPTY, errno.EISDIR, errno.ENOTDIR):
                    continue  # something appeared at `out` meanwhile: look again
                raise OutputError(f"{shown}: cannot create the output folder: "
                                  f"{exc.strerror}") from None
        if not force:
            raise OutputError(f"{shown}: appeared while this command was running; left it "
                              "alone")
        # No check before the swap: another run may be swapping `out` at this very moment.
        # What was swapped out sits at our own hidden name, where nobody else touches it, and
        # is checked there; a folder that is not an unchanged result goes straight back.
        ours = os.lstat(work).st_ino
        old = _swap_in(work, out)
        if old is None:
            continue  # `out` vanished or reappeared meanwhile: look again
        if _unchanged_result(old) is None:
            shutil.rmtree(old, ignore_errors=True)
            return
        _swap_back(old, out, ours, shown)
        raise OutputError(f"{shown}: changed while this command was running; left it alone")
    raise OutputError(f"{shown}: kept changing while this command was running (another run "
                      "into the same folder?); left it alone")


def _swap_in(work: Path, out: Path) -> Path | None:
    """Put `work` at `out`; returns where the folder that was at `out` is now (a hidden name
    of the sibling pattern), or None if `out` changed meanwhile and nothing was moved."""
    try:
        if _rename(work, out, _RENAME_EXCHANGE):
            return work  # one atomic step: the old folder now has the work folder's name
    except FileNotFoundError:
        return None
    old = Path(tempfile.mkdtemp(dir=out.parent, prefix=work.name[:work.name.rindex("-") + 1]))
    old.rmdir()  # a fresh name of the same pattern, for the old folder itself
    try:
        os.rename(out, old)
    except FileNotFoundError:
        return None
    try:
        os.rename(work, out)
    except OSError:
        os.rename(old, out)  # someone made `out` meanwhile: put the old folder back
        return None
    return old


def _swap_back(old: Path, out: Path, ours: int, shown: Path) -> None:
    """Undo `_swap_in` for a folder that turned out not to be ours to delete; afterwards
    `old` holds our new result again (inode `ours`), or the message says where theirs is."""
    try:
        if not _rename(old, out, _RENAME_EXCHANGE):
            if os.lstat(out).st_ino != ours:
                raise OSError(errno.EEXIST, "the folder changed again", str(out))
            os.rename(out, Path(f"{old}.new"))
            os.rename(old, out)
            os.rename(Path(f"{old}.new"), old)
    except OSError as exc:
        raise OutputError(f"{shown}: changed while this command was running and could not be "
                          f"put back ({exc.strerror}); it is now {old}") from None


def _new_work_folder(parent: Path, name: str) -> Path:
    """A fresh hidden sibling with this tool's "partial" marker inside.

    The marker is written in place with one small write, not through a temporary name: a run
    killed meanwhile leaves the folder empty or holding only the marker, both of which a later
    run may remove (they hold no data).
    """
    prefix = f".{_stem(name)}.{_PARTIAL}-{os.getpid()}-"
    work = Path(tempfile.mkdtemp(dir=parent, prefix=prefix))
    try:
        os.chmod(work, 0o777 & ~_umask())  # mkdtemp's 0700 would hide results from others
        marker = {"format": FORMAT, "state": _PARTIAL, "folder_inode": os.lstat(work).st_ino,
                  "pid": os.getpid(), "started": _start_time(os.getpid()), "target": name}
        fd = os.open(work / MANIFEST, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        try:
            data = dumps(marker).encode()
            if os.write(fd, data) != len(data):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        finally:
            os.close(fd)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return work


def _entries(folder: Path) -> list[str]:
    """Everything in a result folder but its manifest, as relative POSIX paths, sorted: files,
    and folders (such as dpp's paths/) by what they hold; an empty folder, a symlink or a
    special file is listed by its own name (and so matches no file of a manifest)."""
    found = []
    for entry in sorted(folder.iterdir()):
        if entry.name == MANIFEST and entry.parent == folder:
            continue
        if entry.is_dir() and not entry.is_symlink():
            inner = _entries(entry)
            found.extend(f"{entry.name}/{name}" for name in inner)
            if not inner:
                found.append(entry.name)
        else:
            found.append(entry.name)
    return found


def _write_manifest(work: Path) -> None:
    """The complete manifest: every file's size and SHA-256 (files in subfolders by their
    relative path, `paths/1-pi_d1.json`), and the folder's inode."""
    listing = {}
    for name in _entries(work):
        path = work / name
        if path.is_symlink() or not path.is_file():
            raise OutputError(f"{path}: a result folder holds only files and folders of files")
        listing[name] = {"size": os.lstat(path).st_size, "sha256": _sha256(path)}
    manifest = {"format": FORMAT, "state": "complete", "folder_inode": os.lstat(work).st_ino,
                "files": listing}
    write_atomic(work / MANIFEST, dumps(manifest))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _check_target(out: Path, force: bool, shown: Path, option: str = "--out") -> None:
    if not os.path.lexists(out):
        return
    if not force:
        raise OutputError(f"{shown}: already exists; choose another {option} or pass --force "
                          "to replace it")
    for _ in range(_REPLACE_ATTEMPTS):  # a concurrent run may swap `out` while it is read
        before = _inode(out)
        reason = _unchanged_result(out)
        if _inode(out) == before:
            break
    if reason is not None and os.path.lexists(out):
        raise _refusal(shown, reason)


def _inode(path: Path) -> int | None:
    try:
        return os.lstat(path).st_ino
    except OSError:
        return None


def _make_parents(parent: Path, shown: Path) -> list[Path]:
    """Create the missing folders above `out`; returns them, deepest first."""
    missing: list[Path] = []
    for folder in (parent, *parent.parents):
        if os.path.lexists(folder):
            if not folder.is_dir():
                raise OutputError(f"{shown}: {folder} is not a folder")
            break
        missing.append(folder)
    created: list[Path] = []
    for folder in reversed(missing):
        try:
            folder.mkdir()
        except FileExistsError:
            if folder.is_dir():
                continue  # made meanwhile by someone else (a concurrent run): fine
            _remove_empty(created[::-1])
            raise OutputError(f"{shown}: {folder} is not a folder") from None
        except OSError as exc:
            _remove_empty(created[::-1])
            raise OutputError(f"{shown}: cannot create the output folder: "
                              f"{exc.strerror}") from None
        created.append(folder)
    return created[::-1]


def _remove_empty(folders: list[Path]) -> None:
    """Remove the folders this command created, deepest first, if they are still empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            break


def resolve(out: str | Path) -> Path:
    """The absolute path of an output folder, as the operating system (and so the shell, `ls`,
    `rerun`) resolves it: symlinks in the folders above it are followed before any "..", so
    `link/../x` is the `x` beside the link's target. The folder itself is not followed: a
    symlink at `out` is something in the way, not a place to write."""
    path = Path(out)
    return Path(os.path.realpath(path.parent)) / path.name


def refuse_package_folder(out: str | Path) -> None:
    """Refuse an output folder inside the installed package (its shipped scenarios and
    code): a folder made there would change what the package lists and loads.

    Raises:
        OutputError: one line naming `out`.
    """
    package = Path(os.path.realpath(Path(__file__).parent))
    try:
        where = resolve(out)
    except OSError:
        return  # refused later, with the reason
    if where == package or package in where.parents:
        raise OutputError(f"{out}: inside the dubious-sim package ({package}); choose an "
                          "output folder outside it")


@contextlib.contextmanager
def output_folder(out: str | Path, *, force: bool = False,
                  option: str = "--out") -> Iterator[Path]:
    """Build a result folder completely in a hidden sibling, then move it into place.

    A run killed at any point leaves either the complete folder or nothing at `out` (or,
    with `force`, the previous result); the hidden sibling it was building is removed on any
    error, and by the next run into the same `out` if the process was killed. An existing
    `out` is refused unless `force`, and even then only an unchanged result folder is
    replaced: its manifest must be this tool's, written in that very folder, and list exactly
    its files with their sizes and SHA-256. The check is made again after the folder has been
    swapped out, so a folder that appeared or changed meanwhile is put back, not deleted.
    Folders created above `out` are removed on failure. A folder inside the package itself is
    refused.

    Args:
        out: the folder to make.
        force: replace an unchanged result folder at `out`.
        option: how the command names `out`, for the message when it exists ("--out", "DIR").

    Yields:
        The temporary folder to write into (it holds the manifest, which is rewritten last).

    Raises:
        OutputError: `out` cannot be used; one line naming it.
    """
    shown = Path(out)
    if str(shown) in (".", "..") or shown.name in ("", ".", ".."):
        raise OutputError(f"{shown}: expected the name of a folder to create, not '.', '..' or "
                          "a root")
    try:
        out = resolve(shown)
    except OSError as exc:  # a symlink loop above it, say
        raise OutputError(f"{shown}: cannot resolve the path: {exc.strerror}") from None
    refuse_package_folder(shown)
    if len(os.fsencode(out.name)) > _NAME_MAX:  # refused now, not at the rename after the work
        raise OutputError(f"{shown}: cannot create the output folder: File name too long (at "
                          f"most {_NAME_MAX} bytes)")
    _check_target(out, force, shown, option)
    parent = out.parent
    created = _make_parents(parent, shown)
    try:
        _remove_stale_siblings(parent, out.name)
        work = _new_work_folder(parent, out.name)
    except DubiousError as exc:
        _remove_empty(created)
        raise type(exc)(f"{shown}: cannot create the output folder: "
                        f"{str(exc).rsplit(': ', 1)[-1]}") from None
    except OSError as exc:
        _remove_empty(created)
        raise OutputError(f"{shown}: cannot create the output folder: {exc.strerror}") from None
    ours = os.lstat(work).st_ino
    try:
        try:
            yield work
            _write_manifest(work)
            _move_into_place(work, out, shown, force)
        except DubiousError as exc:  # name the user's folder, not the hidden one
            raise type(exc)(str(exc).replace(str(work), str(shown))) from None
        except OSError as exc:
            raise OutputError(f"{shown}: cannot write the output folder: {exc.strerror}") \
                from None
    except BaseException:
        with contextlib.suppress(OSError):
            if os.lstat(work).st_ino == ours:  # still our own folder, nobody else's
                shutil.rmtree(work, ignore_errors=True)
        _remove_empty(created)
        raise
