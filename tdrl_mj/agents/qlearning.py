"""Flat Watkins Q(λ) on cells: the thesis's baseline, and the action level TDRL reuses.

Three layers, each reusable on its own:

- `boltzmann_choice`: softmax exploration that subtracts the maximum before exponentiating,
  so Q values of any magnitude (even ±1e300) give finite probabilities;
- `QLambdaTable`: one Q table with Watkins's eligibility traces — replacing traces, a cut on
  every non-greedy action, where a tie for the maximum counts as greedy (docs/ALGORITHM.md,
  the action level). TDRL keeps one per subgoal instance;
- `QLambdaAgent`: the `Agent` that drives one table over the cells of a world.

The order of operations per primitive follows Sutton & Barto (1998, Fig. 7.14) with one
difference that the interface forces and the tests pin down: the next action a' is chosen
*after* the update of (s, a), from the updated table, and only then do the traces decay (a'
greedy) or get cut (a' exploratory). The update itself is the textbook one::

    δ = r + γ · max_b Q(s', b) − Q(s, a)        (δ = r − Q(s, a) when s' is terminal)
    e(s, a) = 1                                  (replacing trace)
    Q += α · δ · e                               (over the active traces only)
    e *= γλ  if a' is greedy  else  e = 0

Speed: only (state, action) pairs with a nonzero trace are touched — their flat indices and
trace values live in two preallocated numpy arrays (at most S·A long), so a step costs a few
vectorised operations over the active set, never a sweep of the full table. A full-table
reference in `tests/test_qlearning.py` is equal to this bitwise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from tdrl_mj.agents.base import Observation, TaskInfo


# --------------------------------------------------------------------------- config
@dataclass(frozen=True)
class QLambdaConfig:
    """Hyperparameters of Watkins Q(λ) with Boltzmann exploration (shared by every method).

    α, λ and the decay were measured on generated 17×17 tasks of the training families M1–M8
    (192–384 paired runs per setting, `make_tasks("M1-M8", n, base_seed=7)`, Q = 0 at the
    start, 50 and 100 episodes):

    ================================  =========  =============  ===============
    α, λ, T0 → T_min (decay 0.8)       1st ratio  near-opt runs  prims to near-opt
                                       (median)   (50 / 100 ep)  (median)
    ================================  =========  =============  ===============
    0.7, 0.3, 0.01 → 0                 93         0.87 / 0.89    11.7k
    0.7, 0.3, 0.01 → 0.001             93         0.80 / 0.82    12.4k
    1.0, 0.3, 0.01 → 0                 74         0.76 / —        9.8k
    0.7, 0.3, 0.05 → 0.002             112        0.79 / 0.86    18.2k
    0.5, 0.9, 0.05 → 0.002             169        — / 0.62       22.2k
    0.9, 0.0, 0.05 → 0.002             123        0.34 / 0.92    19.3k (100 ep)
    0.7, 0.3, 0 (pure greedy)          61         — / 0.91        8.5k
    ================================  =========  =============  ===============

    What the numbers say: Q = 0 under a −0.01 step penalty is optimistic about untried
    actions, so the agent explores systematically even when greedy, and Boltzmann noise on
    top mostly costs steps — the lower T0, the cheaper the first episode. Long traces
    (λ ≥ 0.8) credit the whole meandering first path and lock about 40 % of the runs into a
    detour for good; λ = 0 never locks in but needs twice the episodes. α near 1 suits the
    deterministic grid.

    T0 itself was chosen again on 2026-12-18, for the reproduction's budget (40 episodes,
    the same families, two base seeds, 64 runs each; `scripts/action_schedule.py`,
    docs/action_schedule.md): T0 = 0.0003 made Q(λ)'s first episode about a third cheaper
    than 0.01 at side 17 and about half at side 33, its total about a fifth cheaper, and it became
    near-optimal in 102 of 128 runs against 94 (0.001: 97, greedy: 94). TDRL's action level
    runs this schedule too (§4.3.1), so T0 is chosen by the baseline's scores alone.
    """

    alpha: float = 0.7
    """Step size. The grid is deterministic, so a large α loses little to noise and carries
    the gold's reward back fast; 1.0 was cheaper but left more runs short of near-optimal."""
    lam: float = 0.3
    """Trace decay λ. Short traces spread the reward over the last few steps without
    crediting the whole wandering first path (λ ≥ 0.8 locked runs into detours)."""
    gamma: float = 1.0
    """Discount; the thesis's task is undiscounted (thesis §4.1) — the step penalty alone
    makes shorter paths better."""
    temperature0: float = 0.0003
    """Boltzmann temperature of episode 0. A one-step detour costs 0.02 in Q, so the
    exploration is Q = 0's optimism about untried actions, with ties and near-ties (values
    within a few 10⁻⁴, e.g. a row still close to its initial values) drawn at random; 0.01,
    the default until 2026-12-18, tried detours with odds e^-2 per step and cost Q(λ) a
    third more primitives in its first episode (docs/action_schedule.md)."""
    temperature_min: float = 0.0
    """Floor of the schedule; 0 makes late episodes greedy (ties broken at random), which
    is what the near-optimal criterion (ratio ≤ 1.1 for 5 episodes) rewards."""
    temperature_decay: float = 0.8
    """Per-episode factor: T_e = T_min + (T0 − T_min) · decay^e (T ≈ 3·10⁻⁶ by episode 20)."""

    def __post_init__(self) -> None:
        checks = (("alpha", 0.0 < self.alpha <= 1.0, "in (0, 1]"),
                  ("lam", 0.0 <= self.lam <= 1.0, "in [0, 1]"),
                  ("gamma", 0.0 <= self.gamma <= 1.0, "in [0, 1]"),
                  ("temperature0", self.temperature0 >= 0.0, ">= 0"),
                  ("temperature_min", 0.0 <= self.temperature_min <= self.temperature0,
                   "in [0, temperature0]"),
                  ("temperature_decay", 0.0 <= self.temperature_decay <= 1.0, "in [0, 1]"))
        for name, ok, want in checks:
            if not ok:
                raise ValueError(f"QLambdaConfig.{name}={getattr(self, name)!r} must be {want}")

    def temperature(self, episode: int) -> float:
        """T_e = T_min + (T0 − T_min) · decay^episode (episode counted from 0)."""
        return self.temperature_min + (self.temperature0 - self.temperature_min) * (
            self.temperature_decay ** episode)


