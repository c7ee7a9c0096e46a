"""Bad input, as a new user types it, for every subcommand (issue 15).

Each case must end with exit status 2, at most two lines on stderr, no traceback, and the
working directory (every default and given output location lies inside it) exactly as it
was: nothing written, nothing changed, no empty output folder. The commands run in-process
(`tdrl_mj.cli.main`); every case fails in its checks, before any training or run, so the
whole table takes seconds. A few cases run as a real subprocess, for the exit status.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tdrl_mj.cli import main

SHIPPED = Path(__file__).resolve().parents[1] / "tdrl_mj" / "priors" / "default"

RUN = ["run", "--method", "ql", "--families", "M9", "--runs", "1", "--episodes", "1",
       "--no-progress"]
TDRL = ["run", "--method", "tdrl", "--families", "M9", "--runs", "1", "--episodes", "1",
        "--out", "out", "--no-progress"]
SPLIT = [*TDRL[:2], "tdrl_split_corners", *TDRL[3:]]
VIDEO = ["video", "--backend", "grid", "--out", "v.mp4"]
TRAIN = ["train-priors", "--tasks", "2", "--epochs", "1", "--no-progress", "--out", "tp"]
REPRO = ["reproduce", "--quick", "--no-progress"]
DEMO = ["demo", "--backend", "grid", "--no-video"]


def _set(base: list[str], flag: str, value: str) -> list[str]:
    """`base` with `flag` set to `value` (replaced where it is there, else appended)."""
    out = list(base)
    if flag in out:
        out[out.index(flag) + 1] = value
        return out
    return [*out, flag, value]


def _bad(base: list[str], flag: str, values: list[str]) -> list[list[str]]:
    return [_set(base, flag, v) for v in values]


COUNTS = ["0", "-1", "x", "1.5", "", "1e9", "1000000000"]
SEEDS = ["-1", "x", str(2**31), "1.0"]
MAP_SIZES = ["4", "101", "100000", "x"]
SECONDS = ["inf", "nan", "Infinity", "-1", "x", "1e999"]

CASES: list[list[str]] = [
    # --- map show / map check
    ["map", "show", "M99"], ["map", "show", "thesis"], ["map", "show", ""],
    *_bad(["map", "show", "M1"], "--seed", SEEDS),
    *_bad(["map", "show", "M1"], "--size", MAP_SIZES),
    ["map", "check", "missing.map"], ["map", "check", "adir"], ["map", "check", "binary.map"],
    ["map", "check", "utf16.map"], ["map", "check", "latin1.map"], ["map", "check", "nul.map"],
    ["map", "check", "empty.map"], ["map", "check", "nogold.map"],
    ["map", "check", "badchar.map"], ["map", "check", "afile/x.map"],
    ["map", "check", "/dev/zero"], ["map", "check", "huge.map"], ["map", "check", "fifo.map"],
    ["map", "check", "unreach.map"], ["map", "check", "walled.map"],
    ["map", "check", "onecell.map"],
    # --- run: counts and sizes
    *_bad([*RUN, "--out", "out"], "--runs", COUNTS),
    *_bad([*RUN, "--out", "out"], "--episodes", ["0", "x", "100001"]),
    *_bad([*RUN, "--out", "out"], "--workers", ["0", "x", "5000"]),
    *_bad([*RUN, "--out", "out"], "--seed", SEEDS),
    *_bad([*RUN, "--out", "out"], "--size", MAP_SIZES),
    *_bad([*RUN, "--out", "out"], "--max-primitives", ["0", "x", "1000000000"]),
    *_bad([*RUN, "--out", "out"], "--video-every", ["0", "x", "-3"]),
    # --- run: names
    *_bad([*RUN, "--out", "out"], "--method", ["nope", "", ",", "ql,nope"]),
    *_bad([*RUN, "--out", "out"], "--families", ["M99", "", "M1-", "M8-M1x"]),
    *_bad([*RUN, "--out", "out"], "--backend", ["lego", ""]),
    *_bad([*RUN, "--out", "out"], "--executor", ["dask", ""]),
    [*RUN, "--out", "out", "--ray-address", "auto"],
    [*RUN, "--out", "out", "--executor", "ray", "--ray-address", "not an address"],
    [*RUN, "--out", "out", "--executor", "ray", "--ray-address", "127.0.0.1:1"],
    [*RUN, "--out", "out", "--executor", "ray", "--ray-address", "host:99999"],
    # --- run --maps: missing, empty or map-less folders, bad or task-less maps
    *_bad([*RUN, "--out", "out"], "--maps",
          ["missing_maps", "adir", "others", "mapdir_bad", "badchar.map", "unreach.map",
           "walled.map", "onecell.map", "binary.map", "fifo.map", "empty.map", "latin1.map"]),
    [*RUN[:3], *RUN[5:], "--out", "out", "--maps", "good.map", "missing.map"],
    # --- run: output paths (the default one included)
    _set(RUN, "--out", "afile"), _set(RUN, "--out", "afile/sub"),
    _set(RUN, "--out", "others"), [*RUN, "--families", "M9", "--runs", "0"],
    *_bad(RUN, "--out", ["man_garbage", "man_list", "man_noconfig", "man_badconfig",
                         "man_binary"]),
    # --- run: priors
    [*RUN, "--out", "out", "--priors", str(SHIPPED)],
    _set(TDRL, "--priors", "nopriors"), _set(TDRL, "--priors", "afile"),
    _set(TDRL, "--priors", "pr_trunc"), _set(TDRL, "--priors", "pr_random"),
    _set(TDRL, "--priors", "pr_badjson"), _set(TDRL, "--priors", "pr_list"),
    _set(TDRL, "--priors", "pr_nofields"), _set(TDRL, "--priors", "pr_noweights"),
    _set(TDRL, "--priors", "pr_format"), _set(TDRL, "--priors", "adir"),
    _set(TDRL, "--priors", str(SHIPPED / "split")),
    _set(SPLIT, "--priors", str(SHIPPED / "unsplit")),
    # --- video
    *_bad(VIDEO, "--seconds-max", SECONDS),
    *_bad(VIDEO, "--size", ["0x0", "320", "x240", "5000x5000", "-320x240", "320x240x1"]),
    *_bad(VIDEO, "--camera", ["side", ""]), *_bad(VIDEO, "--preset", ["slow"]),
    *_bad(VIDEO, "--codec", ["divx"]), *_bad(VIDEO, "--method", ["nope"]),
    *_bad(VIDEO, "--task", ["M9", "M99-s0001-T", "M9-s0001-X", ""]),
    *_bad(VIDEO, "--backend", ["lego"]), *_bad(VIDEO, "--train-backend", ["lego"]),
    *_bad(VIDEO, "--episodes-before", ["-1", "x", "1000000"]),
    *_bad(VIDEO, "--seed", ["-1", "x"]), *_bad(VIDEO, "--map-size", ["4", "101"]),
    *_bad(VIDEO, "--priors", ["pr_trunc", "nopriors"]),
    _set(_set(VIDEO, "--method", "ql"), "--priors", str(SHIPPED)),
    _set(VIDEO, "--out", "adir"), _set(VIDEO, "--out", "afile/v.mp4"),
    *_bad(VIDEO, "--map", ["missing.map", "adir", "badchar.map", "walled.map"]),
    _set(_set(VIDEO, "--map", "good.map"), "--task", "M9-s0001-T"),
    _set(_set(VIDEO, "--map", "good.map"), "--task", "good-000000-s0001-T"),
    # --- train-priors
    *_bad(TRAIN, "--tasks", ["0", "x", "1000000000", "10001"]),
    *_bad(TRAIN, "--seed", ["-1", "x"]), *_bad(TRAIN, "--variant", ["neither", ""]),
    *_bad(TRAIN, "--hidden", ["0", "19", "x"]), *_bad(TRAIN, "--epochs", ["0", "x", "1000000"]),
    *_bad(TRAIN, "--size", ["4", "101"]), *_bad(TRAIN, "--families", ["M99", ""]),
    _set(TRAIN, "--out", "afile"), _set(TRAIN, "--out", "afile/sub"),
    [*TRAIN, "--families", "M1", "--variant", "split"],
    # --- reproduce
    *_bad(REPRO, "--runs", ["0", "x", "1000000000"]), *_bad(REPRO, "--episodes", ["0", "x"]),
    *_bad(REPRO, "--workers", ["0", "x"]), *_bad(REPRO, "--backend", ["lego"]),
    *_bad(REPRO, "--executor", ["dask"]), *_bad(REPRO, "--seed", ["-1", "x"]),
    [*REPRO, "--ray-address", "auto"],
    *_bad([*REPRO, "--out", "rep"], "--priors",
          ["nopriors", "pr_trunc", "pr_random", "pr_badjson", str(SHIPPED / "unsplit")]),
    _set(REPRO, "--out", "afile"), _set(REPRO, "--out", "afile/sub"),
    _set(REPRO, "--out", "others"), _set(REPRO, "--out", "."),
    # --- demo
    *_bad(DEMO, "--runs", ["0", "x", "1000000000"]), *_bad(DEMO, "--episodes", ["0", "x"]),
    *_bad(DEMO, "--backend", ["lego"]), _set(DEMO, "--out", "afile"),
]


def _priors_copy(root: Path, name: str) -> Path:
    where = root / name
    shutil.copytree(SHIPPED / "unsplit", where)
    return where


def _workspace(root: Path) -> None:
    """The files the cases point at: bad maps, damaged priors, a file, a foreign folder."""
    (root / "afile").write_text("not a directory\n")
    (root / "adir").mkdir()
    (root / "others").mkdir()
    (root / "others" / "notes.txt").write_text("someone else's\n")
    for name, text in (("man_garbage", b'{"config": '), ("man_list", b"[]"),
                       ("man_noconfig", b'{"config": 5}'),
                       ("man_badconfig", b'{"config": {"methods": 5}}'),
                       ("man_binary", b"\xff\xfe\x00")):
        (root / name).mkdir()
        (root / name / "manifest.json").write_bytes(text)
    (root / "binary.map").write_bytes(b"\x00\xff\xfe\x01\x02binary")
    (root / "utf16.map").write_bytes("#####\n#G S#\n#####\n".encode("utf-16"))
    (root / "latin1.map").write_bytes("#####\n#G\xe9S#\n#####\n".encode("latin-1"))
    (root / "nul.map").write_bytes(b"#####\n#G\x00S#\n#####\n")
    (root / "empty.map").write_bytes(b"")
    (root / "huge.map").write_bytes(b"#" * 2_000_000)
    os.mkfifo(root / "fifo.map")
    (root / "nogold.map").write_text("#####\n#  S#\n#####\n")
    (root / "badchar.map").write_text("#####\n#G?S#\n#####\n")
    (root / "unreach.map").write_text("#####\n#G#S#\n#####\n")
    (root / "walled.map").write_text("#####\n#G#.#\n#####\n")
    (root / "onecell.map").write_text("#####\n#.#.#\n#####\n")
    (root / "good.map").write_text("######\n#....#\n#....#\n######\n")
    (root / "mapdir_bad").mkdir()
    (root / "mapdir_bad" / "a.txt").write_text("######\n#....#\n######\n")
    (root / "mapdir_bad" / "b.map").write_text("######\n#..G.#\n#...##\n")
    weights = (SHIPPED / "unsplit" / "weights.npz").read_bytes()
    _priors_copy(root, "pr_trunc").joinpath("weights.npz").write_bytes(weights[:100])
    _priors_copy(root, "pr_random").joinpath("weights.npz").write_bytes(os.urandom(600))
    _priors_copy(root, "pr_badjson").joinpath("manifest.json").write_text('{"format": ')
    _priors_copy(root, "pr_list").joinpath("manifest.json").write_text("[1, 2]")
    manifest = json.loads((SHIPPED / "unsplit" / "manifest.json").read_text())
    fieldless = {k: v for k, v in manifest.items() if k not in ("nets", "feature_layout")}
    _priors_copy(root, "pr_nofields").joinpath("manifest.json").write_text(json.dumps(fieldless))
    _priors_copy(root, "pr_noweights").joinpath("weights.npz").unlink()
    _priors_copy(root, "pr_format").joinpath("manifest.json").write_text('{"format": "x"}')


def _snapshot(root: Path) -> dict[str, tuple[int, int, int]]:
    """Every path under `root` with its size, mtime and mode: what 'nothing changed' means."""
    out = {}
    for path in sorted(root.rglob("*")):
        st = path.lstat()
        out[str(path.relative_to(root))] = (st.st_size, st.st_mtime_ns, st.st_mode)
    return out


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("bad_inputs")
    _workspace(root)
    return root


def test_the_table_is_big_enough() -> None:
    assert len(CASES) >= 100
    assert len({tuple(c) for c in CASES}) == len(CASES)


@pytest.mark.parametrize("argv", CASES, ids=[" ".join(c) for c in CASES])
def test_bad_input_is_one_line_and_exit_2(argv: list[str], workspace: Path,
                                           monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(workspace)
    before = _snapshot(workspace)
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2, err
    lines = err.strip().splitlines()
    assert 1 <= len(lines) <= 2, err
    assert "Traceback" not in err
    assert lines[-1].startswith("tdrl-mj") and " error: " in lines[-1], err
    assert _snapshot(workspace) == before


@pytest.mark.parametrize("argv", [["map", "check", "binary.map"],
                                  ["map", "show", "M1", "--size", "100000"],
                                  [*TDRL[:-1], "--priors", "pr_random"]])
def test_bad_input_in_a_real_process(argv: list[str], workspace: Path) -> None:
    """The installed entry point: exit 2, one line, no traceback (nothing caught by pytest)."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.run([sys.executable, "-m", "tdrl_mj.cli", *argv], cwd=workspace,
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "Traceback" not in proc.stderr


