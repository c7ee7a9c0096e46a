"""The deep-RL baseline of the reproduction: stable-baselines3's DQN beside Q(λ) and TDRL.

`sb3_dqn` (docs/BASELINES.md) is pretrained on the training families with the primitives
the priors' training spent, then keeps learning on each held-out task, like TDRL with its
priors. It costs about 1.6 ms per primitive (SB3's gradient step), and it mostly hits the
episode cap, so a run of E = 40 costs close to 240,000 primitives — 30 of them would take
hours. It therefore runs on the first `GRID_RUNS` (grid) and `PHYSICS_RUNS` (physics) run
slots of the held-out sweep with fewer episodes, beside Q(λ), TDRL and TDRL+ on exactly
those slots and episodes, so that every comparison stays paired (same task, same agent
seed, same E). Those three are the sweeps' own runs (`reproduce.source_for`): a run's
first episodes do not depend on how many follow, so the sweep's records of the first slots,
cut to E, are them (`sweep.holds_runs`, tested). The scores are the sweep's (first,
near-optimal within E, total).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from tdrl_mj.experiments.metrics import Interval, iqm
from tdrl_mj.experiments.repro_stats import LABELS, compare, score_runs
from tdrl_mj.experiments.store import SweepConfig
from tdrl_mj.experiments.tasks import HELD_OUT_FAMILIES

BASELINE_METHODS: tuple[str, ...] = ("ql", "tdrl", "tdrl_plus", "sb3_dqn")
GRID_RUNS, GRID_EPISODES = 4, 10
PHYSICS_RUNS, PHYSICS_EPISODES = 2, 4
SHAPES: dict[str, tuple[int, int]] = {"grid": (GRID_RUNS, GRID_EPISODES),
                                      "physics": (PHYSICS_RUNS, PHYSICS_EPISODES)}
"""(paired runs, episodes) per backend: the full profile's (`reproduce.Profile.baseline_shapes`)."""


def baseline_config(backend: str, *, runs: int, episodes: int, seed: int, max_primitives: int,
                    size: int, agent_kwargs: Mapping[str, dict[str, Any]]) -> SweepConfig:
    """The baseline's paired sweep on `backend`: the first `runs` run slots of the held-out
    sweep for `episodes` episodes."""
    return SweepConfig(methods=BASELINE_METHODS, families=HELD_OUT_FAMILIES, runs=runs,
                       episodes=episodes, backend=backend, max_primitives=max_primitives,
                       seed=seed, size=size,
                       agent_kwargs={m: dict(k) for m, k in agent_kwargs.items()
                                     if m in BASELINE_METHODS})


def baseline_dir(backend: str) -> str:
    return f"baseline/{backend}"


@dataclass(frozen=True)
class BaselineRow:
    backend: str
    method: str
    runs: int
    episodes: int
    first_iqm: float
    first_ratio: Interval | None
    """IQM ratio to Q(λ) on the first episode (None for Q(λ) itself)."""
    total_iqm: float
    total_ratio: Interval | None
    near_runs: int
    success: float
    """Fraction of episodes that found the gold (the rest hit the cap)."""


def baseline_rows(records: Mapping[str, Mapping[str, Sequence[Mapping[str, Any]]]], *,
                  seed: int = 0) -> list[BaselineRow]:
    """Per backend (key of `records`), every method's scores and its ratios to Q(λ)."""
    rows = []
    for backend, by_method in records.items():
        scores = score_runs(by_method)
        for method in BASELINE_METHODS:
            mine = scores.get(method)
            if not mine:
                continue
            recs = by_method[method]
            first = compare(scores, method, "ql", "first", seed=seed) if method != "ql" else None
            total = compare(scores, method, "ql", "total", seed=seed) if method != "ql" else None
            episodes = [e for r in recs for e in r["episodes"]]
            rows.append(BaselineRow(
                backend, method, len(mine), len(recs[0]["episodes"]),
                float(iqm([s.first for s in mine])),
                None if first is None else first.ratio,
                float(iqm([s.total for s in mine])),
                None if total is None else total.ratio,
                sum(s.near_reached for s in mine),
                float(np.mean([bool(e["success"]) for e in episodes]))))
    return rows


def baseline_section(rows: Sequence[BaselineRow],
                     served: Sequence[tuple[str, Sequence[str], str]] = ()) -> list[str]:
    """REPORT.md's baseline table; `served` names, per backend, the methods read from a
    main sweep and its directory."""
    if not rows:
        return []
    out = ["## Deep-RL baseline (stable-baselines3 DQN)", "",
           "`sb3_dqn` (docs/BASELINES.md): DQN over the cell and TDRL's feature encoding, "
           "pretrained on the training families M1–M8 with the primitives the priors' "
           "training spent, then learning on each held-out task. Too costly for the 30 × 40 "
           "sweep (about 1.6 ms per primitive, most episodes capped), it runs on the first "
           f"{_shapes(rows)}, with Q(λ), "
           "TDRL and TDRL+ on the same slots and episodes (paired). Scores as in the claims "
           "(÷ optimal); near-optimal = within those episodes.", "",
           *([" ".join(f"On the {backend}, {', '.join(LABELS.get(m, m) for m in methods)} "
                       f"are read from `{name}/`: its runs of those slots cut to those "
                       "episodes, which are these runs (a run's first episodes do not "
                       "depend on how many follow)." for backend, methods, name in served),
              ""] if served else []),
           "| backend | method | paired runs × episodes | IQM first | ratio to Q(λ) [95 % CI] "
           "| IQM total | ratio to Q(λ) [95 % CI] | near-optimal runs | episodes that found "
           "the gold |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        first = "—" if r.first_ratio is None else r.first_ratio.format(3)
        total = "—" if r.total_ratio is None else r.total_ratio.format(3)
        out.append(f"| {r.backend} | {LABELS.get(r.method, r.method)} | {r.runs} × "
                   f"{r.episodes} | {r.first_iqm:.1f} | {first} | {r.total_iqm:.1f} | "
                   f"{total} | {r.near_runs}/{r.runs} | {100 * r.success:.0f} % |")
    return out


def _shapes(rows: Sequence[BaselineRow]) -> str:
    """Which run slots and episodes the rows cover, as the report words it ("4 run slots
    of M9/M10 for 10 episodes on the grid and the first 2 for 4 on the physics")."""
    shapes = {r.backend: (r.runs, r.episodes) for r in rows}
    parts = [f"{runs} run slots of M9/M10 for {episodes} episodes on the {backend}"
             if i == 0 else f"the first {runs} for {episodes} on the {backend}"
             for i, (backend, (runs, episodes)) in enumerate(shapes.items())]
    return " and ".join(parts)


def baseline_json(rows: Sequence[BaselineRow]) -> list[dict[str, Any]]:
    return [asdict(r) for r in rows]
