"""TDRL hyperparameters, one frozen dataclass with a docstring per field.

The defaults are the thesis's algorithm (`docs/ALGORITHM.md` quotes the passage behind each
rule): the method ``tdrl`` uses them as they are, and its three ablations change one
mechanism each. The action level shares `QLambdaConfig` with flat Q(λ), its Boltzmann
schedule included: TDRL and Q-learning run "both using the same exploration strategy for
action selection" (§4.3.1).

Our own improvements are the `DEPARTURES` below: each is one field whose default is the
thesis's form, switched on together by the method ``tdrl_plus`` and one at a time off by its
ablations (``tdrl_plus_without_<departure>``), so the report can say what each one buys. The
measurements that chose them (training families M1–M8 only) are in `docs/ALGORITHM.md`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

from tdrl_mj.agents.qlearning import QLambdaConfig

INVFREQ_VISITS = ("passing", "all", "none")
"""The values of `TDRLConfig.invfreq_visits`."""


@dataclass(frozen=True)
class TDRLConfig:
    """Everything that shapes one TDRL agent; `from_kwargs` accepts flat keyword options."""

    BEFORE_FIELDS: ClassVar[dict[str, Any]] = {"invfreq_visits": "none"}
    """For a field added with a default that changed the behaviour: the value a run record
    made before the field existed ran with. A resume reads a record lacking any other field
    as that field's default (`runner.fields_before`; a departure's default is off), so a
    record is told apart from a run that sets the field otherwise."""

    q: QLambdaConfig = field(default_factory=QLambdaConfig)
    """Action level: Watkins Q(λ) per subgoal instance with the flat baseline's α, λ, γ and
    per-episode Boltzmann schedule (so the comparison with `ql` differs in nothing else)."""
    p_prior: float = 2.0
    """Exponent p of eq. (1) for the prior H⁻ targets: exploratory search for a target D
    steps away costs ~D² steps with an unknown policy (§3.4.1, "in our derivations it is set
    to 2")."""
    p_online: float = 1.0
    """Exponent of the online H⁺ (§3.4.1: "for H+ the exponent is set to linear to correctly
    represent the search ratios for the current policy")."""
    f1: float = 0.25
    """InvFreq short-term decay on choice (eq. 3): don't pick the same subgoal again at once.
    The thesis gives no value; 0.25 and f2 = 0.02 were chosen on the training families over
    the earlier 0.5 and 0.05 (first episodes about a fifth shorter at every side on two seeds;
    `scripts/free_parameters.py`, docs/ALGORITHM.md "The free parameters")."""
    f2: float = 0.02
    """InvFreq long-term recovery per decision (eq. 3); f2 < f1 < 1."""
    invfreq_visits: str = "passing"
    """Which arrivals on an instance's cell also decay its InvFreq by f1, besides choosing
    it (eq. 3): InvFreq is "success and visitation frequency based" (§3.6), so an instance
    walked over on the way to another counts as visited. 'passing' (every instance arrived
    at other than the pursued target, which its choice decayed already), 'all' (the target's
    arrival too) or 'none' (choice alone: the reading before 2026-12-18). 'passing' was
    chosen on the training families (`scripts/free_parameters.py`, docs/ALGORITHM.md)."""
    beta: float = 0.8
    """Confidence momentum per episode: Conf ← β·Conf + (1 − β)·raw (eq. 4)."""
    window_factor: float = 4.0
    """Confidence window W = window_factor × the best path length so far, in primitives."""
    k_std: float = 1.5
    """Commitment margin of eq. (5), in standard deviations of H⁺ ("1–2 STD", §3.7)."""
    std_default: float = 0.25
    """STD of an instance's H used until two values have been seen."""
    theta: float = 0.05
    """Abandon a pursuit when the learned P(R > r) falls below θ (§3.7, Figure 11)."""
    w_a: float = 0.1
    """Weight of the action-outcome utility H⁻_a in the action logits (a low-weight bias,
    §3.5: "mainly used to probabilistically bias the subpolicy actions")."""
    subgoal_temperature0: float = 0.3
    """Subgoal Boltzmann temperature at Conf = 0, over log score (T0)."""
    subgoal_temperature_min: float = 0.0
    """Subgoal temperature at Conf = 1 (T_min). 0: T = T0 (1 − Conf), the simplest reading
    of "the temperature value used as part of the exploration strategy should here be
    inversely related to confidence factor" (§5.2); a floor of 0.05 kept a confident agent
    hopping between subgoals (M1–M8: near-optimal in 5/16 and 6/16 runs with it, 8/16 and
    10/16 without; docs/ALGORITHM.md)."""
    greedy_subgoals: bool = False
    """Departure: every subgoal decision takes the best score (the first of equal ones)
    instead of sampling by Boltzmann over log score at T0·(1 − Conf); exploration at the
    subgoal level is then InvFreq's alone, which already moves the choice on from a
    subgoal once it is pursued or passed. Sampling at T0 = 0.3 adds choices of subgoals
    the score ranks lower, which cost most before the gold is found (M1–M8,
    `scripts/departures.py`: 0.91 [0.85, 0.97] of the total, 0.81 [0.67, 0.99] of the first
    episode at side 25; docs/ALGORITHM.md)."""
    decomposition: bool = True
    """Subgoals other than the final goal may be chosen. False: `tdrl_no_decomposition`,
    only the final goal is ever pursued (exploration shaping alone, §4.3.1 ∇)."""
    shaping: bool = True
    """Q_g rows start from the prior Q⁻ and action logits get the w_a·H⁻_a bias. False:
    `tdrl_no_shaping`, tables start at 0 and no bias (task decomposition alone, §4.3.1 Δ)."""
    split_corners: bool = False
    """Convex and concave corners are separate subgoal types (§4.3.2); needs priors
    trained on the split feature layout."""
    # ------------------------------------------------------------ departures (tdrl_plus)
    known_path_exempt: bool = False
    """Departure: where an executed path s → G is known, the final goal and every instance
    on a shortest such path (H⁺ = 1) are scored without InvFreq, and a pursuit of one of
    them is not switched away from by eq. (5): the known way is followed."""
    exact_self_loops: bool = False
    """Departure `self_loops`: a primitive the agent has executed at a cell and that left it
    there (a wall, a grab away from the gold) is valued exactly in every table, from then
    on in the task: Q_g(s, a) = −0.01 + max over the cell's other primitives, the Bellman
    value of a known self-loop in a deterministic world (a self-loop is never the best
    primitive). Without it each subgoal's table rediscovers the walls of every cell it
    crosses, and the action level keeps retrying them: a fifth of TDRL's first-episode
    primitives, and a sixth of TDRL+'s without this, repeat a self-loop the agent has
    already executed in the task (M1–M8, sides 17 and 33)."""
    frontier_search: bool = False
    """Departure: while the gold has never been in sight in the task, a pursuit of the
    final goal does not follow Q_G's rows (primed from the type-level prior, which knows
    nothing of where the gold is) but walks, over the transitions executed in the task, to
    the nearest cell with an untried move into a cell not yet stood on, and tries it
    (`frontier`). Without it that blind search was over half of TDRL's first-episode
    primitives on the held-out families, and 1–3 % of them entered a new cell."""
    oracle_distances: bool = False
    """Analysis only, never a default: H⁺ uses true BFS distances on the map (set with
    `TDRLAgent.set_oracle(layout)`) instead of the experienced-transition graph."""
    priors: str | None = None
    """Prior directory (`manifest.json`, or `unsplit/` and `split/` subfolders); None loads
    the shipped default set `tdrl_mj/priors/default`."""
    max_cached_cells: int = 100_000
    """Bound on the per-task cache of net outputs (cells × instances); a safety valve only."""

    def __post_init__(self) -> None:
        checks = (("p_prior", self.p_prior > 0, "> 0"), ("p_online", self.p_online > 0, "> 0"),
                  ("f1", 0.0 < self.f1 < 1.0, "in (0, 1)"),
                  ("f2", 0.0 <= self.f2 < self.f1, "in [0, f1)"),
                  ("invfreq_visits", self.invfreq_visits in INVFREQ_VISITS,
                   f"one of {', '.join(INVFREQ_VISITS)}"),
                  ("beta", 0.0 <= self.beta < 1.0, "in [0, 1)"),
                  ("window_factor", self.window_factor > 0, "> 0"),
                  ("k_std", self.k_std >= 0, ">= 0"),
                  ("theta", 0.0 <= self.theta < 1.0, "in [0, 1)"),
                  ("subgoal_temperature_min",
                   0.0 <= self.subgoal_temperature_min <= self.subgoal_temperature0,
                   "in [0, subgoal_temperature0]"))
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


DEPARTURES: dict[str, dict[str, Any]] = {
    "known_path": {"known_path_exempt": True},
    "self_loops": {"exact_self_loops": True},
    "frontier": {"frontier_search": True},
    "greedy_subgoals": {"greedy_subgoals": True},
}
"""`tdrl_plus`'s departures from the thesis, each as the config values that switch it on.
Only departures that earned their place on the training families are listed (see
`docs/ALGORITHM.md` for the measurements, including the ones that did not;
`scripts/departures.py` measures every listed one again, each against TDRL+ less it)."""


def plus_options(without: str | None = None) -> dict[str, Any]:
    """`tdrl_plus`'s config overrides: every departure, less `without`."""
    if without is not None and without not in DEPARTURES:
        raise ValueError(f"unknown departure {without!r} (known: {', '.join(DEPARTURES)})")
    out: dict[str, Any] = {}
    for name, values in DEPARTURES.items():
        if name != without:
            out.update(values)
    return out
