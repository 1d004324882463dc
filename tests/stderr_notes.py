"""stderr without the one-line notes `plan` and `run` print about a plan (docs/method.md
section 8: its objective below the straight path's or a baseline's): what is left must be
empty for a run that went well."""

from __future__ import annotations

import re

NOTE = re.compile(r"^[^\n]*: note: [^\n]*\(plan\.json: (comparison|direct)\)$")


def without_notes(err: str) -> str:
    """`err` with every note line removed (each note is one whole line)."""
    return "".join(line for line in err.splitlines(keepends=True)
                   if not NOTE.match(line.rstrip("\n")))
