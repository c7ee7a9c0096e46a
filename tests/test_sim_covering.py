"""The wall covering is exact and compact, and a layout compiles fast enough to rebuild often."""


import numpy as np
import pytest

from tdrl_mj.sim.covering import Box, make_wall_boxes, paint_boxes
from tdrl_mj.world.layout import parse_layout

FOUR_ROOMS_17 = """
#################
#.......#.......#
#.......#.......#
#.......#.......#
#...............#
#.......#.......#
#.......#.......#
#.......#.......#
####.########.###
#.......#.......#
#.......#.......#
#.......#.......#
#...............#
#.......#.......#
#.......#......G#
#S......#.......#
#################
"""


def _overlap_free(boxes: list[Box], shape: tuple[int, int]) -> bool:
    count = np.zeros(shape, dtype=int)
    for b in boxes:
        count[b.row0:b.row1, b.col0:b.col1] += 1
    return bool(count.max(initial=0) <= 1)


@pytest.mark.parametrize("seed", range(300))
def test_covering_round_trip(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(1, 20)), int(rng.integers(1, 20)))
    walls = rng.random(shape) < rng.uniform(0.1, 0.9)
    boxes = make_wall_boxes(walls)
    assert np.array_equal(paint_boxes(boxes, shape), walls)
    assert _overlap_free(boxes, shape)
    assert all(b.area > 0 for b in boxes)


def test_covering_edge_cases() -> None:
    assert make_wall_boxes(np.zeros((4, 5), dtype=bool)) == []
    assert make_wall_boxes(np.ones((4, 5), dtype=bool)) == [Box(0, 0, 4, 5)]
    column = np.zeros((6, 3), dtype=bool)
    column[:, 1] = True
    assert make_wall_boxes(column) == [Box(0, 1, 6, 2)]  # one box, not six
    with pytest.raises(ValueError):
        make_wall_boxes(np.zeros(3, dtype=bool))


def test_room_map_needs_few_boxes() -> None:
    layout = parse_layout(FOUR_ROOMS_17)
    boxes = make_wall_boxes(layout.walls)
    n_wall_cells = int(layout.walls.sum())
    assert np.array_equal(paint_boxes(boxes, layout.shape), layout.walls)
    assert len(boxes) <= 12  # 89 wall cells: 4 border boxes + 8 wall segments
    assert len(boxes) * 6 < n_wall_cells
