"""`glob.iglob(pattern, recursive=True)` with a bound on the walk itself.

glob's walk has no bound: a pattern with few matches (`/**/*.toml`) lists the whole file system
before its caller sees a match. This walker follows glob's rules (`*`, `?`, `[...]` per path
component through fnmatch, `**` for zero or more folders, names starting with `.` matched only
by a component that starts with `.`, a pattern ending in `/` matching folders only) and counts
every directory entry it lists; past the limit it raises `TooManyEntries`, however few matches
it found. One difference, on purpose: `**` does not descend into a symbolic link to a folder
(it still matches the link itself), where Python 3.11's glob follows it, loops included.
"""

from __future__ import annotations

import fnmatch
import os
import re
from collections.abc import Iterator

MAX_VISITED = 100_000
"""Most directory entries one pattern's walk may list (hard cap)."""

_MAGIC = re.compile(r"[*?[]")


def has_magic(text: str) -> bool:
    """Whether `text` is a pattern (holds `*`, `?` or `[`), as glob decides."""
    return _MAGIC.search(text) is not None


class TooManyEntries(Exception):
    """The walk listed more directory entries than its limit."""

    def __init__(self, limit: int) -> None:
        super().__init__(f"more than {limit} directory entries visited")
        self.limit = limit


class _Budget:
    """The entries the walk may still list."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.left = limit

    def spend(self) -> None:
        self.left -= 1
        if self.left < 0:
            raise TooManyEntries(self.limit)


def iglob(pattern: str, limit: int | None = None) -> Iterator[str]:
    """The paths `glob.iglob(pattern, recursive=True)` yields, in its order, lazily.

    Args:
        pattern: a path pattern, absolute or relative to the current folder.
        limit: most directory entries to list; `MAX_VISITED` if None.

    Raises:
        TooManyEntries: while iterating, once the walk lists more than `limit` entries.
    """
    budget = _Budget(MAX_VISITED if limit is None else limit)
    found = _iglob(pattern, False, budget)
    if not pattern or pattern[:2] == "**":
        first = next(found, None)  # glob skips the empty string `**` yields first
        if first:
            yield first
    yield from found


def _iglob(pathname: str, dironly: bool, budget: _Budget) -> Iterator[str]:
    dirname, basename = os.path.split(pathname)
    if not has_magic(pathname):
        if basename:
            if os.path.lexists(pathname):
                yield pathname
        elif os.path.isdir(dirname):  # a pattern ending with a slash: folders only
            yield pathname
        return
    if not dirname:
        in_dir = _glob2 if basename == "**" else _glob1
        yield from in_dir("", basename, dironly, budget)
        return
    dirs: Iterator[str] | list[str] = (
        _iglob(dirname, True, budget) if dirname != pathname and has_magic(dirname)
        else [dirname])
    in_dir = (_glob2 if basename == "**" else _glob1) if has_magic(basename) else _glob0
    for folder in dirs:
        for name in in_dir(folder, basename, dironly, budget):
            yield os.path.join(folder, name)


def _glob1(dirname: str, pattern: str, dironly: bool, budget: _Budget) -> list[str]:
    names = [name for name, _ in _listdir(dirname, dironly, budget)]
    if not _hidden(pattern):
        names = [x for x in names if not _hidden(x)]
    return fnmatch.filter(names, pattern)


def _glob0(dirname: str, basename: str, dironly: bool, budget: _Budget) -> list[str]:
    if basename:
        if os.path.lexists(os.path.join(dirname, basename)):
            return [basename]
    elif os.path.isdir(dirname):
        return [basename]
    return []


def _glob2(dirname: str, pattern: str, dironly: bool, budget: _Budget) -> Iterator[str]:
    yield ""
    yield from _rlistdir(dirname, dironly, budget)


def _listdir(dirname: str, dironly: bool, budget: _Budget) -> list[tuple[str, bool]]:
    """(name, is a folder and not a link to one) of each entry of `dirname` (each counted),
    folders only if `dironly` (links to folders included, as glob does); [] if unreadable."""
    found = []
    try:
        with os.scandir(dirname or os.curdir) as entries:
            for entry in entries:
                budget.spend()
                try:
                    if not dironly or entry.is_dir():
                        found.append((entry.name, entry.is_dir(follow_symlinks=False)))
                except OSError:
                    pass
    except OSError:
        return []
    return found


def _rlistdir(dirname: str, dironly: bool, budget: _Budget) -> Iterator[str]:
    """Every path under `dirname`, relative to it, hidden names and links to folders not
    entered."""
    for name, folder in _listdir(dirname, dironly, budget):
        if not _hidden(name):
            yield name
            if folder:
                path = os.path.join(dirname, name) if dirname else name
                for inner in _rlistdir(path, dironly, budget):
                    yield os.path.join(name, inner)


def _hidden(name: str) -> bool:
    return name[:1] == "."
