"""The grid model's dynamics and subgoal extraction."""

from tdrl_mj.world.actions import Action
from tdrl_mj.world.grid import GridWorld
from tdrl_mj.world.layout import load_layout, parse_layout
from tdrl_mj.world.subgoals import SubgoalType, door_chains, extract_subgoals

TWO_ROOMS = """\
#######
#S..#.#
#.....#
#...#G#
#######
"""


def test_moves_walls_and_grab():
    world = GridWorld(parse_layout(TWO_ROOMS))
    assert world.reset() == (1, 1)
    step = world.step(Action.NORTH)
    assert step.cell == (1, 1) and step.blocked and not step.grabbed
    assert world.step(Action.GRAB).grabbed is False
    for action in (Action.SOUTH, Action.EAST, Action.EAST, Action.EAST, Action.EAST):
        step = world.step(action)
        assert not step.blocked
    assert world.cell == (2, 5)
    assert world.step(Action.SOUTH).cell == (3, 5)
    assert world.step(Action.GRAB).grabbed


def test_door_and_corner_rules():
    layout = parse_layout(TWO_ROOMS)
    kinds = {s.cell: s.kind for s in extract_subgoals(layout, split_corners=True)}
    assert kinds[(2, 4)] is SubgoalType.DOOR
    assert kinds[(1, 1)] is SubgoalType.CONCAVE_CORNER
    assert kinds[(3, 5)] is SubgoalType.GOLD
    assert kinds.get((2, 2)) is None  # open floor
    chains = door_chains(layout)
    assert [(c, len(r)) for c, r in chains] == [([(2, 4)], 2)]
    unsplit = {s.kind for s in extract_subgoals(layout)}
    assert SubgoalType.CORNER in unsplit and SubgoalType.CONVEX_CORNER not in unsplit


def test_ids_are_row_major_from_one():
    subgoals = extract_subgoals(parse_layout(TWO_ROOMS))
    assert [s.id for s in subgoals] == list(range(1, len(subgoals) + 1))
    assert [s.cell for s in subgoals] == sorted(s.cell for s in subgoals)


def test_thesis_numbering_is_kept():
    layout = load_layout("tdrl_mj/world/maps/thesis_table1.txt")
    by_id = {s.id: s for s in extract_subgoals(layout)}
    assert sorted(by_id) == list(range(1, 27))
    assert by_id[15].kind is SubgoalType.GOLD and by_id[15].cell == (9, 9)
    # The map itself says 7 and 25 are doorways (see the notes of thesis_table1.txt).
    assert {i for i, s in by_id.items() if s.kind is SubgoalType.DOOR} == {7, 11, 17, 18, 25}
