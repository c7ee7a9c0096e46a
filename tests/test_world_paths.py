"""BFS lengths against hand-computed ones; the fast diameter against all-pairs BFS."""

import numpy as np
import pytest

from tdrl_mj.world.layout import Layout, load_layout, parse_layout
from tdrl_mj.world.paths import bfs_distances, diameter, diameter_reference, optimal_primitives

CORRIDOR = "#####\n#S.G#\n#####\n"
SNAKE = """\
#######
#S#...#
#.#.#.#
#...#G#
#######
"""
TWO_ROOMS = """\
#######
#S..#.#
#.....#
#...#G#
#######
"""


@pytest.mark.parametrize(("text", "moves"), [(CORRIDOR, 2), (SNAKE, 10), (TWO_ROOMS, 6)])
def test_hand_computed_lengths(text, moves):
    layout = parse_layout(text)
    assert bfs_distances(layout, layout.gold)[layout.start] == moves
    assert optimal_primitives(layout) == moves + 1  # the grab counts


def test_thesis_table1_lengths():
    layout = load_layout("tdrl_mj/world/maps/thesis_table1.txt")
    dist = bfs_distances(layout, layout.gold)
    # Hand-traced: bottom-left corner east along row 15, through door 25, north to the gold.
    assert dist[15, 1] == 14
    # Top-left corner: 28 either way, through door 7 and door 11 or down column 1 and door 25.
    assert dist[1, 1] == 28
    assert dist[0, 0] == -1  # a wall
    assert optimal_primitives(layout, start=(1, 1)) == 29


def test_diameter_matches_all_pairs_bfs():
    rng = np.random.default_rng(0)
    checked = 0
    while checked < 40:
        walls = rng.random((9, 11)) < 0.3
        walls[0, :] = walls[-1, :] = walls[:, 0] = walls[:, -1] = True
        free = np.argwhere(~walls)
        if len(free) < 2:
            continue
        rows = tuple("".join("#" if w else "." for w in row) for row in walls)
        layout = Layout(rows=rows, gold=tuple(int(v) for v in free[0]))
        assert diameter(layout) == diameter_reference(layout)
        checked += 1
    thesis = load_layout("tdrl_mj/world/maps/thesis_table1.txt")
    assert diameter(thesis) == diameter_reference(thesis)
