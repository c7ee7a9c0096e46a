"""The ASCII format: round trips, and every bad input named by line and column."""

import subprocess
import sys

import pytest

from tdrl_mj.world.layout import Layout, LayoutError, format_layout, load_layout, parse_layout

TWO_ROOMS = """\
#######
#S..#.#
#.....#
#...#G#
#######
"""


def test_round_trip_plain():
    layout = parse_layout(TWO_ROOMS)
    assert layout.start == (1, 1) and layout.gold == (3, 5)
    assert format_layout(layout) == TWO_ROOMS
    assert parse_layout(format_layout(layout)) == layout


def test_start_is_optional():
    layout = parse_layout(TWO_ROOMS.replace("S", "."))
    assert layout.start is None
    assert format_layout(layout) == TWO_ROOMS.replace("S", ".")


def test_walls_array_is_read_only():
    layout = parse_layout(TWO_ROOMS)
    assert layout.walls.shape == (5, 7) and layout.walls[0].all()
    with pytest.raises(ValueError):
        layout.walls[1, 1] = True


def test_sectioned_file_keeps_instances_and_extras():
    layout = load_layout("tdrl_mj/world/maps/thesis_table1.txt")
    assert layout.shape == (17, 17) and layout.gold == (9, 9)
    assert len(layout.annotations) == 26
    assert dict(layout.extras)["table2"].count("27") == 1


@pytest.mark.parametrize(("text", "line", "column", "needle"), [
    ("#####\n#S.G#\n##x##\n", 3, 3, "unknown character"),
    ("#####\n#S.G#\n####\n", 3, 5, "ragged"),
    ("#####\n#S..#\n#####\n", 1, 1, "missing gold"),
    ("#####\n#SGG#\n#####\n", 2, 4, "repeated gold"),
    ("#####\n#SSG#\n#####\n", 2, 3, "repeated start"),
    ("#####\n.S.G#\n#####\n", 2, 1, "open border"),
    ("#####\n#S#G#\n#####\n", 2, 4, "unreachable"),
    ("###\n#G#\n", 1, 1, "at least 3x3"),
    ("##\n#G\n##\n", 1, 1, "at least 3x3"),
])
def test_bad_input_names_line_and_column(text, line, column, needle):
    with pytest.raises(LayoutError) as info:
        parse_layout(text, source="bad.txt")
    assert (info.value.line, info.value.column) == (line, column)
    assert needle in str(info.value)
    assert str(info.value).startswith(f"bad.txt:{line}:{column}: ")
    assert "\n" not in str(info.value)


def test_line_numbers_count_the_section_preamble(tmp_path):
    path = tmp_path / "m.txt"
    path.write_text("# comment\n\n[map]\n#####\n#S.G#\n#.?.#\n#####\n")
    with pytest.raises(LayoutError) as info:
        load_layout(str(path))
    assert (info.value.line, info.value.column) == (6, 3)


def test_programmatic_construction_is_validated():
    with pytest.raises(LayoutError, match="not a free cell"):
        Layout(rows=("#####", "#...#", "#####"), gold=(0, 0))
    with pytest.raises(LayoutError, match="same cell"):
        Layout(rows=("#####", "#...#", "#####"), gold=(1, 1), start=(1, 1))


def test_transposed_swaps_start_and_gold():
    layout = parse_layout(TWO_ROOMS)
    flipped = layout.transposed()
    assert (flipped.start, flipped.gold) == (layout.gold, layout.start)
    assert flipped.transposed() == layout


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "tdrl_mj.cli", *args], capture_output=True,
                          text=True, timeout=120)


def test_map_check_cli(tmp_path):
    good = tmp_path / "good.txt"
    good.write_text(TWO_ROOMS)
    ok = _cli("map", "check", str(good))
    assert ok.returncode == 0 and "ok" in ok.stdout
    bad = tmp_path / "bad.txt"
    bad.write_text("#####\n#S#G#\n#####\n")
    result = _cli("map", "check", str(bad))
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1
    assert f"{bad}:2:4:" in result.stderr and "unreachable" in result.stderr
