"""One error hierarchy: what the command line turns into one line and an exit status."""

from __future__ import annotations


class DubiousError(Exception):
    """Base of every error this package raises on purpose.

    The message is one line that names the file or field, the value and what was expected.
    The command line prints it and exits with `exit_status`.
    """

    exit_status = 2


class ScenarioError(DubiousError):
    """A scenario file is unreadable, malformed or inconsistent (docs/formats.md section 5)."""


class InputError(DubiousError):
    """A waypoints file, command-line value or other user input is invalid (docs/formats.md
    section 5)."""


class OutputError(DubiousError):
    """An output location cannot be used (exists and would be overwritten, not writable)."""


class TimingError(DubiousError):
    """ruckig could not time a segment; the message names the segment."""

    exit_status = 1


class SimulationError(DubiousError):
    """MuJoCo reported a warning or diverged while tracking."""

    exit_status = 1


class WorkerLostError(DubiousError):
    """A sweep's worker died (killed, out of memory) before its job finished: the finished
    jobs are kept and `--resume` runs the rest (docs/formats.md section 5)."""

    exit_status = 3
