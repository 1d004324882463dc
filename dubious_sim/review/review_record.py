"""The Review record a recording is made from (what one run produced), and its checks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dubious_sim.review.palette import checked_array
from dubious_sim.world.scenario import Scenario


@dataclass(frozen=True)
class Review:
    """Everything one run shows in review: the scenario, the plans, the simulation, the beliefs."""

    scenario: Scenario
    """The scenario that was planned and simulated."""
    paths: dict[str, np.ndarray]
    """Label ("dubious", "straight", "max-legible", "max-decoy", ...) -> waypoints (N, 2), [m]."""
    snapshots: dict[int, np.ndarray]
    """STOMP iteration -> path of the DUBIOUS plan at that iteration (N, 2), [m]."""
    sim_time: np.ndarray
    """Simulation times (T,), strictly increasing, [s]."""
    reference: np.ndarray
    """ruckig reference position (T, 2), [m]."""
    executed: np.ndarray
    """MuJoCo executed position (T, 2), [m]."""
    beliefs: dict[str, np.ndarray]
    """Observer name -> live belief P(G_i) along the executed path (S, n_goals), at
    `belief_time`; all-0 rows before the observer first sees the robot (docs/method.md
    section 3)."""
    tracking_error: np.ndarray
    """||executed - reference|| (T,), [m] (recorded in mm)."""
    belief_time: np.ndarray | None = None
    """Times of the belief samples (S,), strictly increasing, [s]; None: `sim_time` (a long
    run with many observers and goals samples its beliefs more sparsely, to bound the file)."""
    replans: tuple[tuple[float, np.ndarray], ...] = ()
    """The closed loop's plans over simulation time: (time [s], the whole path from then on
    (N, 2) [m]), the initial plan at 0 first, then one per replan (docs/method.md section
    10); empty for an open loop."""
    stomp_costs: np.ndarray | None = None
    """The DUBIOUS plan's total cost sum_j F(j) before each STOMP update (I,), as STOMP traces it
    (`StompResult.costs`); entry k is the cost of the path after k updates, recorded at
    `stomp_iter` k beside the snapshots. None: no cost plot."""
    heading: np.ndarray | None = None
    """The diff-drive robot's executed heading (T,), [rad], drawn as an arrow
    `world/robot/heading` over sim_time; None: the point robot (no heading)."""

    def __post_init__(self) -> None:
        sc = self.scenario
        t = _finite(self.sim_time, "sim_time", (None,))
        if t.size and np.any(np.diff(t) <= 0):
            raise ValueError("Review.sim_time: expected strictly increasing times [s]")
        n_steps = t.shape[0]
        _finite(self.reference, "reference", (n_steps, 2))
        _finite(self.executed, "executed", (n_steps, 2))
        _finite(self.tracking_error, "tracking_error", (n_steps,))
        if self.heading is not None:
            _finite(self.heading, "heading", (n_steps,))
        for label, path in self.paths.items():
            _finite(path, f"paths[{label!r}]", (None, 2))
        for iteration, path in self.snapshots.items():
            if isinstance(iteration, bool) or not isinstance(iteration, int | np.integer):
                raise ValueError(f"Review.snapshots: key {iteration!r}: expected an int iteration")
            _finite(path, f"snapshots[{iteration}]", (None, 2))
        if self.stomp_costs is not None:
            _finite(self.stomp_costs, "stomp_costs", (None,))
        n_beliefs = n_steps
        if self.belief_time is not None:
            bt = _finite(self.belief_time, "belief_time", (None,))
            if bt.size and np.any(np.diff(bt) <= 0):
                raise ValueError("Review.belief_time: expected strictly increasing times [s]")
            n_beliefs = bt.shape[0]
        for k, (when, path) in enumerate(self.replans):
            if not (np.isfinite(when) and (k == 0 or when > self.replans[k - 1][0])):
                raise ValueError(f"Review.replans[{k}]: time {when!r}: expected finite, "
                                 "increasing times [s]")
            _finite(path, f"replans[{k}]", (None, 2))
        names = [o.name for o in sc.observers] + [t.name for t in sc.teams]
        for name, belief in self.beliefs.items():
            if name not in names:
                raise ValueError(f"Review.beliefs: unknown observer {name!r} "
                                 f"(observers: {', '.join(names)})")
            _finite(belief, f"beliefs[{name!r}]", (n_beliefs, len(sc.goals)))


def _finite(value: np.ndarray, field: str, shape: tuple[int | None, ...]) -> np.ndarray:
    return checked_array(value, f"Review.{field}", shape)
