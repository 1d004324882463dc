"""The Python API: every job of the command line as one call, with typed options and results.

Typed options in, typed results out, progress through a callback; nothing is printed here
(`cli` prints). Each command lives in its own module of `dubious_sim.commands`; this module is
their one public face. For example, the main job on a shipped scenario:

    from dubious_sim import pipeline
    result = pipeline.run("fig4-decoy", pipeline.RunOptions(out="runs/mine", iterations=300))
    print(result.record.objective, result.tracking.max_error_m, result.files)
"""

from dubious_sim import outputs
from dubious_sim.commands.bench import BENCH_STAGES, bench, bench_stage
from dubious_sim.commands.common import (
    MAX_PLAN_WORK,
    MAX_REVIEW_VALUES,
    SNAPSHOT_COUNT,
    STOMP_EVENTS,
    Progress,
    ProgressCallback,
    check_work,
    default_out,
    load,
    plan_work,
    prepared,
    review_steps,
    title,
)
from dubious_sim.commands.convert import ConvertResult, convert
from dubious_sim.commands.dpp import DPP_FILES, DppOptions, DppResult, dpp
from dubious_sim.commands.evaluate import EvaluateResult, evaluate
from dubious_sim.commands.generate import GenerateResult, generate
from dubious_sim.commands.options import (
    LIVE_SPAWN,
    GenerateOptions,
    PlanOptions,
    ReproduceOptions,
    RunOptions,
    SweepOptions,
)
from dubious_sim.commands.plan import PlanResult, plan
from dubious_sim.commands.reproduce import ReproduceResult, reproduce
from dubious_sim.commands.run import FIGURE_STRIDE, RUN_FILES, RunResult, run, run_files
from dubious_sim.commands.scenarios import shipped, shipped_text
from dubious_sim.commands.sweep import SWEEP_FILES, SweepResult, sweep
from dubious_sim.commands.video import VideoResult, video
from dubious_sim.planning import planner

__all__ = [
    "BENCH_STAGES", "DPP_FILES", "FIGURE_STRIDE", "LIVE_SPAWN", "MAX_PLAN_WORK",
    "MAX_REVIEW_VALUES", "RUN_FILES", "SNAPSHOT_COUNT", "STOMP_EVENTS", "SWEEP_FILES",
    "ConvertResult", "DppOptions", "DppResult", "EvaluateResult", "GenerateOptions",
    "GenerateResult", "PlanOptions", "PlanResult", "Progress", "ProgressCallback",
    "ReproduceOptions", "ReproduceResult", "RunOptions", "RunResult", "SweepOptions",
    "SweepResult", "bench", "bench_stage", "check_work", "convert", "default_out", "dpp",
    "evaluate", "generate", "load", "outputs", "plan", "plan_work", "planner", "prepared",
    "reproduce", "review_steps", "run", "run_files", "shipped", "shipped_text", "sweep", "title",
]
__all__ += ["VideoResult", "video"]

from dubious_sim.commands.episodes import EPISODES_FILES, episodes  # noqa: E402

__all__ += ["EPISODES_FILES", "episodes"]
