"""Table 2 measured fairly: the tie rule, the regret ratio, and the ceiling, floor and
priors on the thesis's Table 1 world (exact integers from code: a regression fails)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from tdrl_mj.agents.tdrl.priors import resolve_priors
from tdrl_mj.experiments import repro_maps as rm

GOLD = (0, 0)


def _one_cell(scores: list[float], true_h: list[float], thesis_label: int) -> rm.Table2Eval:
    cell = (1, 1)
    cand = rm.Candidates(ids=(3, 5), kinds=("door", "door"),
                         pairs=((1.0, 0.0), (2.0, 0.0)), true_h=tuple(true_h))
    layout = SimpleNamespace(gold=GOLD)
    return rm.table2_eval({cell: np.array(scores)}, {cell: cand},
                          {cell: thesis_label, GOLD: rm.GRAB_LABEL}, layout)


def test_tie_in_our_score_counts_as_agreement() -> None:
    tie = _one_cell([0.5, 0.5 + 1e-12], [1.0, 1.0], thesis_label=3)
    assert tie.picks[(1, 1)] == 5 and tie.strict == 1 and tie.agree == 2
    assert tie.tied == ((1, 1),)
    apart = _one_cell([0.5, 0.5 + 1e-6], [1.0, 1.0], thesis_label=3)
    assert apart.strict == 1 and apart.agree == 1 and apart.tied == ()


def test_regret_ratio_and_invisible_thesis_pick() -> None:
    e = _one_cell([0.2, 0.9], [2.0, 0.5], thesis_label=7)
    assert e.ratio == pytest.approx((0.5 / 2.0 + 1.0) / 2)
    assert e.invisible == ((1, 1),) and e.agree == 1  # only the gold's cell


@pytest.fixture(scope="module")
def table1() -> rm.Table2Report:
    return rm.table2_report(resolve_priors(None, False), rm.map_layout(0))


def test_ceiling_and_floor_on_the_table1_world(table1: rm.Table2Report) -> None:
    assert table1.oracle.ratio == 1.0
    assert (table1.oracle.agree, table1.oracle.strict) == (148, 145)
    assert (table1.nearest.agree, table1.nearest.strict) == (91, 80)
    assert table1.oracle.total == 178
    assert len(table1.oracle.invisible) == len(table1.priors.invisible) == 8
    # regret (true H of the pick ÷ the best visible): 1 for the oracle, at most 1 for any
    # scorer; whether the priors beat the nearest-visible floor is a result (REPORT), not an
    # invariant
    assert 0.0 < table1.nearest.ratio <= 1.0 and 0.0 < table1.priors.ratio <= 1.0


def test_prior_maps_choice_is_table2_picks(table1: rm.Table2Report) -> None:
    choice = rm.prior_maps(resolve_priors(None, False), rm.map_layout(0)).choice
    assert choice == table1.priors.picks


def test_straight_line_eq1_by_hand() -> None:
    """Eq. (1) over straight lines on a 5×5 room: the cell (3, 1) (centre (1.5, 1.5)), the
    gold at (1, 3) (centre (3.5, 3.5)), a door-like candidate at (1, 1) (centre (1.5, 3.5))."""
    layout = SimpleNamespace(gold=(1, 3), shape=(5, 5))
    cell = (3, 1)
    cand = rm.Candidates(ids=(4, 9), kinds=("door", "gold"),
                         pairs=((2.0, np.pi / 2), (np.hypot(2, 2), np.pi / 4)),
                         true_h=(1.0, 1.0))
    scores = rm.straight_line_scores(layout, {cell: cand})[cell]
    d_sg, d_gG, d_sG = 2.0, 2.0, np.hypot(2.0, 2.0)
    assert scores[0] == pytest.approx(d_sG ** 2 / (d_sg ** 2 + d_gG ** 2))  # = 1: on the way
    assert scores[1] == 1.0


def test_straight_line_and_in_world_bounds_on_the_table1_world(table1: rm.Table2Report
                                                               ) -> None:
    assert (table1.straight.agree, table1.straight.strict) == (81, 74)
    assert table1.in_world is None and table1.learned is None


def _two_run_records(cands: dict) -> list[dict]:
    def record(offset: float) -> dict:
        return {rm.TABLE2_KEY: {f"{r},{c}": {str(i): offset + k for k, i in enumerate(cd.ids)}
                                for (r, c), cd in cands.items()}}
    return [record(0.0), record(1.0), {"maps": {}}]   # a record without utilities is skipped


def test_learned_scores_are_the_mean_of_the_runs_in_candidate_order() -> None:
    cands = rm.table2_candidates(rm.map_layout(0))
    mean, each = rm.learned_scores(_two_run_records(cands), cands)
    assert len(each) == 2
    cell = next(c for c, cd in cands.items() if len(cd.ids) >= 3)
    np.testing.assert_array_equal(mean[cell], np.arange(len(cands[cell].ids)) + 0.5)
    assert rm.learned_scores([{"maps": {}}], cands) == (None, [])


def test_an_unlearned_agents_utilities_are_its_priors() -> None:
    """Before the gold is reached H* = H⁻ (eq. 4 without H⁺): the learned scorer then picks
    exactly what the priors pick, and asking it changes nothing the agent decides by."""
    from tdrl_mj.experiments.runner import start_run

    layout = rm.map_layout(0)
    run = start_run(layout, "tdrl", rng=0, backend="grid")
    before = repr(run.agent.state_dict())
    held = rm.learned_table2(run.agent, layout)
    assert repr(run.agent.state_dict()) == before
    cands = rm.table2_candidates(layout)
    mean, _ = rm.learned_scores([{rm.TABLE2_KEY: held}], cands)
    priors = rm.prior_scores(run.agent.priors, layout, cands)
    for cell in cands:
        np.testing.assert_allclose(mean[cell], priors[cell], rtol=1e-12)
    run.close()


def test_learned_and_in_world_rows_reach_the_report() -> None:
    from dataclasses import replace

    from tdrl_mj.experiments.training import TrainConfig

    cands = rm.table2_candidates(rm.map_layout(0))
    tiny = replace(TrainConfig(), hidden=4, epochs=2, extra_starts=1, max_episodes=5)
    own = rm.in_world_priors(tiny, seed=0, starts=2)
    report = rm.table2_report(resolve_priors(None, False), rm.map_layout(0),
                              _two_run_records(cands), own)
    assert report.learned is not None and len(report.learned_each) == 2
    assert report.in_world is not None and report.in_world.total == 178
    from tdrl_mj.experiments.repro_report import table2_table

    text = "\n".join(table2_table(report))
    assert "capacity" in text and "learned H*" in text and "(each run alone:" in text