def test_unwritable_and_read_only_outputs_are_refused(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    """Permission and read-only checks (the suite may run as root, which bypasses both)."""
    from tdrl_mj.cli import validate

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(validate.os, "access", lambda *_a, **_k: False)
    assert main([*RUN, "--out", "sub/out"]) == 2
    assert "no permission to write" in capsys.readouterr().err
    monkeypatch.setattr(validate.os, "access", lambda *_a, **_k: True)
    monkeypatch.setattr(validate, "_read_only", lambda _p: True)
    assert main(VIDEO) == 2
    assert "read-only filesystem" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_a_filesystem_failure_mid_run_is_one_line(monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    from tdrl_mj.cli import maps

    def full(_args: object) -> int:
        raise OSError(28, "No space left on device", "out/x.json")

    monkeypatch.setattr(maps, "_show", full)
    assert main(["map", "show", "M1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write out/x.json: No space left" in err


def test_train_priors_trains_what_its_maps_can_train(capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    """M1 has no convex corners: 'both' trains the unsplit set with a note; 'split' alone is
    refused before any training."""
    from tdrl_mj.cli.errors import CliError
    from tdrl_mj.cli.train_priors import trainable_variants
    from tdrl_mj.experiments.tasks import make_tasks

    layouts = [s.task.layout() for s in make_tasks(("M1",), 2, 0)]
    assert trainable_variants("both", layouts, ("M1",)) == ("unsplit",)
    assert "convex_corner" in capsys.readouterr().err
    with pytest.raises(CliError, match="convex_corner"):
        trainable_variants("split", layouts, ("M1",))
    many = [s.task.layout() for s in make_tasks(("M1", "M5", "M8"), 6, 0)]
    assert trainable_variants("both", many, ("M1", "M5", "M8")) == ("unsplit", "split")
