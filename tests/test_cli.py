"""The command line end to end: map show, bad input, the demo on a tiny grid profile."""

from pathlib import Path

import pytest

from tdrl_mj.cli import main


def test_map_show_marks_subgoals(capsys):
    assert main(["map", "show", "M1", "--seed", "0"]) == 0
    out = capsys.readouterr().out
    assert "D" in out and "G" in out and "S" in out and "optimal primitives" in out


def test_map_show_thesis_world(capsys):
    assert main(["map", "show", "thesis_table1", "--split"]) == 0
    out = capsys.readouterr().out
    assert "door 5" in out and "gold 1" in out


@pytest.mark.parametrize("argv", [["map", "show", "M11"], ["demo", "--runs", "0"]])
def test_bad_input_is_one_line_and_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("tdrl-mj: error: ") and err.count("\n") == 1


def test_demo_runs_on_a_tiny_grid_profile(tmp_path: Path, capsys):
    argv = ["demo", "--backend", "grid", "--runs", "2", "--episodes", "2", "--no-video",
            "--out", str(tmp_path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "median first-episode primitives" in out
    assert (tmp_path / "learning_curve.png").stat().st_size > 1000


def test_every_command_module_registers_its_command():
    """`main` imports only the subcommand asked for: each module in `COMMANDS` is of the
    command layer and registers exactly that name; with no command, all are registered."""
    from tdrl_mj.cli import COMMANDS, build_parser

    for name, module in COMMANDS.items():
        assert module.startswith("tdrl_mj.cli.")
        choices = build_parser([name])._subparsers._group_actions[0].choices
        assert list(choices) == [name]
    assert list(build_parser()._subparsers._group_actions[0].choices) == list(COMMANDS)


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert all(name in out for name in ("map", "run", "train-priors", "reproduce", "video"))
