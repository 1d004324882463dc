"""Wiring and seeding only: each command of the CLI as a function over the stage modules."""

from __future__ import annotations

import argparse
import sys

from dubious_sim import outputs, scenario, scores


def dispatch(args: argparse.Namespace) -> int:
    """Run the parsed command; returns the exit status."""
    return COMMANDS[args.command](args)


def list_scenarios(args: argparse.Namespace) -> int:
    for scenario_id in scenario.shipped_ids():
        s = scenario.load(scenario_id)
        print(f"{scenario_id:18s} {s.description}")
    return 0


def validate(args: argparse.Namespace) -> int:
    s = scenario.load(args.scenario)
    print(f"{args.scenario}: ok ({len(s.goals)} goals, {len(s.observers)} observers, "
          f"strategy {s.strategy})")
    return 0


def evaluate(args: argparse.Namespace) -> int:
    s = scenario.load(args.scenario)
    path = outputs.read_waypoints(args.waypoints, s)
    report = {"scenario": s.name, **outputs.metrics(s, scores.evaluate(s, path))}
    sys.stdout.write(outputs.dumps(report))
    return 0


COMMANDS = {
    "scenarios": list_scenarios,
    "validate": validate,
    "evaluate": evaluate,
}
