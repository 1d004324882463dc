"""`convert`: another format's scenario as a scenario TOML file (docs/formats.md sections 9,
10)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from dubious_sim import folders, outputs
from dubious_sim.errors import OutputError
from dubious_sim.world import foreign
from dubious_sim.world.scenario import Scenario


@dataclass(frozen=True)
class ConvertResult:
    """What `convert` wrote."""

    scenario: Scenario
    """The scenario, as the TOML reader reads the file written."""
    out: Path
    """The file written."""


def convert(source: str | Path, out: str | Path, *, problem: str | None = None,
            force: bool = False) -> ConvertResult:
    """Write the scenario file of an authors' exp_*.json, or of a .map with `problem`
    (`FILE.GR:K`), to `out`, atomically; an existing `out` only with `force`.

    Raises:
        ScenarioError: the source is bad (one line naming the file, the field or line).
        OutputError: `out` exists (without `force`), is a folder or cannot be written.
    """
    found = foreign.convert(source, problem=problem)
    out = Path(out)
    folders.refuse_package_folder(out)  # a scenario written there would be listed as shipped
    sources = [Path(source)] + ([] if problem is None else [Path(problem.rpartition(":")[0])])
    try:  # a folder above it unsearchable, a symlink loop, a name too long: said in one line
        if any(out.resolve() == Path(f).resolve() for f in sources):
            raise OutputError(f"{out}: is the file being converted; choose another --out")
        if out.is_dir():
            raise OutputError(f"{out}: is a folder; expected the name of a scenario file to "
                              "write")
        if (out.exists() or out.is_symlink()) and not force:
            raise OutputError(f"{out}: already exists; choose another --out or pass --force to "
                              "replace it")
    except OSError as exc:
        raise OutputError(f"{out}: cannot write: {exc.strerror or exc}") from None
    except RuntimeError:  # Path.resolve on a symlink loop
        raise OutputError(f"{out}: cannot write: a symlink loop in its path") from None
    outputs.write_atomic(out, found.text)
    return ConvertResult(scenario=found.scenario, out=out)
