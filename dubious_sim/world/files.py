"""Reading files the user or another process could have put anywhere: the one bounded reader
of every file the tool reads (docs/formats.md section 6), and file names cut by bytes.

In the world layer, the lowest that reads files (scenario files), so that every layer above
can use it.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["ReadRefused", "name_head", "read_bounded"]


class ReadRefused(Exception):
    """`read_bounded` refused a file. The message is the reason, one phrase to follow the
    file's name ("is a folder", "not a regular file", "9000000 bytes; at most 8388608 (hard
    cap)"); `size` is set only when the file is too large: "9000000 bytes" or "more than
    8388608 bytes" (it grew while it was read)."""

    def __init__(self, reason: str, size: str | None = None) -> None:
        super().__init__(reason)
        self.size = size


def read_bounded(path: str | Path, limit: int, *, follow: bool = True) -> bytes:
    """The bytes of a regular file of at most `limit` bytes: the one reader of every file the
    tool reads (scenario and sweep files, waypoints, job records, markers, manifests).

    The file is opened without blocking (a FIFO there cannot hang the command), checked to be
    a regular file and sized after opening (`fstat`: what is read, not what a name pointed at
    a moment before), and read at most `limit` + 1 bytes (it may grow meanwhile).

    Args:
        path: the file.
        limit: the most bytes accepted.
        follow: follow a symlink at `path`; False refuses one (the tool's own files: a
            record, a marker, a manifest).

    Raises:
        ReadRefused: not a regular file, or larger than `limit`.
        OSError: the file cannot be opened or read (missing, no permission, a symlink with
            `follow` False: ELOOP).
    """
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    if not follow:
        flags |= os.O_NOFOLLOW
    fd = os.open(path, flags)
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise ReadRefused("is a folder")
        if not stat.S_ISREG(info.st_mode):
            raise ReadRefused("not a regular file")
        if info.st_size > limit:
            raise ReadRefused(f"{info.st_size} bytes; at most {limit} (hard cap)",
                              f"{info.st_size} bytes")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(limit + 1 - size, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    finally:
        os.close(fd)
    if size > limit:
        raise ReadRefused(f"more than {limit} bytes; at most {limit} (hard cap)",
                          f"more than {limit} bytes")
    return b"".join(chunks)


def name_head(name: str, limit: int) -> str:
    """The longest start of `name` whose UTF-8 encoding takes at most `limit` bytes, never
    splitting a character (file names are limited in bytes: NAME_MAX is 255 on Linux)."""
    encoded = name.encode("utf-8", "surrogateescape")
    if len(encoded) <= limit:
        return name
    return encoded[:limit].decode("utf-8", "ignore")
