"""Map families, start/gold placement, and the fast structural code they run on.

Golden files are rewritten by ``python scripts/update_golden_layouts.py`` (review the diff).
The invariant tests check the placement rules against slow, obviously right references
written here, so the fast bitboard code in `generate` is not its own judge.
"""

from __future__ import annotations

import importlib.util
import random
from pathlib import Path

import numpy as np
import pytest

from tdrl_mj.world import generate as gen
from tdrl_mj.world.generate import (
    FAMILIES,
    NAMED_LAYOUTS,
    Family,
    generate,
    generate_layout,
    middle_of_wall,
    named_layout,
    place_task,
    room_centres,
)
from tdrl_mj.world.layout import Layout, LayoutError, format_layout, reachable_from
from tdrl_mj.world.paths import (
    GridBits,
    bfs_distances,
    bfs_distances_reference,
    diameter,
    diameter_reference,
)
from tdrl_mj.world.subgoals import (
    classify_cells,
    classify_cells_reference,
    door_chains,
    door_chains_reference,
    rooms,
    rooms_reference,
)

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden"
SEEDS = 500
REFERENCE_SEEDS = 40


def _load_update_script():
    spec = importlib.util.spec_from_file_location(
        "update_golden_layouts", ROOT / "scripts" / "update_golden_layouts.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# --------------------------------------------------------------------------- references
def middle_of_wall_reference(walls: np.ndarray) -> set[tuple[int, int]]:
    """Walk every maximal run of free cells sharing a wall side; keep its middle cell(s)."""
    height, width = walls.shape

    def is_wall(r, c):
        return not (0 <= r < height and 0 <= c < width) or walls[r, c]

    out = set()
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        step = (0, 1) if dr else (1, 0)

        def member(r, c, dr=dr, dc=dc):
            return 0 <= r < height and 0 <= c < width and not walls[r, c] \
                and is_wall(r + dr, c + dc)

        for r in range(height):
            for c in range(width):
                if member(r, c) and not member(r - step[0], c - step[1]):
                    run = [(r, c)]
                    while member(run[-1][0] + step[0], run[-1][1] + step[1]):
                        run.append((run[-1][0] + step[0], run[-1][1] + step[1]))
                    out.update({run[(len(run) - 1) // 2], run[len(run) // 2]})
    return out


def room_centres_reference(layout: Layout) -> set[tuple[int, int]]:
    """Per room, the cells at the least Euclidean distance from its centroid (with a
    tolerance for float ties)."""
    by_room: dict[int, list[tuple[int, int]]] = {}
    for cell, index in rooms_reference(layout).items():
        by_room.setdefault(index, []).append(cell)
    out = set()
    for cells in by_room.values():
        cr = sum(r for r, _ in cells) / len(cells)
        cc = sum(c for _, c in cells) / len(cells)
        dist = {cell: (cell[0] - cr) ** 2 + (cell[1] - cc) ** 2 for cell in cells}
        best = min(dist.values())
        out.update(cell for cell, d in dist.items() if d <= best + 1e-9)
    return out


def connected(layout: Layout) -> bool:
    return reachable_from(layout, layout.gold) == set(layout.free_cells)


def diagonal_contacts(walls: np.ndarray) -> list[tuple[int, int]]:
    """Top-left cells of 2x2 squares whose two walls touch only at a corner."""
    out = []
    for r in range(walls.shape[0] - 1):
        for c in range(walls.shape[1] - 1):
            a, b, d, e = walls[r, c], walls[r, c + 1], walls[r + 1, c], walls[r + 1, c + 1]
            if (a and e and not b and not d) or (b and d and not a and not e):
                out.append((r, c))
    return out


def real_rooms(layout: Layout, least: int = 4) -> int:
    """Rooms of at least `least` cells (a dead end's blind cell is a room of one)."""
    sizes: dict[int, int] = {}
    for index in rooms(layout).values():
        sizes[index] = sizes.get(index, 0) + 1
    return sum(1 for n in sizes.values() if n >= least)


def random_layout(rng: np.random.Generator) -> Layout | None:
    height, width = (int(x) for x in rng.integers(3, 19, size=2))
    walls = rng.random((height, width)) < rng.random() * 0.6
    walls[0, :] = walls[-1, :] = walls[:, 0] = walls[:, -1] = True
    free = np.argwhere(~walls)
    if not len(free):
        return None
    rows = tuple("".join("#" if w else "." for w in row) for row in walls)
    return Layout(rows=rows, gold=tuple(int(x) for x in free[0]))


# --------------------------------------------------------------------------- the registry
def test_ten_families_with_one_line_docs_listed_in_the_module_docstring():
    assert list(FAMILIES) == [f"M{k}" for k in range(1, 11)]
    for name, family in FAMILIES.items():
        assert isinstance(family, Family) and family.name == name and callable(family.build)
        assert family.doc and "\n" not in family.doc
        assert f"\n- {name}: {family.doc}.\n" in gen.__doc__
    assert NAMED_LAYOUTS == ("thesis_table1",)


def test_unknown_family_is_a_value_error_naming_the_known_ones():
    with pytest.raises(ValueError, match="M1, M2"):
        generate("M11", 0)
    with pytest.raises(ValueError, match="thesis_table1"):
        named_layout("nope")


@pytest.mark.parametrize("size", [0, 3, 6])
def test_too_small_sizes_are_layout_errors(size):
    for name in FAMILIES:
        with pytest.raises(LayoutError, match="at least 7"):
            generate(name, 0, size=size)


def test_a_family_below_its_minimum_size_says_so():
    with pytest.raises(LayoutError, match="M10 needs size >= 17"):
        generate("M10", 0, size=15)


@pytest.mark.parametrize("name", list(FAMILIES))
def test_other_sizes(name):
    recipe = FAMILIES[name].build.recipe
    for size in (recipe.min_size, recipe.min_size + 1, 21, 25):
        for seed in range(5):
            layout = generate(name, seed, size=size)
            assert layout.shape == (size, size)
            assert connected(layout)
            assert all(len(touched) >= 2 for _, touched in door_chains(layout))


# --------------------------------------------------------------------------- determinism
GOLDEN_CASES = [(name, seed) for name in FAMILIES for seed in (0, 1, 2)] + [("thesis_table1", 0)]


@pytest.mark.parametrize(("name", "seed"), GOLDEN_CASES)
def test_golden_layouts(name, seed):
    path = GOLDEN / f"{name}_seed{seed}.txt"
    layout = named_layout(name, seed=seed) if name in NAMED_LAYOUTS else generate(name, seed)
    assert path.exists(), "run: python scripts/update_golden_layouts.py"
    assert format_layout(layout) == path.read_text(encoding="utf-8"), (
        f"{path.name} changed; if intended, run scripts/update_golden_layouts.py")


def test_update_script_writes_exactly_the_golden_files():
    texts = _load_update_script().golden_texts()
    ours = [*GOLDEN.glob("M*_seed*.txt"), *GOLDEN.glob("thesis_table1_seed*.txt")]
    assert sorted(texts) == sorted(p.name for p in ours)
    assert all(text == (GOLDEN / name).read_text(encoding="utf-8")
               for name, text in texts.items())


@pytest.mark.parametrize("name", list(FAMILIES))
def test_same_seed_same_layout_and_seeds_differ(name):
    assert generate(name, 7) == generate(name, 7)
    pairs = [(format_layout(generate(name, 2 * k)), format_layout(generate(name, 2 * k + 1)))
             for k in range(200)]
    assert sum(a != b for a, b in pairs) >= 0.95 * len(pairs)


@pytest.mark.parametrize("name", ["M1", "M6", "M10"])
def test_generate_layout_is_build_then_place_task(name):
    for seed in range(10):
        layout = generate_layout(name, np.random.default_rng(seed))
        rng = np.random.default_rng(seed)
        rows = FAMILIES[name].build(rng, 17)
        start, gold = place_task(rows, rng)
        assert layout == Layout(rows=rows, gold=gold, start=start, family=name, seed=None)


def test_no_global_random_state_is_touched():
    np_state, py_state = np.random.get_state(), random.getstate()
    for name in FAMILIES:
        generate(name, 3)
    named_layout("thesis_table1", seed=3)
    after = np.random.get_state()
    assert all(np.array_equal(a, b) for a, b in zip(np_state, after, strict=True))
    assert random.getstate() == py_state


# --------------------------------------------------------------------------- invariants
def _check_task(layout: Layout) -> None:
    start, gold = layout.start, layout.gold
    dist = bfs_distances(layout, gold)
    assert dist[start] >= 0.6 * diameter(layout), (layout.label, dist[start])
    kinds = classify_cells(layout.walls)
    middle = middle_of_wall(layout.walls)
    centres = room_centres(layout)
    for cell in (start, gold):
        assert cell not in kinds, (layout.label, cell, kinds[cell])
        assert not middle[cell], (layout.label, cell)
        assert cell not in centres, (layout.label, cell)


@pytest.mark.parametrize("name", list(FAMILIES))
def test_invariants_over_many_seeds(name):
    for seed in range(SEEDS):
        layout = generate(name, seed)
        walls = layout.walls
        assert walls[0].all() and walls[-1].all() and walls[:, 0].all() and walls[:, -1].all()
        assert connected(layout), layout.label
        assert not diagonal_contacts(walls), layout.label
        _check_task(layout)
        chains = door_chains(layout)
        assert all(len(touched) >= 2 for _, touched in chains), (layout.label, chains)
        if name == "M1":
            assert len(set(rooms(layout).values())) == 2 and len(chains) == 1
        if name == "M10":
            assert real_rooms(layout) >= 6, layout.label


@pytest.mark.parametrize("name", list(FAMILIES))
def test_placement_rules_against_the_references(name):
    for seed in range(REFERENCE_SEEDS):
        layout = generate(name, seed)
        middle = middle_of_wall_reference(layout.walls)
        centres = room_centres_reference(layout)
        kinds = classify_cells_reference(layout.walls)
        assert set(map(tuple, np.argwhere(middle_of_wall(layout.walls)))) == middle
        assert room_centres(layout) == centres
        for cell in (layout.start, layout.gold):
            assert cell not in kinds and cell not in middle and cell not in centres
        assert bfs_distances_reference(layout, layout.gold)[layout.start] \
            >= 0.6 * diameter(layout)


@pytest.mark.parametrize("name", list(FAMILIES))
def test_transposed_swaps_start_and_gold(name):
    for seed in range(5):
        plain, swapped = generate(name, seed), generate(name, seed, transposed=True)
        assert swapped.rows == plain.rows
        assert (swapped.start, swapped.gold) == (plain.gold, plain.start)


def test_family_build_gives_valid_wall_rows():
    rng = np.random.default_rng(0)
    for name, family in FAMILIES.items():
        rows = family.build(rng, 17)
        assert len(rows) == 17 and {len(r) for r in rows} == {17}
        assert set("".join(rows)) == {"#", "."}, name


# --------------------------------------------------------------------------- placement
def test_place_task_is_deterministic_and_takes_rows_or_layouts():
    layout = generate("M4", 0)
    a = place_task(layout, np.random.default_rng(5))
    b = place_task(layout.rows, np.random.default_rng(5))
    assert a == b
    placed = layout.with_task(start=a[0], gold=a[1])
    _check_task(placed)


def test_place_task_raises_when_no_pair_exists():
    rows = ("#####", "#...#", "#####")
    with pytest.raises(LayoutError, match="no admissible"):
        place_task(rows, np.random.default_rng(0))


def test_a_family_that_cannot_be_placed_raises_after_bounded_tries(monkeypatch):
    tiny = Family("X", "a room too small to place a task in",
                  lambda rng, size: ("#####", "#...#", "#####"))
    monkeypatch.setitem(FAMILIES, "X", tiny)
    with pytest.raises(LayoutError, match="no start/gold pair"):
        generate("X", 0)


def test_min_fraction_is_respected():
    layout = generate("M3", 1)
    for fraction in (0.3, 0.8):
        start, gold = place_task(layout, np.random.default_rng(1), min_fraction=fraction)
        assert bfs_distances(layout, gold)[start] >= fraction * diameter(layout)


# --------------------------------------------------------------------------- named layouts
def test_thesis_map_keeps_gold_and_annotations_and_places_a_far_start():
    layout = named_layout("thesis_table1", seed=0)
    assert layout.gold == (9, 9) and layout.name == "thesis_table1"
    assert len(layout.annotations) == 26
    assert any(a.label == 15 and a.cell == (9, 9) for a in layout.annotations)
    dist = bfs_distances(layout, layout.gold)
    assert dist[layout.start] >= 0.6 * diameter(layout)
    assert layout.start not in classify_cells(layout.walls)
    assert not middle_of_wall(layout.walls)[layout.start]
    assert layout.start not in room_centres(layout)
    swapped = named_layout("thesis_table1", seed=0, transposed=True)
    assert (swapped.start, swapped.gold) == (layout.gold, layout.start)
    starts = {named_layout("thesis_table1", seed=s).start for s in range(20)}
    assert len(starts) > 5


# --------------------------------------------------------------------------- fast == slow
def test_fast_structure_equals_the_references_on_random_grids():
    rng = np.random.default_rng(2024)
    checked = 0
    while checked < 300:
        layout = random_layout(rng)
        if layout is None:
            continue
        walls = layout.walls
        assert classify_cells(walls) == classify_cells_reference(walls)
        assert list(classify_cells(walls)) == list(classify_cells_reference(walls))
        assert rooms(layout) == rooms_reference(layout)
        assert door_chains(layout) == door_chains_reference(layout)
        for origin in (layout.gold, (0, 0)):
            assert np.array_equal(bfs_distances(layout, origin),
                                  bfs_distances_reference(layout, origin))
        if checked < 150:
            assert diameter(layout) == diameter_reference(layout)
        checked += 1


def test_fast_structure_equals_the_references_on_generated_maps():
    for name in FAMILIES:
        for seed in range(3):
            layout = generate(name, seed)
            assert classify_cells(layout.walls) == classify_cells_reference(layout.walls)
            assert rooms(layout) == rooms_reference(layout)
            assert door_chains(layout) == door_chains_reference(layout)
            assert diameter(layout) == diameter_reference(layout)


def test_classify_cells_on_open_border_arrays():
    rng = np.random.default_rng(7)
    for _ in range(200):
        walls = rng.random(tuple(rng.integers(1, 10, size=2))) < 0.4
        assert classify_cells(walls) == classify_cells_reference(walls)


def test_gridbits_round_trip():
    layout = generate("M9", 0)
    bits = GridBits(layout.walls)
    assert bits.cells(bits.free) == list(layout.free_cells)
    assert np.array_equal(bits.to_array(bits.wall), layout.walls)
    assert bits.pack(layout.walls) == bits.wall & bits.pack(np.ones(layout.shape, bool))


def test_bench_world_reports_every_family_and_the_grid():
    from tdrl_mj.world.bench import bench_world

    rows = bench_world(seconds_per_item=0.01)
    names = [name for name, _, _ in rows]
    assert names[:10] == [f"generate {name}" for name in FAMILIES]
    assert "gridworld step" in names and "gridworld step + features" in names
    assert "visibility 33x33, lookup speed-up" in names
    assert all(value > 0 for _, value, _ in rows)


def test_wall_check_rejects_accidental_doors_diagonal_contacts_and_islands():
    def valid(rows):
        return gen._Analysis.of_walls(np.array([[ch == "#" for ch in row] for row in rows])).valid

    assert valid(["#######", "#.....#", "#.....#", "#..#..#", "#.....#", "#.....#", "#######"])
    pillar_by_wall = ["#########", "#.......#", "#...#...#", "#.......#", "#.......#",
                      "#########"]
    diagonal = ["#######", "#.....#", "#..#..#", "#...#.#", "#.....#", "#######"]
    islands = ["#######", "#..#..#", "#..#..#", "#######"]
    assert not valid(pillar_by_wall) and not valid(diagonal) and not valid(islands)
