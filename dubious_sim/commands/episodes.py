"""`episodes`: repeated episodes against a learning observer (docs/method.md section 19,
docs/formats.md "Episodes folder")."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from dubious_sim import folders
from dubious_sim.commands.common import MAX_PLAN_WORK, ProgressCallback, label, load, report
from dubious_sim.errors import InputError
from dubious_sim.experiments import episodes as episodes_
from dubious_sim.experiments import episodes_files
from dubious_sim.planning import registry
from dubious_sim.world.scenario import Scenario

EPISODES_FILES = ("episodes.csv", "accuracy.png", "summary.md")
"""What an episodes folder holds."""


@dataclass(frozen=True)
class EpisodesResult:
    """What `episodes` made."""

    outcomes: tuple[episodes_.Outcome, ...]
    """One per policy, in the order asked."""
    plans: int
    """Plans made (each reused over the episodes)."""
    out: Path
    """The output folder, as given."""


def episodes(source: str | Path | Scenario, out: str | Path, *, episodes: int,
             observer: str = "learning", policy: str = "fixed", seed: int = 0,
             force: bool = False, progress: ProgressCallback | None = None) -> EpisodesResult:
    """`episodes` episodes of each policy in `policy` ("fixed", "mixed", "fixed,mixed");
    writes `out`/episodes.csv, accuracy.png, summary.md.

    Everything is checked before the folder is made and any planning starts.

    Raises:
        ScenarioError: a bad scenario.
        InputError: episodes outside 1..10000, an unknown observer kind or policy, no
            negative-motive observer, or planning over the work cap.
        OutputError: `out` cannot be used.
    """
    episodes_.check(episodes, observer)
    policies = episodes_.policies_of(policy)
    s = load(source)
    name = label(source)
    learner = episodes_.learner_index(s, name)
    choices = episodes_.plan_choices(s, policies)
    count = sum(len(c) for c in choices.values())
    work = registry.planner_for(s.planner.method).work(s, shown=False)[0] * count
    if work > MAX_PLAN_WORK:
        raise InputError(f"{name}: {count} plans of planner work {work:.3g} exceed the hard "
                         f"cap {MAX_PLAN_WORK:.0e}; lower planner.iterations, "
                         "planner.rollouts or planner.waypoints")

    def tell(text: str, done: int, total: int) -> None:
        report(progress, text, done, total)

    with folders.output_folder(out, force=force) as work_dir:
        seen = episodes_.seen_plans(s, choices, learner, progress=tell)
        outcomes = tuple(episodes_.run(s, seen, p, episodes, seed, progress=tell)
                         for p in policies)
        from dubious_sim.review import figures  # matplotlib only when drawing
        figure = figures.accuracy_figure({o.policy: o.correct for o in outcomes},
                                         title=f"{s.name}: {s.observers[learner].name} "
                                               "learning over episodes")
        episodes_files.write(work_dir, s.name, s.observers[learner].name, seed, outcomes,
                             figure)
    return EpisodesResult(outcomes=outcomes, plans=count, out=Path(out))
