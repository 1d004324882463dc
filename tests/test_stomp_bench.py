"""The STOMP benchmark runs and reports every figure (its numbers are not checked: timings)."""

from __future__ import annotations

import dataclasses

import pytest

from dubious_sim.experiments import stomp_bench
from dubious_sim.world import scenario_file


def test_bench_reports_plan_overhead_normals_and_replans():
    s = scenario_file.load("fig4-decoy")
    s = dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=20))
    report = stomp_bench.run(s, repeats=1, fixed=(3,))
    assert report["iterations"] == 20 and set(report["replans"]) == {3}
    times = [report[k] for k in ("plan_s", "cost_call_s", "overhead_per_iteration_s",
                                 "normals_per_iteration_s")]
    times += list(report["replans"][3].values())
    assert all(t > 0.0 for t in times)
    text = stomp_bench.format_report(report)
    assert "STOMP overhead" in text and "warm replan, fixed 3" in text


@pytest.mark.slow
def test_the_loop_bench_times_the_closed_loops_own_replans() -> None:
    from dubious_sim.experiments import loop_bench

    assert "patrol-guard" in loop_bench.moving_scenarios()
    r = loop_bench.run(ids=("ally-alongside",))
    one = r["scenarios"]["ally-alongside"]
    assert one["replans"] == 13 and 0 < one["median_ms"] <= one["max_ms"]
    assert one["cpu_median_ms"] > 0
    assert "ally-alongside" in loop_bench.format_report(r)
