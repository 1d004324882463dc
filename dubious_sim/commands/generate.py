"""`generate`: a suite of random, valid scenario files."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from dubious_sim import folders, outputs
from dubious_sim.experiments import generate as generation

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    pass

from dubious_sim.commands.common import ProgressCallback, report
from dubious_sim.commands.options import GenerateOptions


@dataclass(frozen=True)
class GenerateResult:
    """What `generate` made."""

    scenarios: tuple[generation.GeneratedScenario, ...]
    """The scenarios, in order."""
    out: Path
    """The output folder, as given."""
    files: tuple[Path, ...]
    """The scenario files written, inside `out`, one per scenario."""


def generate(out: str | Path, options: GenerateOptions, *,
             progress: ProgressCallback | None = None) -> GenerateResult:
    """Write a suite of generated scenarios into a new folder, one TOML file each
    (docs/method.md section 14): the same files for the same options."""
    settings = generation.SuiteSettings(
        count=options.count, seed=options.seed, goals=options.goals,
        observers=options.observers, obstacles=options.obstacles, sensors=options.sensors)
    out = Path(out)
    made = []
    with folders.output_folder(out, force=options.force) as work:
        for index in range(1, settings.count + 1):
            report(progress, "generating scenarios", index - 1, settings.count)
            found = generation.scenario(settings, index)
            outputs.write_atomic(work / f"{found.name}.toml", found.text)
            made.append(found)
    return GenerateResult(scenarios=tuple(made), out=out,
                          files=tuple(out / f"{g.name}.toml" for g in made))
