"""`generate`: a suite of random, valid scenario files."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from dubious_sim import folders, outputs
from dubious_sim.experiments import generate as generation

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    pass

from dubious_sim.commands.common import Progress, ProgressCallback
from dubious_sim.commands.options import GenerateOptions


@dataclass(frozen=True)
class GenerateResult:
    """What `generate` made."""

    names: tuple[str, ...]
    """The scenarios' names, in order (the files hold the scenarios: a suite of 10 000 at the
    maxima kept in memory took about 1 GB)."""
    out: Path
    """The output folder, as given."""
    files: tuple[Path, ...]
    """The scenario files written, inside `out`, one per scenario."""


def generate(out: str | Path, options: GenerateOptions, *,
             progress: ProgressCallback | None = None) -> GenerateResult:
    """Write a suite of generated scenarios into a new folder, one TOML file each
    (docs/method.md section 14): the same files for the same options.

    With `force`, a folder without a manifest that holds exactly these files, byte for byte,
    and nothing else (a suite kept in a repository, as cloned) is left as it is: it already is
    the result. Progress reports the scenarios made and the time left (a suite at its maxima
    takes many minutes)."""
    settings = generation.SuiteSettings(
        count=options.count, seed=options.seed, goals=options.goals,
        observers=options.observers, obstacles=options.obstacles, sensors=options.sensors)
    out = Path(out)
    folders.refuse_package_folder(out)
    if options.force:
        try:
            same = generation.existing_suite(folders.resolve(out), settings)
        except OSError:  # a symlink loop above it, say: output_folder says so
            same = None
        if same is not None:
            return GenerateResult(names=tuple(same), out=out,
                                  files=tuple(out / f"{name}.toml" for name in same))
    made = []
    stage, began = "generating scenarios", time.perf_counter()
    with folders.output_folder(out, force=options.force, option="DIR") as work:
        for index in range(1, settings.count + 1):
            eta = None if index == 1 else \
                (time.perf_counter() - began) / (index - 1) * (settings.count - index + 1)
            if progress is not None:
                progress(Progress(stage, index - 1, settings.count, eta_s=eta))
            found = generation.scenario(settings, index)
            outputs.write_atomic(work / f"{found.name}.toml", found.text)
            made.append(found.name)  # the name only: the scenario is in its file
    return GenerateResult(names=tuple(made), out=out,
                          files=tuple(out / f"{name}.toml" for name in made))
