"""A user's own map files as worlds (issue 16): placement with its documented fallback,
stable map names, `run --maps` with resume, `video --map`, and ``gym.make(layout=PATH)``."""

from __future__ import annotations

import json
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import tdrl_mj  # noqa: F401  (registers the Gymnasium ids)
from tdrl_mj.cli import main
from tdrl_mj.experiments.tasks import Task, make_tasks
from tdrl_mj.world.generate import (
    FROM_FILE,
    RELAXATIONS,
    admissible_cells,
    generate,
    place_on_map,
    place_task,
)
from tdrl_mj.world.layout import LayoutError, format_layout, parse_map
from tdrl_mj.world.mapfiles import MapFileError, MapSource, load_map, load_maps
from tdrl_mj.world.paths import bfs_distances, diameter

CORRIDORS = Path(__file__).parent / "data" / "corridors.txt"
"""A ring of one-cell corridors: every free cell is a subgoal, a wall middle or a centre."""
TWO_ROOMS = ("#########\n#...#...#\n#...#...#\n#.......#\n#...#...#\n#...#...#\n"
             "#########\n")
ID = re.compile(r"^(corridors|rooms)-[0-9a-f]{6}-s\d{4}-[TN]$")


def _distance(layout, a, b) -> int:
    return int(bfs_distances(layout, a)[b])


# --------------------------------------------------------------------------- placement
def test_a_corridors_only_map_fails_place_task_but_places_with_the_fallback():
    parsed = parse_map(CORRIDORS.read_text())
    with pytest.raises(LayoutError, match="no admissible"):
        place_task(parsed.rows, np.random.default_rng(0), min_fraction=0)
    placed = place_on_map(parsed, np.random.default_rng(0))
    assert placed.rule == "subgoals-allowed"  # centres and wall middles did not suffice
    layout = parsed.layout(start=placed.start, gold=placed.gold)
    assert admissible_cells(layout) == []
    assert _distance(layout, placed.gold, placed.start) >= 0.6 * diameter(layout)


def test_on_a_thesis_style_map_the_fallback_is_place_task_itself():
    layout = generate("M5", 3)
    parsed = parse_map(format_layout(layout).replace("S", ".").replace("G", "."))
    placed = place_on_map(parsed, np.random.default_rng(7))
    assert placed.rule == RELAXATIONS[0] == "thesis"
    assert (placed.start, placed.gold) == place_task(layout, np.random.default_rng(7))


def test_the_last_resort_is_a_farthest_pair():
    parsed = parse_map(CORRIDORS.read_text())
    placed = place_on_map(parsed, np.random.default_rng(0), max_tries=0)  # every step fails
    layout = parsed.layout(start=placed.start, gold=placed.gold)
    assert placed.rule == "farthest-pair"
    assert _distance(layout, placed.gold, placed.start) == diameter(layout)


def test_cells_the_file_gives_are_kept():
    both = parse_map(TWO_ROOMS.replace("#...#...#\n#########", "#S..#..G#\n#########"))
    assert place_on_map(both, np.random.default_rng(0)).rule == FROM_FILE
    gold_only = parse_map(TWO_ROOMS.replace("#...#...#\n#########", "#...#..G#\n#########"))
    starts = set()
    for seed in range(6):
        placed = place_on_map(gold_only, np.random.default_rng(seed))
        assert placed.gold == gold_only.gold and placed.rule == "thesis"
        starts.add(placed.start)
    assert len(starts) > 1  # the seed draws the start
    start_only = parse_map(TWO_ROOMS.replace("#...#...#\n#########", "#S..#...#\n#########"))
    placed = place_on_map(start_only, np.random.default_rng(0))
    assert placed.start == start_only.start and placed.gold != placed.start
    far = place_on_map(gold_only, np.random.default_rng(0), min_fraction=5.0)
    layout = gold_only.layout(start=far.start, gold=far.gold)
    assert far.rule == "farthest-pair"
    assert _distance(layout, far.gold, far.start) == max(
        d for d in bfs_distances(layout, far.gold).ravel().tolist() if d < 10**6)


def test_placement_is_deterministic_from_the_seed():
    parsed = parse_map(CORRIDORS.read_text())
    runs = [place_on_map(parsed, np.random.default_rng(3)) for _ in range(2)]
    assert runs[0] == runs[1]


@pytest.mark.parametrize(("text", "where", "what"), [
    ("#####\n#G#.#\n#####\n", ":2:2:", "walled in"),
    ("#####\n#.#.#\n#####\n", ":1:1:", "no two connected free cells"),
    ("#####\n#S#G#\n#####\n", ":2:4:", "unreachable"),
])
def test_a_map_that_holds_no_task_is_one_line_naming_the_cell(tmp_path, text, where, what):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(LayoutError, match=what) as info:
        load_map(path)
    assert f"{path}{where}" in str(info.value) and "\n" not in str(info.value)


