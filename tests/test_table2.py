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
    assert table1.nearest.ratio < table1.priors.ratio <= 1.0


def test_prior_maps_choice_is_table2_picks(table1: rm.Table2Report) -> None:
    choice = rm.prior_maps(resolve_priors(None, False), rm.map_layout(0)).choice
    assert choice == table1.priors.picks