# --------------------------------------------------------------------------- exploration
def boltzmann_probabilities(preferences: Sequence[float], temperature: float) -> np.ndarray:
    """Softmax of preferences / T with the maximum subtracted first (never overflows).

    T = 0 means greedy: the probability is spread evenly over the tied maxima.
    """
    prefs = np.asarray(preferences, dtype=np.float64)
    top = prefs.max()
    if temperature <= 0.0:
        weights = (prefs == top).astype(np.float64)
    else:
        with np.errstate(over="ignore", under="ignore"):
            weights = np.exp((prefs - top) / temperature)
    return weights / weights.sum()


def boltzmann_choice(preferences: Sequence[float], temperature: float,
                     rng: np.random.Generator) -> int:
    """Sample an index with Boltzmann probabilities; one uniform draw from `rng`.

    Pure Python over a handful of actions: cheaper than numpy's per-call overhead, and the
    maximum is subtracted before `exp`, so every weight lies in [0, 1] and the maximum's is 1.
    """
    prefs = list(preferences)
    top = max(prefs)
    if temperature <= 0.0:
        ties = [i for i, p in enumerate(prefs) if p == top]
        return ties[int(rng.random() * len(ties))]
    weights = [math.exp((p - top) / temperature) for p in prefs]  # each in [0, 1]
    threshold = rng.random() * sum(weights)
    cumulative = 0.0
    for i, w in enumerate(weights):
        cumulative += w
        if threshold < cumulative:
            return i
    return prefs.index(top)  # threshold rounding at the very top: the maximum


