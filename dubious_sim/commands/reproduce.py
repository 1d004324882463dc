"""`reproduce`: the paper's experiments and this tool's own, their tables and figures."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dubious_sim import background, folders, outputs
from dubious_sim.experiments import reproduction

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    pass

from dubious_sim.commands.common import ProgressCallback, report, title
from dubious_sim.commands.options import ReproduceOptions


@dataclass(frozen=True)
class ReproduceResult:
    """What `reproduce` made."""

    experiments: list[reproduction.Experiment]
    """Every paper scenario with its plans and scores."""
    claims: list[reproduction.Claim]
    """The paper's claims and whether they hold here."""
    world: list[reproduction.Experiment]
    """Every world scenario (obstacles, sensors) with its plans and scores."""
    world_claims: list[reproduction.Claim]
    """The world scenarios' claims and whether they hold."""
    methods: list[reproduction.Methods]
    """Every paper scenario planned by both planners, planned and executed."""
    method_claims: list[reproduction.Claim]
    """The direct planner's claims on the paper scenarios."""
    world_methods: list[reproduction.Methods]
    """Every world scenario planned by both planners."""
    world_method_claims: list[reproduction.Claim]
    """The direct planner's claims on the world scenarios."""
    moving: list[reproduction.LoopExperiment]
    """Every moving scenario run open and closed loop (docs/method.md section 10)."""
    moving_claims: list[reproduction.Claim]
    """The closed loop's claims and whether they hold."""
    transfer: list[reproduction.Transfer]
    """Every paper scenario's plans scored under every observer model (docs/method.md
    section 15)."""
    world_transfer: list[reproduction.Transfer]
    """The same for every world scenario."""
    robust: list[reproduction.RobustPlan]
    """Every paper scenario's direct plan made robust to several observer models."""
    robust_claims: list[reproduction.Claim]
    """Robust planning's claims and whether they hold."""
    out: Path
    """The output folder, as given."""
    files: tuple[Path, ...]
    """The files written, inside `out`."""
    teams: list[reproduction.TeamOutcome] = dataclasses.field(default_factory=list)
    """Every team scenario's plans, against the team and its members alone, scored against
    the team (docs/method.md section 18)."""
    team_claims: list[reproduction.Claim] = dataclasses.field(default_factory=list)
    """The teams' claims and whether they hold."""


def reproduce(options: ReproduceOptions = ReproduceOptions(), *,
              progress: ProgressCallback | None = None) -> ReproduceResult:
    """The paper's experiments (docs/method.md section 13): table.md, table.json, figures."""
    with background.interrupts_deferred():  # matplotlib only where figures are drawn
        from dubious_sim.review import figures

    out = Path(options.out)
    written: list[Path] = []
    with folders.output_folder(out, force=options.force) as work:
        def write(name: str, content: str | bytes) -> None:
            outputs.write_atomic(work / name, content)
            written.append(out / name)

        total = (3 * len(reproduction.SCENARIOS) + 2 * len(reproduction.WORLD_SCENARIOS)
                 + len(reproduction.MOVING_SCENARIOS)
                 + 4 * len(reproduction.TEAM_SCENARIOS))
        done = iter(range(total))

        def planning(name: str) -> None:
            report(progress, f"planning {name}", next(done), total)

        def both(name: str) -> None:
            report(progress, f"planning {name} with the direct planner, executing both plans",
                    next(done), total)

        experiments = reproduction.run(progress=planning)
        found = reproduction.claims(experiments)
        world = reproduction.run_world(progress=planning)
        world_found = reproduction.world_claims(world)
        methods = reproduction.run_methods(experiments, progress=both)
        method_found = reproduction.method_claims(methods, paper=True)
        world_methods = reproduction.run_methods(world, progress=both)
        world_method_found = reproduction.method_claims(world_methods, paper=False)
        moving = reproduction.run_moving(progress=planning)
        moving_found = reproduction.moving_claims(moving)
        transfer = reproduction.transfer(experiments, methods)
        world_transfer = reproduction.transfer(world, world_methods)

        def robust(name: str) -> None:
            report(progress, f"planning {name} robust to "
                   f"{', '.join(reproduction.ROBUST_MODELS)}", next(done), total)

        robust_plans = reproduction.run_robust(methods, progress=robust)
        robust_found = reproduction.robust_claims(robust_plans)

        def team(name: str) -> None:
            report(progress, f"planning {name}", next(done), total)

        team_rows = reproduction.run_teams(progress=team)
        team_found = reproduction.team_claims(team_rows)
        write("table.md", "\n".join([
            reproduction.table_markdown(experiments, found),
            reproduction.world_table_markdown(world, world_found),
            reproduction.methods_markdown(methods, method_found, title="Paper scenarios"),
            reproduction.methods_markdown(world_methods, world_method_found,
                                          title="World scenarios"),
            reproduction.moving_table_markdown(moving, moving_found),
            reproduction.transfer_markdown(transfer, title="paper scenarios"),
            reproduction.transfer_markdown(world_transfer, title="world scenarios"),
            reproduction.robust_markdown(robust_plans, robust_found),
            reproduction.teams_markdown(team_rows, team_found)]))
        table = reproduction.table_json(experiments, found)
        table["world"] = reproduction.world_table_json(world, world_found)
        table["methods"] = reproduction.methods_json(methods, method_found)
        table["world_methods"] = reproduction.methods_json(world_methods, world_method_found)
        table["moving"] = reproduction.moving_table_json(moving, moving_found)
        table["transfer"] = reproduction.transfer_json(transfer)
        table["world_transfer"] = reproduction.transfer_json(world_transfer)
        table["robust"] = reproduction.robust_json(robust_plans, robust_found)
        table["teams"] = reproduction.teams_json(team_rows, team_found)
        write("table.json", outputs.dumps(table))
        report(progress, "drawing figures")
        directs = {m.scenario.name: m.results["direct"].waypoints
                   for m in [*methods, *world_methods]}
        for e in [*experiments, *world]:
            dubious = e.evaluations["dubious"]
            parties = [*e.scenario.observers, *e.scenario.teams]
            beliefs = {o.name: dubious.beliefs[i] for i, o in enumerate(parties)}
            visible = {o.name: dubious.visible[i] for i, o in enumerate(parties)}
            steps = np.arange(e.scenario.planner.waypoints, dtype=float)
            paths = {k: p.waypoints for k, p in e.plans.items()} | {
                "direct": directs[e.scenario.name]}
            write(f"{e.scenario.name}.{options.figure_format}", figures.plan_figure(
                e.scenario, paths, beliefs, steps, title=title(e.scenario),
                time_label="waypoint step", file_format=options.figure_format, visible=visible))
        snap_id, _ = reproduction.OVER_OPTIMISATION
        snap = next(e for e in experiments if e.scenario.name == snap_id)
        result = snap.plans["dubious"].result
        assert result is not None
        write(f"over-optimisation.{options.figure_format}", figures.snapshot_figure(
            snap.scenario, result.snapshots, title=f"STOMP over-optimisation ({snap_id})",
            file_format=options.figure_format))
    return ReproduceResult(experiments=experiments, claims=found, world=world,
                           world_claims=world_found, methods=methods,
                           method_claims=method_found, world_methods=world_methods,
                           world_method_claims=world_method_found, moving=moving,
                           moving_claims=moving_found, transfer=transfer,
                           world_transfer=world_transfer, robust=robust_plans,
                           robust_claims=robust_found, out=out,
                           files=tuple(written), teams=team_rows, team_claims=team_found)