# --------------------------------------------------------------------------- names
def test_map_names_follow_the_file_name_and_content(tmp_path):
    a = MapSource.from_text(CORRIDORS.read_text(), "corridors")
    assert re.fullmatch(r"corridors-[0-9a-f]{6}", a.name)
    assert MapSource.from_text(CORRIDORS.read_text(), "ring").name != a.name
    edited = CORRIDORS.read_text().replace("#.#######.#\n#.#######.#", "#.#######.#\n#...#####.#")
    assert MapSource.from_text(edited, "corridors").name != a.name
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "corridors.txt").write_text(CORRIDORS.read_text())
    (tmp_path / "y.md").write_text("not a map")  # not matched by the folder's globs
    assert [m.name for m in load_maps([str(tmp_path / "x"), str(CORRIDORS)])] == [a.name]
    with pytest.raises(MapFileError, match="no map files"):
        load_maps([str(tmp_path)])


def test_map_tasks_round_robin_with_families_and_round_trip_through_records():
    source = load_map(CORRIDORS)
    slots = make_tasks(["M1"], 4, 0, maps=[source])
    assert [s.task.id for s in slots] == [
        "M1-s0000-N", f"{source.name}-s0001-N", "M1-s0002-T", f"{source.name}-s0003-T"]
    task = slots[3].task
    data = task.to_dict()
    assert data["map"]["placement"] == "subgoals-allowed"
    normal = Task(source.name, 3, False, source).layout()
    assert task.layout().start == normal.gold and task.layout().gold == normal.start
    read = Task.from_dict(json.loads(json.dumps(data)))  # as a record is read back
    assert read == task and read.id == task.id and read.layout() == task.layout()


# --------------------------------------------------------------------------- commands
def test_run_maps_writes_stable_ids_and_resumes(tmp_path, capsys):
    maps = tmp_path / "maps"
    maps.mkdir()
    (maps / "corridors.txt").write_text(CORRIDORS.read_text())
    (maps / "rooms.map").write_text(TWO_ROOMS)
    out = tmp_path / "out"
    argv = ["run", "--method", "ql", "--maps", str(maps), "--runs", "4", "--episodes", "2",
            "--backend", "grid", "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    assert "4 runs done now, 0 were already done" in capsys.readouterr().out
    records = sorted((out / "runs" / "ql").glob("*.json"))
    assert len(records) == 4 and all(ID.match(p.stem) for p in records)
    rules = {json.loads(p.read_text())["task"]["map"]["placement"] for p in records}
    assert rules == {"subgoals-allowed", "thesis"}
    assert main(argv) == 0
    assert "0 runs done now, 4 were already done" in capsys.readouterr().out
    (maps / "rooms.map").write_text(TWO_ROOMS.replace("#...#...#\n#########",
                                                      "#...#..G#\n#########"))
    assert main(argv) == 2  # an edited map is another map: never mixed into this sweep
    assert "maps differ" in capsys.readouterr().err


def test_video_films_a_map_file_task(tmp_path, capsys):
    out = tmp_path / "v.mp4"
    source = load_map(CORRIDORS)
    argv = ["video", "--method", "ql", "--map", str(CORRIDORS), "--task",
            f"{source.name}-s0003-T", "--backend", "grid", "--out", str(out),
            "--seconds-max", "1", "--size", "64x48"]
    assert main(argv) == 0
    assert out.stat().st_size > 0 and f"{source.name}-s0003-T" in capsys.readouterr().out


@pytest.mark.parametrize("env_id", ["tdrl_mj/ForagingGrid-v0", "tdrl_mj/Foraging-v0"])
def test_gym_make_with_a_map_file_resets_and_steps(env_id):
    env = gym.make(env_id, layout=str(CORRIDORS))
    obs, info = env.reset(seed=0)
    expected = load_map(CORRIDORS).task(0)[0]
    assert info["layout"] == expected.name and info["start"] == expected.start
    assert tuple(obs["cell"]) == expected.start
    _, reward, *_ = env.step(0)
    assert reward == pytest.approx(-0.01)
    env.close()


def test_gym_make_refuses_a_bad_map_file_at_make_time(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("#####\n#G?.#\n#####\n")
    with pytest.raises(LayoutError, match=re.escape(f"{bad}:2:3:")):
        gym.make("tdrl_mj/ForagingGrid-v0", layout=bad)
    with pytest.raises(ValueError, match="neither a named layout"):
        gym.make("tdrl_mj/ForagingGrid-v0", layout=str(tmp_path / "missing.txt"))
