"""The objectives J, J_decoy and J_ambiguous of paths, from their scores (docs/method.md
section 4), and which one each strategy asks for.

Higher is better. Each is the mixed-motive sum of paper eq. 6 with a different score for the
negative observers:

    J            = sum_{M_o >= 0} M_o legibility_o + sum_{M_o < 0} |M_o| illegibility_o
    J_decoy      = sum_{M_o >= 0} M_o legibility_o + sum_{M_o < 0} |M_o| illeg_decoy_o
    J_ambiguous  = sum_{M_o >= 0} M_o legibility_o + sum_{M_o < 0} |M_o| illeg_ambiguous_o
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

OBJECTIVE_OF_STRATEGY = {"decoy": "J_decoy", "ambiguous": "J_ambiguous", "auto": "J"}
"""The objective a plan of each strategy is judged by (docs/method.md section 8)."""


@dataclass(frozen=True)
class Objectives:
    """The three objectives of paths, each shape (...) (docs/method.md section 4)."""

    J: np.ndarray
    """MMLO objective, paper eq. 6: negative observers count by illegibility."""
    J_decoy: np.ndarray | None
    """Negative observers count by illeg_decoy (belief in the decoy goal); None when a
    negative observer has no decoy goal to be deceived towards."""
    J_ambiguous: np.ndarray
    """Negative observers count by illeg_ambiguous (no goal stands out)."""

    def of_strategy(self, strategy: str) -> np.ndarray:
        """The objective `strategy` ("decoy", "ambiguous" or "auto") is judged by."""
        try:
            value = getattr(self, OBJECTIVE_OF_STRATEGY[strategy])
        except KeyError:
            raise ValueError(f"strategy = {strategy!r}: expected one of "
                             f"{', '.join(OBJECTIVE_OF_STRATEGY)}") from None
        if value is None:
            raise ValueError("J_decoy is undefined: a negative observer but no decoy goal")
        return value

    def to_json(self, index: tuple[int, ...] = ()) -> dict[str, float | None]:
        """{"J", "J_decoy", "J_ambiguous"} of one path (`index` into a batch), as floats."""
        return {name: None if value is None else float(value[index])
                for name, value in (("J", self.J), ("J_decoy", self.J_decoy),
                                    ("J_ambiguous", self.J_ambiguous))}


def mmlo(motives: np.ndarray, positive: np.ndarray, negative: np.ndarray) -> np.ndarray:
    """sum_{M_o >= 0} M_o positive_o + sum_{M_o < 0} |M_o| negative_o (paper eq. 6).

    Args:
        motives: M_o, shape (O,).
        positive: the score counted for positive observers, shape (O, ...).
        negative: the score counted for negative observers, shape (O, ...).

    Returns:
        Shape (...).
    """
    m = np.asarray(motives, dtype=float).reshape((-1,) + (1,) * (positive.ndim - 1))
    return np.where(m >= 0, m * positive, -m * negative).sum(axis=0)


def objectives(motives: np.ndarray, legibility: np.ndarray, illeg_decoy: np.ndarray | None,
               illeg_ambiguous: np.ndarray) -> Objectives:
    """J, J_decoy and J_ambiguous from per-observer scores.

    Args:
        motives: M_o, shape (O,).
        legibility: shape (O, ...).
        illeg_decoy: shape (O, ...), or None without a decoy goal.
        illeg_ambiguous: shape (O, ...).
    """
    motives = np.asarray(motives, dtype=float)
    if illeg_decoy is None:
        # Without a decoy only positive observers can be scored by J_decoy; their term is the
        # same in every objective.
        decoy = None if (motives < 0).any() else mmlo(motives, legibility, legibility)
    else:
        decoy = mmlo(motives, legibility, illeg_decoy)
    return Objectives(J=mmlo(motives, legibility, 1.0 - legibility), J_decoy=decoy,
                      J_ambiguous=mmlo(motives, legibility, illeg_ambiguous))
