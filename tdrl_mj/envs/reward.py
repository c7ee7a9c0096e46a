"""The task's reward, named term by term (thesis §4.1): one definition for every backend.

Gymnasium envs return the terms in `info["reward_terms"]`; a test checks they sum to the
reward exactly (they are chosen as binary-exact sums: 1.0 + (-0.01) is what both paths add).
"""

from __future__ import annotations

GOLD_REWARD = 1.0
"""Paid once, on the successful grab (absorbing)."""
STEP_PENALTY = -0.01
"""Paid for every primitive, the successful grab included."""


def reward_terms(grabbed: bool) -> dict[str, float]:
    """The named terms of one primitive's reward."""
    return {"step_penalty": STEP_PENALTY, "gold": GOLD_REWARD if grabbed else 0.0}


def reward(grabbed: bool) -> float:
    """Sum of `reward_terms` in their fixed order."""
    total = 0.0
    for value in reward_terms(grabbed).values():
        total += value
    return total