# --------------------------------------------------------------------------- table
class QLambdaTable:
    """One tabular Q function with Watkins's eligibility traces over an active set.

    States are integers in [0, num_states); the caller decides what they mean (cells for the
    flat agent, cells per subgoal for TDRL). `q` is a public (S, A) float64 array so callers
    may prefill rows (TDRL's exploration shaping initialises rows from the prior Q⁻ the
    first time a cell is seen — do it before calling `update` with that state).

    Protocol per primitive (what `QLambdaAgent` does; a TDRL pursuit does the same)::

        a = choose(...)                                  # any rule, e.g. Boltzmann + bias
        table.continue_traces(table.is_greedy(s, a))     # decay, or Watkins's cut
        ...step the world...
        table.update(s, a, r, s2, terminated)            # e(s, a) = 1; Q += α δ e

    and `reset_traces()` at every new episode or pursuit. The active set is never pruned
    by a threshold (that would break equality with the reference): it holds at most S·A
    entries and a cut empties it.
    """

    def __init__(self, num_states: int, num_actions: int, *, alpha: float, lam: float,
                 gamma: float = 1.0, q: np.ndarray | None = None) -> None:
        if num_states <= 0 or num_actions <= 0:
            raise ValueError(f"table needs positive sizes, got {num_states}x{num_actions}")
        self.num_states, self.num_actions = num_states, num_actions
        self.alpha, self.lam, self.gamma = float(alpha), float(lam), float(gamma)
        self.q = (np.zeros((num_states, num_actions)) if q is None
                  else np.array(q, dtype=np.float64, copy=True))
        if self.q.shape != (num_states, num_actions):
            raise ValueError(f"q has shape {self.q.shape}, want {(num_states, num_actions)}")
        self._flat = self.q.reshape(-1)  # a view: writes go to q
        capacity = num_states * num_actions
        self._idx = np.empty(capacity, dtype=np.int64)
        self._e = np.empty(capacity, dtype=np.float64)
        self._pos: dict[int, int] = {}
        self._n = 0

    # ----------------------------------------------------------------- queries
    def row(self, state: int) -> list[float]:
        """Q(state, ·) as a Python list (cheap for a handful of actions)."""
        a = self.num_actions
        return self._flat[state * a:(state + 1) * a].tolist()

    def is_greedy(self, state: int, action: int) -> bool:
        """True when `action` attains the maximum of Q(state, ·); a tie counts as greedy."""
        row = self.row(state)
        return row[action] >= max(row)

    def greedy_action(self, state: int) -> int:
        """The first maximising action (deterministic; for evaluation and value maps)."""
        row = self.row(state)
        return row.index(max(row))

    @property
    def active_traces(self) -> int:
        """Number of (state, action) pairs with a live eligibility trace."""
        return self._n

    def traces(self) -> np.ndarray:
        """The eligibility traces as a full (S, A) array (a copy; for tests and plots)."""
        full = np.zeros(self.num_states * self.num_actions)
        full[self._idx[:self._n]] = self._e[:self._n]
        return full.reshape(self.num_states, self.num_actions)

    # ----------------------------------------------------------------- learning
    def reset_traces(self) -> None:
        """Forget every trace (a new episode or a new pursuit)."""
        self._n = 0
        self._pos.clear()

    def update(self, state: int, action: int, reward: float, next_state: int,
               terminated: bool) -> float:
        """Set e(s, a) = 1, then Q += α·δ·e over the active traces; return δ."""
        flat, delta = self._td_error(state, action, reward, next_state, terminated)
        pos = self._pos.get(flat)
        if pos is None:
            pos = self._n
            self._pos[flat] = pos
            self._idx[pos] = flat
            self._n = pos + 1
        self._e[pos] = 1.0
        step = self.alpha * delta
        n = self._n
        if n == 1:
            self._flat[flat] += step
        else:
            self._flat[self._idx[:n]] += step * self._e[:n]
        return delta

    def continue_traces(self, greedy: bool) -> bool:
        """After the next action is chosen: decay traces by γλ if it was greedy, else cut
        them (Watkins). Returns True when live traces were cut."""
        if not greedy or self.gamma * self.lam == 0.0:
            cut = self._n > 0 and not greedy
            self.reset_traces()
            return cut
        if self._n:
            self._e[:self._n] *= self.gamma * self.lam
        return False

    def _td_error(self, state: int, action: int, reward: float, next_state: int,
                  terminated: bool) -> tuple[int, float]:
        """(flat index of (s, a), δ = r + γ·max_b Q(s', b) − Q(s, a)); terminal value 0."""
        a_count = self.num_actions
        flat = state * a_count + action
        if terminated:
            target = reward
        else:
            base = next_state * a_count
            target = reward + self.gamma * max(self._flat[base:base + a_count].tolist())
        return flat, target - float(self._flat[flat])


