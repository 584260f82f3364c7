"""The reward of paper section III / DESIGN.md section 5, for a whole batch at once.

Per step, with ``s`` the DFA state before and ``s'`` after reading the step's valuation:

* ``s'`` dead (no accepting state reachable): ``-1`` and the episode terminates (a violation);
* else, the horizon's last step: ``+1`` if ``s'`` is accepting else ``-1`` (the episode ends;
  success iff accepting here);
* else ``s'`` accepting: ``+1`` (the episode goes on: acceptance is not "sticky", a later step may
  leave the accepting states);
* else ``s' != s``: ``+0.1``;
* else (staying in a non-accepting state): ``0.1 * decay**c``, ``c`` = the number of consecutive
  steps already spent in ``s`` (the step that entered it counts; 0 for the initial state at reset).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PROGRESS = 0.1


@dataclass(frozen=True)
class StepOutcome:
    reward: np.ndarray  # float32 (N,)
    terminated: np.ndarray  # bool (N,)
    violation: np.ndarray  # bool (N,)
    success: np.ndarray  # bool (N,), meaningful where terminated
    stay: np.ndarray  # int64 (N,), the new consecutive-steps counter


def step_outcome(
    prev: np.ndarray, new: np.ndarray, accepting: np.ndarray, dead: np.ndarray,
    t: np.ndarray, stay: np.ndarray, horizon: int, decay_powers: np.ndarray,
) -> StepOutcome:
    """Rewards and termination for a batch; ``t`` is the step number just taken (1-based)."""
    last = t >= horizon
    changed = new != prev
    decayed = PROGRESS * decay_powers[np.minimum(stay, len(decay_powers) - 1)]
    shaped = np.where(changed, PROGRESS, decayed)
    reward = np.where(accepting, 1.0, shaped)
    reward = np.where(last, np.where(accepting, 1.0, -1.0), reward)
    reward = np.where(dead, -1.0, reward).astype(np.float32)
    return StepOutcome(
        reward=reward,
        terminated=dead | last,
        violation=dead,
        success=last & accepting,
        stay=np.where(changed, 1, stay + 1),
    )


def decay_table(decay: float, horizon: int) -> np.ndarray:
    """``decay**c`` for ``c = 0..horizon+1`` (a lookup instead of a power per step)."""
    return np.power(float(decay), np.arange(horizon + 2, dtype=np.float64))
