"""TDRL hyperparameters (TDRL_SPEC §§4–9), one frozen dataclass with a docstring per field.

The action level shares `QLambdaConfig` with the flat baseline (TDRL_SPEC §11: every method
uses the same Boltzmann schedule, λ and α); everything else is the subgoal level's.

Departures from the spec's forms are options, each with the spec's form one value away and
the measured reason in its docstring. Four are ON by default since the tuning round of
2026-12-13 (training families M1–M8 only, grid, 24 paired runs × 40 episodes, base seeds 7
and 8; `ql` reached near-optimal in 16/24 and 19/24 runs):

- `known_goal_exempt` — the final goal is scored without A and InvFreq where a path to it
  is known. Alone it removed every capped (6,000-primitive) episode (78 → 0 over 16 runs)
  and cut the late ratio from 8.8 to 2.2;
- `commit_to_known_goal` — eq. 5 does not interrupt such a pursuit: near-optimal in 0/16 →
  6/16 runs on top of the first;
- `conf_normalize` — Conf can pass 0.75: 16/24 → 18/24 runs near-optimal (seed 8);
- `known_path_exempt` — the same for every instance on a shortest executed path to G, so
  the known way is followed subgoal by subgoal: total primitives 99k → 85–87k (seed 7),
  101k → 93–96k (seed 8), against 102k and 106k for `tdrl_no_decomposition`.

With the four, primitives to near-optimal were 0.27–0.30 of `ql`'s on those families (all
of them before: never near-optimal). Tried and left off (no gain, or worse, in the same
round): `h_star_form='geometric'`, `h_plus_unexperienced='zero'`, `achievability_fade` with
`invfreq_fade`, `gold_memory`, β = 0.5, window_factor = 2, f2 = 0.05, T0 = 0.15. The
held-out families M9/M10 were not used for any of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

from tdrl_mj.agents.qlearning import QLambdaConfig

COMMITMENT_MODES = ("commit", "decide")
H_STAR_FORMS = ("linear", "geometric")
STD_SOURCES = ("h_star", "h_plus")
GOLD_MEMORY = ("none", "remember", "reprime")


@dataclass(frozen=True)
class TDRLConfig:
    """Everything that shapes one TDRL agent; `from_kwargs` accepts flat keyword options."""

    q: QLambdaConfig = field(default_factory=QLambdaConfig)
    """Action level: Watkins Q(λ) per subgoal instance with the flat baseline's α, λ, γ and
    per-episode Boltzmann schedule (so the comparison with `ql` differs in nothing else)."""
    action_temperature_factor: float = 0.1
    """Multiplies the shared action temperature schedule (a departure; 1.0 is the spec's
    "same schedule for every method"). The flat schedule was tuned for tables that start at
    0; Q⁻ rows differ between primitives by one step cost (0.01), so at the flat
    temperature a primed table is followed little better than at random. Measured on the
    training families M1–M8 (24 paired runs × 40 episodes, seeds 7 and 8): median first
    episode 7.6 / 10.9 × optimal at 0.1 against 18.2 / 21.0 at 1.0, primitives to
    near-optimal 0.30 of `ql`'s against 0.42. (The factor was first chosen, in an earlier
    round, on runs that included the held-out M10; this re-measurement uses M1–M8 only.)"""
    p_prior: float = 2.0
    """Exponent p of eq. (1) for the prior H⁻ targets: exploratory search for a target D
    steps away costs ~D² steps with an unknown policy [3.4.1]."""
    p_online: float = 1.0
    """Exponent of the online H⁺: the current policy's cost is linear in distance [3.4.1,
    last paragraph]. The agent's H⁺ is D3 / (D1 + D2), i.e. p = 1; other values apply the
    same exponent to all three distances. Measured with p = 2 (M1–M8, seeds 7
    and 8, 24 runs × 40 episodes): 8–10 % fewer primitives in all, but near-optimal in
    9–10 of 24 runs instead of 17–19 — decompositions stay attractive once the way is
    known, and hopping from subgoal to subgoal leaves the late paths ~1.13 × optimal. An
    exponent moving from p_prior to 1 as Conf rises (the thesis's "O(D2) for initial policy
    and O(D) as the optimal policy is reached") did the same in milder form: 3–7 % fewer
    primitives, near-optimal in 12–18 of 24 runs against 17–20 (seeds 7–10). (Both were
    measured while `known_path_exempt` still read "on a shortest path" off the score's H⁺
    ≥ 1, which with p > 1 also holds on some detours; the path test now uses H⁺ at p = 1,
    so at p ≠ 1 these numbers are of that older rule and would need measuring again.)"""
    f1: float = 0.5
    """InvFreq short-term decay on choice (eq. 3): don't pick the same subgoal again at once."""
    f2: float = 0.01
    """InvFreq long-term recovery per decision (eq. 3); f2 < f1 < 1. The spec's example is
    0.05; with efficient pursuits an episode has hundreds of decisions, and at 0.05 a
    visited subgoal is back to 0.75 after 14 of them, so the subgoal level circles one
    room's corners. 0.01 keeps visited subgoals discounted for ~70 decisions. Measured on
    M1–M8 (seed 8, 24 runs × 40 episodes, before `known_path_exempt`): at 0.05, 72 capped
    episodes and near-optimal in 6 runs, against 0 and 18 at 0.01."""
    beta: float = 0.8
    """Confidence momentum per episode: Conf ← β·Conf + (1 − β)·raw (eq. 4)."""
    window_factor: float = 4.0
    """Confidence window W = window_factor × the best path length so far, in primitives."""
    conf_normalize: bool = True
    """Divide the raw confidence by its maximum 1 − 1/window_factor (a departure; False is
    the spec's form). With W = 4 × the best path, even repeating the best path exactly gives
    raw = 0.75, so Conf can never pass 0.75 and H⁻ keeps a weight ≥ 0.25 in H* for good."""
    h_star_form: str = "linear"
    """'linear': the spec's H* = Conf·H⁺ + (1 − Conf)·H⁻. 'geometric' (a departure):
    H* = H⁺^Conf · H⁻^(1 − Conf), the same mix in log space, where the subgoal choice works
    (Boltzmann over log score). H⁻ (p = 2, above 1 for most corners) and H⁺ (p = 1, never
    above 1) live on different scales, and the linear mix lets a prior of H⁻ ≈ 2.7 outweigh
    a measured detour (H⁺ < 1) until Conf is nearly 1."""
    h_plus_unexperienced: str = "h_minus"
    """An instance with no experienced path s → g → G while G is known reachable from s:
    'h_minus' (the spec: H* = H⁻, no H⁺ value) or 'zero' (a departure: H⁺ = 0, what
    eq. (1) gives for an infinite D1 or D2, so H* = (1 − Conf)·H⁻). With 'h_minus' such an
    instance keeps its full prior (≈ 2.7 for a corner) however confident the agent is.
    'zero' also applies to the type-level "search for type i" entries (other than the
    gold's), which have no instance and so no H⁺ by the spec."""
    achievability_fade: bool = False
    """Score with A^(1 − Conf) instead of A (a departure; False is the spec's product).
    Early pursuits of the gold are mostly cut short by switches, so its static A falls to
    ≈ 0.2 and a confident agent that knows the way (H⁺ = 1) still rates the final goal
    below a detour corner with A ≈ 1 (measured on M1 runs)."""
    invfreq_fade: bool = False
    """Score with InvFreq^(1 − Conf) instead of InvFreq (a departure; False is the spec's
    product): the thesis has visitation frequency dominate "at the beginning" and H⁺ later;
    at full weight it keeps pushing a confident agent off the path it knows. Measured
    harmful as it stands: without InvFreq nothing stops a confident agent circling two
    corners 3 cells apart (20,000-primitive episodes, Conf → 1 because loops repeat)."""
    known_goal_exempt: bool = True
    """Score the final goal with A = InvFreq = 1 wherever an executed path from s to G is
    known (a departure; False is the spec's product). A and InvFreq estimate whether a
    pursuit will succeed and push exploration elsewhere; for the final goal, once the agent
    has executed a path from s to G, neither estimate applies — yet early pursuits of the
    gold, mostly cut short by switches, leave its A ≈ 0.2 and its InvFreq halved at every
    choice, so a confident agent rates a detour corner above the goal it knows the way to."""
    known_path_exempt: bool = True
    """Extend `known_goal_exempt` (and `commit_to_known_goal`) to every instance on a
    shortest executed path s → g → G (H⁺ = 1): the known way is followed subgoal by
    subgoal, through tables learned on the way, rather than by the goal's table alone."""
    commit_to_known_goal: bool = True
    """No switch (eq. 5) away from a pursuit of the final goal begun where an executed path
    to G was known (a departure; False is the spec's rule). Eq. 5 weighs the encountered
    subgoal's H*·A against the goal's 1 + k·STD with STD ≈ 0 (the goal's H is always 1), so
    any corner whose prior H⁻ exceeds 1 interrupts a pursuit whose way is known, and the
    decision that follows mostly picks the goal again: the trace is cut for nothing."""
    gold_memory: str = "none"
    """Q⁻ rows of the final goal's table at cells where the gold is out of sight but its cell
    is known: 'none' (the empty-slot prior, as before the gold was seen), 'remember' (the
    remembered-gold prior, as for every other instance; the nets are trained on both codes),
    'reprime' ('remember', and rows primed before the gold was found swap their empty-slot
    prior for the remembered one, keeping what they learned). Measured (M1–M8, seed 8, 24
    runs): primitives to near-optimal 0.342 / 0.341 / 0.339 of `ql`'s — no gain, so 'none'.
    After the first success 98 % of the primitives are spent in gold pursuits whose rows were
    mostly primed (and then lowered by visits) long before the gold was seen."""
    k_std: float = 1.5
    """Commitment margin of eq. (5), in standard deviations of H ("1–2 STD", §3.7)."""
    std_default: float = 0.25
    """STD of an instance's H used until two values have been seen (none is measured yet;
    too small a margin makes the agent drop a pursuit at every new vantage point)."""
    std_source: str = "h_star"
    """'h_star': the STD of the H* values an instance was scored with at decision points
    (defined before the goal is first reached, when commitment matters most); 'h_plus': the
    spec's literal STD of H⁺, which only exists after the first success (std_default before)."""
    theta: float = 0.05
    """Abandon a pursuit when the learned P(R > r) falls below θ (§3.7, Figure 11)."""
    w_a: float = 0.1
    """Weight of the action-outcome utility H⁻_a in the action logits (a low-weight bias)."""
    subgoal_temperature0: float = 0.3
    """Subgoal Boltzmann temperature at Conf = 0, over log score (T0 of §6)."""
    subgoal_temperature_min: float = 0.05
    """Subgoal temperature at Conf = 1 (T_min of §6)."""
    greedy_subgoals: bool = False
    """Pick the best-scoring subgoal instead of sampling (analysis, tests)."""
    decomposition: bool = True
    """Subgoals other than the final goal may be chosen. False: `tdrl_no_decomposition`,
    only the final goal is ever pursued (exploration shaping alone)."""
    shaping: bool = True
    """Q_g rows start from the prior Q⁻ and action logits get the w_a·H⁻_a bias. False:
    `tdrl_no_shaping`, tables start at 0 and no bias (task decomposition alone)."""
    split_corners: bool = False
    """Convex and concave corners are separate subgoal types (thesis §4.3.2); needs priors
    trained on the split feature layout."""
    on_other_instance: str = "commit"
    """What reaching an instance other than the target does. 'commit' (default, thesis
    §3.7: it raises the commitment question, answered by eq. 5 and achievability); 'decide':
    always a fresh pick_next_subgoal (the spec's literal list of decision points)."""
    search_success: str = "reach"
    """When a 'search for type i' pursuit (no instance of i visible) succeeds: 'reach' =
    standing on any instance of type i. The gold's search is the gold's own table.
    'reach_new' (a departure): any instance but the one(s) the search began on — with
    'reach', a search chosen on a door with no other door in sight "succeeds" by stepping
    off and back on, and with InvFreq faded (Conf → 1) the agent loops there (measured:
    20,000-primitive episodes of one decision per primitive)."""
    oracle_distances: bool = False
    """Analysis only, never a default: H⁺ uses true BFS distances on the map (set with
    `TDRLAgent.set_oracle(layout)`) instead of the experienced-transition graph."""
    priors: str | None = None
    """Prior directory (`manifest.json`, or `unsplit/` and `split/` subfolders); None loads
    the shipped default set `tdrl_mj/priors/default`."""
    max_cached_cells: int = 100_000
    """Bound on the per-task cache of net outputs (cells × instances); a safety valve only."""

    def __post_init__(self) -> None:
        checks = (("action_temperature_factor", self.action_temperature_factor > 0, "> 0"),
                  ("p_prior", self.p_prior > 0, "> 0"), ("p_online", self.p_online > 0, "> 0"),
                  ("f1", 0.0 < self.f1 < 1.0, "in (0, 1)"),
                  ("f2", 0.0 <= self.f2 < self.f1, "in [0, f1)"),
                  ("beta", 0.0 <= self.beta < 1.0, "in [0, 1)"),
                  ("window_factor", self.window_factor > 0, "> 0"),
                  ("k_std", self.k_std >= 0, ">= 0"), ("theta", 0.0 <= self.theta < 1.0,
                                                        "in [0, 1)"),
                  ("subgoal_temperature_min",
                   0.0 <= self.subgoal_temperature_min <= self.subgoal_temperature0,
                   "in [0, subgoal_temperature0]"),
                  ("on_other_instance", self.on_other_instance in COMMITMENT_MODES,
                   f"one of {COMMITMENT_MODES}"),
                  ("std_source", self.std_source in STD_SOURCES, f"one of {STD_SOURCES}"),
                  ("h_star_form", self.h_star_form in H_STAR_FORMS, f"one of {H_STAR_FORMS}"),
                  ("h_plus_unexperienced", self.h_plus_unexperienced in ("h_minus", "zero"),
                   "'h_minus' or 'zero'"),
                  ("gold_memory", self.gold_memory in GOLD_MEMORY, f"one of {GOLD_MEMORY}"),
                  ("search_success", self.search_success in ("reach", "reach_new"),
                   "'reach' or 'reach_new'"))
        for name, ok, want in checks:
            if not ok:
                raise ValueError(f"TDRLConfig.{name}={getattr(self, name)!r} must be {want}")

    def subgoal_temperature(self, conf: float) -> float:
        """T = T_min + (T0 − T_min)(1 − Conf): exploit the decomposition as confidence grows."""
        lo, hi = self.subgoal_temperature_min, self.subgoal_temperature0
        return lo + (hi - lo) * (1.0 - conf)

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> TDRLConfig:
        """Flat keyword options: TDRLConfig fields, or QLambdaConfig fields (alpha, lam, ...)
        which go to the action level. Unknown names raise a ValueError listing the known."""
        own = {f.name for f in fields(cls)} - {"q"}
        q_names = {f.name for f in fields(QLambdaConfig)}
        unknown = sorted(set(kwargs) - own - q_names - {"q"})
        if unknown:
            raise ValueError(f"unknown tdrl option(s) {', '.join(unknown)} "
                             f"(use {', '.join(sorted(own | q_names))})")
        q = kwargs.pop("q", None)
        q_kwargs = {k: kwargs.pop(k) for k in list(kwargs) if k in q_names}
        if q is None:
            q = QLambdaConfig(**q_kwargs)
        elif isinstance(q, dict):
            q = QLambdaConfig(**{**q, **q_kwargs})
        return cls(q=q, **kwargs)