# --------------------------------------------------------------------------- agent
class QLambdaAgent:
    """Flat Watkins Q(λ) over cells (method `ql`): state index r*cols + c, Q starts at 0."""

    name = "ql"
    needs_features = False

    def __init__(self, config: QLambdaConfig | None = None) -> None:
        self.config = config or QLambdaConfig()
        self.table: QLambdaTable | None = None
        self._rng: np.random.Generator | None = None
        self._cols = 0
        self.episode = 0
        self._state = 0
        self._temperature = self.config.temperature(0)
        self._steps = 0
        self._exploratory = 0

    def begin_task(self, info: TaskInfo, rng: np.random.Generator) -> None:
        rows, cols = info.shape
        cfg = self.config
        self.table = QLambdaTable(rows * cols, info.num_actions, alpha=cfg.alpha, lam=cfg.lam,
                                  gamma=cfg.gamma)
        self._rng, self._cols, self.episode = rng, cols, 0

    def begin_episode(self, obs: Observation) -> None:
        self._require_task().reset_traces()
        self._temperature = self.config.temperature(self.episode)
        self._steps = self._exploratory = 0

    def act(self, obs: Observation) -> int:
        table = self._require_task()
        r, c = obs.cell
        state = r * self._cols + c
        row = table.row(state)
        action = boltzmann_choice(row, self._temperature, self._rng)
        greedy = row[action] >= max(row)
        table.continue_traces(greedy)
        if not greedy:
            self._exploratory += 1
        self._state = state
        return action

    def observe(self, action: int, reward: float, next_obs: Observation,
                terminated: bool) -> None:
        r, c = next_obs.cell
        self.table.update(self._state, action, reward, r * self._cols + c, terminated)
        self._steps += 1

    def end_episode(self) -> dict[str, Any]:
        steps = self._steps
        log = {"temperature": self._temperature, "exploratory_actions": self._exploratory,
               "trace_cut_fraction": self._exploratory / steps if steps else 0.0}
        self.episode += 1
        return log

    # ----------------------------------------------------------------- inspection
    def values(self) -> np.ndarray:
        """V(s) = max_a Q(s, a) as a (rows, cols) map (Figure 19)."""
        table = self._require_task()
        return table.q.max(axis=1).reshape(-1, self._cols)

    def greedy_action(self, cell: tuple[int, int]) -> int:
        return self._require_task().greedy_action(cell[0] * self._cols + cell[1])

    def state_dict(self) -> dict[str, Any]:
        table = self._require_task()
        return {"q": table.q.copy(), "cols": self._cols, "episode": self.episode,
                "config": asdict(self.config)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["config"] != asdict(self.config):
            raise ValueError("state_dict was saved with another QLambdaConfig "
                             f"({state['config']} != {asdict(self.config)})")
        q = np.asarray(state["q"], dtype=np.float64)
        cfg = self.config
        self.table = QLambdaTable(q.shape[0], q.shape[1], alpha=cfg.alpha, lam=cfg.lam,
                                  gamma=cfg.gamma, q=q)
        self._cols, self.episode = int(state["cols"]), int(state["episode"])

    def _require_task(self) -> QLambdaTable:
        if self.table is None:
            raise RuntimeError("call begin_task(info, rng) before using the agent")
        return self.table
