"""TDRL priors: deterministic training, save/load round trip, refusal of another layout,
the train-priors command, and the shipped default set."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tdrl_mj.agents.tdrl.achievability import Achievability
from tdrl_mj.agents.tdrl.priors import (
    DEFAULT_DIR,
    Priors,
    PriorsError,
    encode_instance,
    encode_state,
    fit_net,
    resolve_priors,
)
from tdrl_mj.experiments.tasks import Task
from tdrl_mj.experiments.training import TrainConfig, format_fit, train_priors
from tdrl_mj.world.features import PLACEHOLDER_ANGLE, FeatureLayout, max_distance

QUICK = TrainConfig(hidden=4, epochs=2, extra_starts=2, max_episodes=40,
                    achievability_tasks=1, achievability_episodes=1,
                    achievability_max_primitives=2_000)


def _tiny_priors(split: bool = False, seed: int = 0) -> Priors:
    layout = FeatureLayout.for_corners(split)
    rng = np.random.default_rng(seed)
    state = layout.size * 2
    nets = {}
    kinds = [t.value for t in layout.types]
    for kind in kinds:
        x = rng.normal(size=(64, state + 4))
        nets[f"q.{kind}"] = fit_net(x, rng.normal(size=(64, 5)), hidden=3, seed=seed, epochs=2)
        if kind != "gold":
            nets[f"h.{kind}"] = fit_net(x, rng.normal(size=(64, 1)), hidden=3, seed=seed,
                                        epochs=2)
    nets["ha"] = fit_net(rng.normal(size=(64, state)), rng.normal(size=(64, 5)), hidden=3,
                         seed=seed, epochs=2)
    ach = Achievability()
    ach.success("door", 1.0)
    return Priors(feature_layout=layout.describe(), types=tuple(kinds), split_corners=split,
                  nets=nets, achievability=ach)


def test_fit_is_deterministic_and_restores_torch_settings() -> None:
    import torch

    threads = torch.get_num_threads()
    rng = np.random.default_rng(1)
    x, y = rng.normal(size=(300, 6)), rng.normal(size=(300, 2))
    a = fit_net(x, y, hidden=5, seed=7, epochs=3)
    b = fit_net(x, y, hidden=5, seed=7, epochs=3)
    np.testing.assert_array_equal(a.w1, b.w1)
    np.testing.assert_array_equal(a(x), b(x))
    assert torch.get_num_threads() == threads
    with pytest.raises(ValueError, match=r"1\.\.18"):
        fit_net(x, y, hidden=19, seed=0)


def test_paired_rows_do_not_depend_on_the_batch() -> None:
    """`Net.paired`: a row's float is the same alone, in any batch and at any place in it
    (the agent batches its queries freely), and equals the BLAS path up to rounding."""
    priors = _tiny_priors()
    net = priors.nets["q.door"]
    rng = np.random.default_rng(5)
    state = rng.normal(size=net.inputs - 4)
    items = rng.normal(size=(70, 4))
    batch = net.paired(state, items)
    alone = np.vstack([net.paired(state, items[i:i + 1]) for i in range(len(items))])
    np.testing.assert_array_equal(batch, alone)
    for lo, hi in ((0, 1), (3, 11), (20, 57), (69, 70)):
        np.testing.assert_array_equal(net.paired(state, items[lo:hi]), batch[lo:hi])
    full = np.concatenate([np.broadcast_to(state, (len(items), state.size)), items], axis=1)
    np.testing.assert_allclose(batch, net(full), rtol=1e-12, atol=1e-12)
    for n in (1, 2, 7, 70):                      # the fast path is the plain one, bit for bit
        np.testing.assert_array_equal(net.paired(state, items[:n]),
                                      net.paired_reference(state, items[:n]))


def test_save_load_round_trip(tmp_path: Path) -> None:
    priors = _tiny_priors()
    priors.save(tmp_path / "p")
    back = Priors.load(tmp_path / "p")
    manifest = json.loads((tmp_path / "p" / "manifest.json").read_text())
    assert manifest["feature_layout"] == FeatureLayout().describe()
    assert manifest["slot_counts"] == {"gold": 1, "door": 3, "corner": 5}
    assert manifest["types"] == ["gold", "door", "corner"]
    assert manifest["split_corners"] is False
    assert {"package_version", "numpy_version", "format_version"} <= set(manifest)
    placeholder = max_distance((17, 17))
    f = np.array([placeholder, PLACEHOLDER_ANGLE] * 9, dtype=np.float32)
    f[2:4] = (3.0, 0.5)
    state = encode_state(f, placeholder, priors.distance_scale)
    inst = np.vstack([encode_instance((3.0, 0.5), 24.0), encode_instance(None, 24.0)])
    for kind in ("door", "corner"):
        np.testing.assert_allclose(back.h_minus(kind, state, inst),
                                   priors.h_minus(kind, state, inst), rtol=1e-6)
    np.testing.assert_allclose(back.q_minus("gold", state, inst),
                               priors.q_minus("gold", state, inst), rtol=1e-6)
    np.testing.assert_allclose(back.h_action(state), priors.h_action(state), rtol=1e-6)
    assert back.achievability.to_dict() == priors.achievability.to_dict()
    assert back.achievability.to_dict()["hist"]          # something was saved and loaded
    np.testing.assert_array_equal(back.h_minus("gold", state, inst), [1.0, 1.0])


def test_loading_into_another_layout_is_refused(tmp_path: Path) -> None:
    priors = _tiny_priors()
    priors.save(tmp_path / "p")
    back = Priors.load(tmp_path / "p")
    other = FeatureLayout(slots=FeatureLayout().slots[:2])
    with pytest.raises(PriorsError) as err:
        back.check_layout(other.describe(), split_corners=False)
    message = str(err.value)
    assert "\n" not in message
    assert "gold:1, door:3, corner:5" in message and "train-priors" in message
    with pytest.raises(PriorsError, match="split"):
        back.check_layout(FeatureLayout.split().describe(), split_corners=True)
    back.check_layout(FeatureLayout().describe(), split_corners=False)   # the right one


def test_missing_and_foreign_directories(tmp_path: Path) -> None:
    with pytest.raises(PriorsError, match="train-priors"):
        resolve_priors(tmp_path, split_corners=False)
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "manifest.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(PriorsError, match="format"):
        Priors.load(tmp_path / "x")


def test_resolve_picks_the_variant(tmp_path: Path) -> None:
    _tiny_priors(False).save(tmp_path / "unsplit")
    _tiny_priors(True).save(tmp_path / "split")
    assert resolve_priors(tmp_path, split_corners=False).split_corners is False
    assert resolve_priors(tmp_path, split_corners=True).split_corners is True


def test_the_shipped_default_set_loads_both_variants() -> None:
    for split in (False, True):
        priors = resolve_priors(None, split)
        layout = FeatureLayout.for_corners(split)
        priors.check_layout(layout.describe(), split)
        assert {f"h.{t.value}" for t in layout.types if t.value != "gold"} <= set(priors.nets)
        assert all(1 <= net.hidden <= 18 for net in priors.nets.values())
    assert (DEFAULT_DIR / "COMMAND.txt").is_file()
    size = sum(p.stat().st_size for p in DEFAULT_DIR.rglob("*") if p.is_file())
    assert size < 400_000, f"the default prior set should stay small, is {size} bytes"


def test_training_pipeline_is_reproducible() -> None:
    layouts = [Task("M1", 5).layout(), Task("M2", 6, True).layout()]
    cfg = replace(QUICK, val_every=2)
    one = train_priors(layouts, seed=3, cfg=cfg, variants=("unsplit",)).priors["unsplit"]
    two = train_priors(layouts, seed=3, cfg=cfg, variants=("unsplit",)).priors["unsplit"]
    assert set(one.nets) == {"h.door", "h.corner", "q.gold", "q.door", "q.corner", "ha"}
    for name, net in one.nets.items():
        np.testing.assert_array_equal(net.w1, two.nets[name].w1)
        assert net.fit["n_train"] > 0 and net.fit["n_val"] > 0
    assert one.achievability.to_dict() == two.achievability.to_dict()


def test_held_out_families_score_the_nets_and_change_nothing_else() -> None:
    """Held-out tasks are learned and sampled only to score the finished nets: the nets,
    the achievability and the sb3 baseline's primitive budget are what they are without."""
    layouts = [Task("M1", 5).layout(), Task("M2", 6, True).layout()]
    held = [Task("M9", 1).layout(), Task("M10", 2).layout()]
    cfg = replace(QUICK, val_every=2)
    plain = train_priors(layouts, seed=3, cfg=cfg, variants=("unsplit",)).priors["unsplit"]
    scored = train_priors(layouts, seed=3, cfg=cfg, variants=("unsplit",),
                          heldout=held).priors["unsplit"]
    for name, net in plain.nets.items():
        np.testing.assert_array_equal(net.w1, scored.nets[name].w1)
        fit = scored.nets[name].fit
        assert "heldout_r2" not in net.fit and fit["n_heldout"] > 0
        assert np.isfinite(fit["heldout_mse"]) and fit["heldout_r2"] <= 1.0
        assert ("heldout_rank_accuracy" in fit) == name.startswith("q.")
    assert plain.achievability.to_dict() == scored.achievability.to_dict()
    assert plain.meta["primitives"] == scored.meta["primitives"]
    assert scored.meta["heldout_tasks"] == 2 and scored.meta["heldout_primitives"] > 0
    assert "held-out R²" in format_fit(scored) and "held-out R²" not in format_fit(plain)


