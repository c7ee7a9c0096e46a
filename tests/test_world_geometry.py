"""Line of sight and the feature vector, against hand-checked cases and the slow reference."""

import math

import numpy as np
import pytest

from tdrl_mj.world.features import PLACEHOLDER_ANGLE, FeatureLayout, feature_vector
from tdrl_mj.world.geometry import (
    cell_center,
    cell_centers,
    cell_visibility,
    line_of_sight_reference,
    segment_square_chord,
    visibility_matrix,
)
from tdrl_mj.world.grid import GridWorld
from tdrl_mj.world.layout import parse_layout
from tdrl_mj.world.subgoals import Subgoal, SubgoalType


def _walls(text):
    return np.array([[ch == "#" for ch in row] for row in text.split()], dtype=bool)


def _sees(walls, a, b):
    rows = walls.shape[0]
    return line_of_sight_reference(walls, cell_center(a, rows), cell_center(b, rows))


def test_chord_lengths():
    assert segment_square_chord((0, 0.5), (2, 0.5), 1, 0) == pytest.approx(1.0)
    assert segment_square_chord((0, 0), (2, 2), 1, 0) == 0.0  # touches the corner (1, 1) only
    assert segment_square_chord((0, 0), (2, 2), 0, 0) == pytest.approx(math.sqrt(2))
    assert segment_square_chord((0, 0.5), (0.5, 0.5), 1, 0) == 0.0  # stops short


ROOM = """
#######
#.#...#
#.....#
#..#..#
#######
"""


def test_wall_between_blocks():
    walls = _walls(ROOM)
    assert not _sees(walls, (1, 1), (1, 3))      # the wall (1, 2) between
    assert _sees(walls, (2, 1), (2, 5))          # an open row


def test_grazing_a_corner_is_not_blocked():
    walls = _walls(ROOM)
    # (1, 1) -> (2, 2): the diagonal passes exactly through the corner of wall (1, 2).
    assert _sees(walls, (1, 1), (2, 2))
    # (2, 2) -> (3, 4) passes through the inside of wall (3, 3): blocked.
    assert not _sees(walls, (2, 2), (3, 4))
    # (3, 2) -> (2, 4): cuts 0.56 cell through the corner of wall (3, 3): blocked both ways.
    assert not _sees(walls, (3, 2), (2, 4)) and not _sees(walls, (2, 4), (3, 2))


def test_line_of_sight_is_symmetric_and_fast_equals_reference():
    rng = np.random.default_rng(1)
    for _ in range(6):
        walls = rng.random((9, 9)) < 0.25
        walls[0, :] = walls[-1, :] = walls[:, 0] = walls[:, -1] = True
        free = [tuple(int(v) for v in c) for c in np.argwhere(~walls)]
        pts = cell_centers(free, 9)
        fast = visibility_matrix(walls, pts, pts)
        assert (fast == fast.T).all()
        for i, a in enumerate(free):
            for j, b in enumerate(free):
                assert fast[i, j] == _sees(walls, a, b), (a, b)


@pytest.mark.parametrize("seed", range(8))
def test_cell_visibility_equals_the_point_path_and_the_reference(seed):
    """The per-offset lookup against the Liang–Barsky paths, wall cells as ends included,
    on maps of odd shapes (the offset table is cached per shape)."""
    rng = np.random.default_rng(seed)
    rows, cols = (int(v) for v in rng.integers(4, 13, size=2))
    walls = rng.random((rows, cols)) < 0.3
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    targets = [cells[int(i)] for i in rng.choice(len(cells), size=12, replace=False)]
    fast = cell_visibility(walls, cells, targets)
    points = visibility_matrix(walls, cell_centers(cells, rows), cell_centers(targets, rows))
    np.testing.assert_array_equal(fast, points)
    for i, a in enumerate(cells[::5]):
        for j, b in enumerate(targets):
            assert fast[5 * i, j] == _sees(walls, a, b), (a, b)


def test_cell_visibility_on_a_big_generated_map():
    from tdrl_mj.world.generate import generate
    from tdrl_mj.world.subgoals import extract_subgoals
    layout = generate("M10", 1, size=33)
    rows = layout.shape[0]
    subgoal_cells = [s.cell for s in extract_subgoals(layout)]
    fast = cell_visibility(layout.walls, layout.free_cells, subgoal_cells)
    slow = visibility_matrix(layout.walls, cell_centers(layout.free_cells, rows),
                             cell_centers(subgoal_cells, rows))
    np.testing.assert_array_equal(fast, slow)
    assert 0 < fast.sum() < fast.size


def test_cell_visibility_of_nothing():
    walls = np.zeros((5, 5), dtype=bool)
    assert cell_visibility(walls, [], [(1, 1)]).shape == (0, 1)
    assert cell_visibility(walls, [(1, 1)], []).shape == (1, 0)


def test_placeholders_when_nothing_is_visible():
    fl = FeatureLayout()
    vec = feature_vector((0.5, 0.5), [], fl, placeholder_distance=24.0)
    assert vec.shape == (18,)
    assert (vec[0::2] == 24.0).all() and np.allclose(vec[1::2], PLACEHOLDER_ANGLE)


def test_features_nearest_first_per_type():
    fl = FeatureLayout()
    doors = [Subgoal(i, SubgoalType.DOOR, (0, 0)) for i in (1, 2, 3, 4)]
    points = [(5.0, 0.0), (0.0, 2.0), (-1.0, 0.0), (0.0, -3.0)]
    gold = Subgoal(9, SubgoalType.GOLD, (0, 0))
    visible = [*zip(doors, points, strict=True), (gold, (1.0, 1.0))]
    vec = feature_vector((0.0, 0.0), visible, fl, 30.0)
    assert vec[0] == pytest.approx(math.sqrt(2)) and vec[1] == pytest.approx(math.pi / 4)
    assert list(vec[2:8:2]) == [1.0, 2.0, 3.0]  # the 5-away door drops out: 3 slots
    assert vec[3] == pytest.approx(math.pi) and vec[5] == pytest.approx(math.pi / 2)
    assert (vec[8::2] == 30.0).all()  # no corners visible


def test_grid_features_see_only_visible_instances():
    layout = parse_layout("""\
#########
#S..#...#
#...#.G.#
#.......#
#########
""")
    world = GridWorld(layout)
    visible_cells = {s.cell for s in world.visible_subgoals((1, 1))}
    assert (2, 6) not in visible_cells  # the gold is behind the wall
    assert world.features((1, 1))[0] == pytest.approx(math.hypot(9, 5))  # placeholder
    assert world.features((3, 6))[0] == pytest.approx(1.0)  # gold one cell north
    assert world.features((3, 6))[1] == pytest.approx(math.pi / 2)
