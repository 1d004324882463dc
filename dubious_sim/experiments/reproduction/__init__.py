"""The paper's experiments (docs/method.md section 13), one module per group: the paper's
scenarios with Table 1 and its claims (`paper`); the world scenarios, obstacles and sensors
(`worlds`, docs/method.md section 9); both planners, DUBIOUS and the direct one, side by side,
planned and executed (`methods`, section 8); the moving observers' open and closed loops
(`moving`, section 10); the plans under other observer models, and plans robust to several
(`models`, section 15); teams of observers who pool what they saw (`teams`, section 18).
What they share is in `common`. The names below are the groups' public ones, so
`reproduction.run_world` and `reproduction.worlds.run_world` are the same."""

from dubious_sim.experiments.reproduction.common import (
    MARK,
    Claim,
    Experiment,
    below,
    claims_markdown,
)
from dubious_sim.experiments.reproduction.methods import (
    DIRECT_GAIN,
    EXECUTION_TOLERANCE,
    METHODS,
    MethodResult,
    Methods,
    _existing,
    best_existing,
    method_claims,
    methods_json,
    methods_markdown,
    methods_rows,
    run_methods,
)
from dubious_sim.experiments.reproduction.models import (
    ROBUST_MODELS,
    TRANSFER_MODELS,
    RobustPlan,
    Transfer,
    robust_claims,
    robust_json,
    robust_markdown,
    run_robust,
    transfer,
    transfer_json,
    transfer_markdown,
)
from dubious_sim.experiments.reproduction.moving import (
    LOOPS,
    MOVING_SCENARIOS,
    REPLAN_PERIOD,
    LoopExperiment,
    LoopRun,
    moving_claims,
    moving_rows,
    moving_table_json,
    moving_table_markdown,
    run_moving,
)
from dubious_sim.experiments.reproduction.paper import (
    LABELS,
    OVER_OPTIMISATION,
    PAPER_TABLE,
    SCENARIOS,
    claims,
    rows,
    run,
    table_json,
    table_markdown,
)
from dubious_sim.experiments.reproduction.teams import (
    TEAM_SCENARIOS,
    TeamOutcome,
    run_teams,
    team_claims,
    teams_json,
    teams_markdown,
)
from dubious_sim.experiments.reproduction.worlds import (
    WORLD_LABELS,
    WORLD_SCENARIOS,
    run_world,
    world_claims,
    world_rows,
    world_table_json,
    world_table_markdown,
)

__all__ = [
    "DIRECT_GAIN", "EXECUTION_TOLERANCE", "LABELS", "LOOPS", "MARK", "METHODS",
    "MOVING_SCENARIOS", "OVER_OPTIMISATION", "PAPER_TABLE", "REPLAN_PERIOD", "ROBUST_MODELS",
    "SCENARIOS", "TEAM_SCENARIOS", "TRANSFER_MODELS", "WORLD_LABELS", "WORLD_SCENARIOS",
    "Claim", "Experiment", "LoopExperiment", "LoopRun", "MethodResult", "Methods",
    "RobustPlan", "TeamOutcome", "Transfer",
    "_existing", "below", "best_existing", "claims", "claims_markdown", "method_claims",
    "methods_json", "methods_markdown", "methods_rows", "moving_claims", "moving_rows",
    "moving_table_json", "moving_table_markdown", "robust_claims", "robust_json",
    "robust_markdown", "rows", "run", "run_methods", "run_moving", "run_robust", "run_teams",
    "run_world", "table_json", "table_markdown", "team_claims", "teams_json", "teams_markdown",
    "transfer", "transfer_json", "transfer_markdown",
    "world_claims", "world_rows", "world_table_json", "world_table_markdown",
]