def test_train_priors_command(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                              monkeypatch: pytest.MonkeyPatch) -> None:
    from tdrl_mj.cli import main, train_priors

    monkeypatch.setattr(train_priors, "TrainConfig", lambda: QUICK)
    out = tmp_path / "pri"
    argv = ["train-priors", "--families", "M1", "--tasks", "2", "--out", str(out), "--seed",
            "1", "--variant", "unsplit", "--heldout-tasks", "2", "--no-progress"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "val R²" in text and "h.door" in text and "held-out R²" in text
    manifest = json.loads((out / "unsplit" / "manifest.json").read_text())
    assert manifest["meta"]["heldout_families"] == ["M9", "M10"]
    assert len(manifest["meta"]["heldout_task_ids"]) == 2
    assert "--heldout-tasks 2" in (out / "COMMAND.txt").read_text()
    # a directory holding a set is refused (naming what made it) until --replace, and the
    # replacement takes the whole old set: no older variant survives beside the new one
    (out / "split").mkdir()
    (out / "split" / "manifest.json").write_text("{}")
    before = (out / "unsplit" / "weights.npz").read_bytes()
    again = [*argv[:-1], "--seed", "2", "--no-progress"]
    assert main(again) == 2
    err = capsys.readouterr().err
    assert "holds a prior set already (made by: tdrl-mj train-priors" in err
    assert "--replace" in err and len(err.splitlines()) == 1
    assert (out / "unsplit" / "weights.npz").read_bytes() == before
    assert main([*again, "--replace"]) == 0
    capsys.readouterr()
    assert not (out / "split").exists() and "--seed 2" in (out / "COMMAND.txt").read_text()
    assert (out / "unsplit" / "weights.npz").read_bytes() != before
    assert not list(tmp_path.glob(".pri.*"))
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    assert main(["train-priors", "--families", "M1", "--out", str(other), "--replace"]) == 2
    assert "holds no prior set" in capsys.readouterr().err
    assert (other / "notes.txt").read_text() == "mine"
    assert main(["train-priors", "--tasks", "0", "--out", str(out)]) == 2
    assert "--tasks" in capsys.readouterr().err
    bad = tmp_path / "bad"
    assert main(["train-priors", "--families", "M1,M9", "--out", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "--heldout-families M9 is also in --families" in err and len(err.splitlines()) == 1
    assert not bad.exists()


def test_the_manifest_counts_every_primitive_the_training_executes(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """meta['primitives'] (the budget the sb3 baseline pretrains with) equals the world
    steps the whole pipeline makes: learning, greedy rollouts and achievability runs."""
    from tdrl_mj.world.grid import GridWorld

    steps = [0]
    original = GridWorld.step

    def counting(self: GridWorld, action: int):
        steps[0] += 1
        return original(self, action)

    monkeypatch.setattr(GridWorld, "step", counting)
    layouts = [Task("M1", 5).layout(), Task("M2", 6, True).layout()]
    result = train_priors(layouts, seed=3, cfg=replace(QUICK, val_every=2),
                          variants=("unsplit",))
    meta = result.priors["unsplit"].meta
    assert meta["primitives"] == steps[0] > 0
    detail = meta["primitives_detail"]
    assert detail["learning"] == sum(t.primitives for t in result.learned)
    assert sum(t.episodes for t in result.learned) < detail["learning"]
    assert set(detail["achievability"]) == {"unsplit"}
    assert 0 < detail["achievability"]["unsplit"] < steps[0]
    assert detail["learning"] + detail["achievability"]["unsplit"] == steps[0]


def _learned_m1():
    from tdrl_mj.experiments.training import learn_task

    return learn_task(Task("M1", 5).layout(), np.random.default_rng(0), QUICK)


def test_in_sight_gold_samples_teach_the_gold_only_where_it_is_visible() -> None:
    """`gold_samples`: with ``in_sight`` every Q⁻_G sample has the gold's instance code
    flagged visible and H⁻_a has one sample per such state; ``everywhere`` has more of both
    (states with the gold out of sight); every other net's samples are the same."""
    from tdrl_mj.experiments.training import Samples, task_samples

    learned = _learned_m1()
    got = {}
    for setting in ("in_sight", "everywhere"):
        samples = Samples()
        task_samples(learned, False, 0, samples, replace(QUICK, gold_samples=setting))
        got[setting] = {n: samples.arrays(n) for n in samples.names()}
    x_in, _, _ = got["in_sight"]["q.gold"]
    assert len(x_in) > 0 and np.all(x_in[:, -4] == 1.0)          # the gold in sight
    assert len(got["in_sight"]["ha"][0]) == len(x_in)
    x_all, _, _ = got["everywhere"]["q.gold"]
    assert len(x_all) > len(x_in) and np.any(x_all[:, -4] == 0.0)
    assert len(got["everywhere"]["ha"][0]) > len(got["in_sight"]["ha"][0])
    for name, (x, y, _) in got["everywhere"].items():
        if name not in ("q.gold", "ha"):
            np.testing.assert_array_equal(x, got["in_sight"][name][0])
            np.testing.assert_array_equal(y, got["in_sight"][name][1])


def test_gold_samples_round_trip_and_older_sets_read_as_everywhere(tmp_path: Path) -> None:
    priors = replace(_tiny_priors(), gold_samples="in_sight")
    loaded = Priors.load(priors.save(tmp_path / "a"))
    assert loaded.gold_samples == "in_sight"
    assert not loaded.gold_prior_defined(False) and loaded.gold_prior_defined(True)
    manifest = json.loads((tmp_path / "a" / "manifest.json").read_text())
    del manifest["gold_samples"]
    (tmp_path / "a" / "manifest.json").write_text(json.dumps(manifest))
    older = Priors.load(tmp_path / "a")
    assert older.gold_samples == "everywhere" and older.gold_prior_defined(False)


def test_bad_gold_samples_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    from tdrl_mj.cli import main

    with pytest.raises(ValueError, match="gold_samples must be one of in_sight, everywhere"):
        train_priors([Task("M1", 5).layout()], seed=0,
                     cfg=replace(QUICK, gold_samples="nearby"))
    assert main(["train-priors", "--tasks", "1", "--out", str(tmp_path / "p"),
                 "--gold-samples", "nearby"]) == 2
    err = capsys.readouterr().err
    assert "unknown --gold-samples 'nearby' (use one of in_sight, everywhere)" in err
    assert not (tmp_path / "p").exists()


def _saved(priors: Priors, where: Path) -> dict[str, bytes]:
    """Every file of a saved prior set, by name: what a run reads."""
    priors.save(where)
    return {p.name: p.read_bytes() for p in sorted(where.iterdir())}


def test_training_on_workers_and_from_shared_tasks_saves_the_same_sets(tmp_path: Path
                                                                       ) -> None:
    """`train_priors` on a two-worker executor, and a training that starts from another's
    learned tasks (`learned`, as the reproduction's gold prior set does), save prior sets
    bitwise equal to the inline training's; tasks learned for another seed are refused."""
    from tdrl_mj.experiments.executor import LocalExecutor

    layouts = [Task("M1", 5).layout(), Task("M4", 6, True).layout(), Task("M3", 2).layout()]
    held = [Task("M9", 1).layout()]
    cfg = replace(QUICK, val_every=2)
    inline = train_priors(layouts, seed=3, cfg=cfg, heldout=held)
    executor = LocalExecutor(2)
    try:
        pooled = train_priors(layouts, seed=3, cfg=cfg, heldout=held, executor=executor)
    finally:
        executor.close()
    assert inline.tasks is not None
    shared = train_priors(layouts, seed=3, cfg=replace(cfg, gold_samples="in_sight"),
                          variants=("unsplit",), heldout=held, learned=inline.tasks)
    fresh = train_priors(layouts, seed=3, cfg=replace(cfg, gold_samples="in_sight"),
                         variants=("unsplit",), heldout=held)
    for variant in ("unsplit", "split"):
        want = _saved(inline.priors[variant], tmp_path / "inline" / variant)
        assert _saved(pooled.priors[variant], tmp_path / "pooled" / variant) == want
    assert (_saved(shared.priors["unsplit"], tmp_path / "shared")
            == _saved(fresh.priors["unsplit"], tmp_path / "fresh"))
    assert (_saved(shared.priors["unsplit"], tmp_path / "shared2")
            != _saved(inline.priors["unsplit"], tmp_path / "inline2"))   # gold_samples
    with pytest.raises(ValueError, match="learned for other tasks, seed"):
        train_priors(layouts, seed=4, cfg=cfg, variants=("unsplit",), heldout=held,
                     learned=inline.tasks)
    with pytest.raises(ValueError, match="learned for other tasks, seed"):
        train_priors(layouts[:2], seed=3, cfg=cfg, variants=("unsplit",), heldout=held,
                     learned=inline.tasks)


def test_train_priors_command_on_workers_writes_the_same_set(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """`--workers 2` learns and fits in two processes and writes the set one process
    writes, file for file (COMMAND.txt too: the option does not decide the set)."""
    from tdrl_mj.cli import main, train_priors

    monkeypatch.setattr(train_priors, "TrainConfig", lambda: QUICK)
    argv = ["train-priors", "--families", "M4", "--tasks", "2", "--seed", "1",
            "--heldout-tasks", "1", "--no-progress"]
    for name, workers in (("one", "1"), ("two", "2")):
        out = tmp_path / "sets" / name
        assert main([*argv, "--out", str(out), "--workers", workers]) == 0
    capsys.readouterr()
    one, two = tmp_path / "sets" / "one", tmp_path / "sets" / "two"
    names = sorted(str(p.relative_to(one)) for p in one.rglob("*") if p.is_file())
    assert "split/weights.npz" in names and "unsplit/weights.npz" in names
    for name in names:
        a, b = (one / name).read_bytes(), (two / name).read_bytes()
        assert a.replace(bytes(one), b"OUT") == b.replace(bytes(two), b"OUT"), name
    assert main([*argv, "--out", str(tmp_path / "bad"), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert "--workers" in err and len(err.splitlines()) == 1


def test_bench_priors_times_both_ways_and_refuses_a_way_that_trains_another_set(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    """`tdrl-mj bench priors` (tiny tasks here) prints both pairs with their ratios, and
    fails when the faster way of a pair saves a different prior set."""
    from tdrl_mj.experiments import bench_priors

    layouts = [Task("M4", 6).layout(), Task("M1", 5).layout()]
    monkeypatch.setattr(bench_priors, "_tasks", lambda quick: (
        layouts, [Task("M9", 1).layout()], replace(QUICK, val_every=2)))
    bench_priors.print_bench_priors(quick=True)
    text = capsys.readouterr().out
    assert "2 workers" in text and "× faster, the same sets bit for bit" in text
    assert "from shared tasks" in text and "the same set bit for bit" in text
    real = bench_priors.train_priors
    monkeypatch.setattr(bench_priors, "train_priors", lambda *a, **kw: real(
        *a, **{**kw, "seed": 2 if "executor" in kw else 0}))
    with pytest.raises(AssertionError, match="'workers' saved different prior sets"):
        bench_priors.print_bench_priors(quick=True)


def test_a_prior_set_without_samples_of_a_type_is_refused_in_one_line() -> None:
    """Two tiny tasks whose trajectories never see a convex corner (seed 1) cannot train
    the split set: every net the agent asks for must exist, so training says which are
    missing and the fix, instead of an agent failing on a missing net later."""
    layouts = [Task("M4", 6).layout(), Task("M1", 5).layout()]
    with pytest.raises(ValueError, match=r"no samples for the split prior net\(s\) "
                                         r"h\.convex_corner, q\.convex_corner") as info:
        train_priors(layouts, seed=1, cfg=replace(QUICK, val_every=2),
                     heldout=[Task("M9", 1).layout()])
    assert "\n" not in str(info.value) and "train on more tasks" in str(info.value)
