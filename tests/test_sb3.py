"""The stable-baselines3 DQN baseline (`sb3_dqn`): registration and a run through the
harness, the SB3 pieces it relies on, bitwise-deterministic pretraining, the model cache,
and the one-line errors (SB3 missing, a wrong model directory)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from tdrl_mj.agents.registry import known_methods, make_agent
from tdrl_mj.agents.sb3 import model as sb3_model
from tdrl_mj.agents.sb3.config import DQNConfig
from tdrl_mj.agents.sb3.model import (
    DQNLearner,
    PretrainedError,
    PretrainedModel,
    SB3MissingError,
)
from tdrl_mj.agents.tdrl.priors import resolve_priors
from tdrl_mj.experiments.pretrain_sb3 import (
    PretrainConfig,
    _pretrain_dqn,
    prepare_pretrained,
    pretrain,
    pretrain_spec,
)
from tdrl_mj.experiments.runner import run_task
from tdrl_mj.experiments.tasks import Task

TINY = PretrainConfig(dqn=replace(_pretrain_dqn(), learning_starts=32, train_freq=4,
                                  batch_size=16, target_update_interval=50, buffer_size=2_000),
                      episode_cap=120)
"""Gradient steps from primitive 32 on, so a 400-primitive pretraining really trains."""


def tiny_spec(seed: int = 1, budget: int = 400) -> dict:
    return pretrain_spec(tasks=2, seed=seed, budget=budget, cfg=TINY)


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sb3") / "model"
    prepare_pretrained(root, tiny_spec())
    return root


def test_import_tdrl_mj_does_not_import_torch(modules_loaded) -> None:
    code = ("import tdrl_mj, tdrl_mj.agents; from tdrl_mj.agents import known_methods; "
            "assert 'sb3_dqn' in known_methods()")
    assert modules_loaded(code, ("torch", "stable_baselines3")) == [False, False]


def test_the_method_registers_and_runs_two_episodes_on_the_grid(model_dir: Path) -> None:
    assert "sb3_dqn" in known_methods()
    record = run_task(Task("M9", 3), "sb3_dqn", episodes=2, seed=5, max_primitives=150,
                      agent_kwargs={"model": str(model_dir)})
    assert len(record.episodes) == 2
    for ep in record.episodes:
        assert 1 <= ep.primitives <= 150
        assert ep.log["epsilon"] == pytest.approx(DQNConfig().epsilon(record.episodes.index(ep)))
    assert record.agent_config["model"] == str(model_dir)
    assert record.episodes[-1].log["updates"] > 0  # it keeps learning on the task
    again = run_task(Task("M9", 3), "sb3_dqn", episodes=2, seed=5, max_primitives=150,
                     agent_kwargs={"model": str(model_dir)})
    assert [e.primitives for e in again.episodes] == [e.primitives for e in record.episodes]


def test_state_dict_restores_the_network(model_dir: Path) -> None:
    from tdrl_mj.experiments.runner import start_run

    run = start_run(Task("M9", 3).layout(), "sb3_dqn", rng=1,
                    agent_kwargs={"model": str(model_dir)})
    run.episodes(1, max_primitives=200)
    state = run.agent.state_dict()
    fresh = start_run(Task("M9", 3).layout(), "sb3_dqn", rng=2,
                      agent_kwargs={"model": str(model_dir)})
    x = np.random.default_rng(0).normal(size=(50, 38)).astype(np.float32)
    assert not np.array_equal(fresh.agent.learner.q_values(x), run.agent.learner.q_values(x))
    fresh.agent.load_state_dict(state)
    assert np.array_equal(fresh.agent.learner.q_values(x), run.agent.learner.q_values(x))
    assert fresh.agent.episode == 1 and fresh.agent.learner.steps == run.agent.learner.steps
    with pytest.raises(ValueError, match="another DQNConfig"):
        make_agent("sb3_dqn", epsilon0=0.2).load_state_dict(state)


def test_unknown_options_are_named() -> None:
    with pytest.raises(ValueError, match=r"unknown sb3_dqn option.*epsilon0"):
        make_agent("sb3_dqn", epsilon=0.3)
    with pytest.raises(ValueError, match="epsilon0"):
        DQNConfig(epsilon0=2.0)


def test_pretraining_is_bitwise_deterministic(model_dir: Path) -> None:
    """A second pretraining of the fixture's spec gives the saved weights bit for bit, and
    training moved every array away from its (seeded) initialisation."""
    again = pretrain(tiny_spec()).model
    saved = PretrainedModel.load(model_dir)
    assert again.meta["primitives"] == 400 and again.meta["gradient_steps"] > 50
    assert again.weights.keys() == saved.weights.keys()
    for name, w in again.weights.items():
        assert w.dtype == np.float32 and w.tobytes() == saved.weights[name].tobytes(), name
    init = DQNLearner(TINY.dqn, obs_dim=38, num_actions=5, net_arch=TINY.net_arch,
                      rng=np.random.default_rng(0), init_seed=1).weights()
    assert all(not np.array_equal(saved.weights[k], init[k]) for k in init)
    same_init = DQNLearner(TINY.dqn, obs_dim=38, num_actions=5, net_arch=TINY.net_arch,
                           rng=np.random.default_rng(9), init_seed=1).weights()
    assert all(np.array_equal(same_init[k], init[k]) for k in init)


def test_the_cache_reuses_the_same_spec_and_refuses_another(tmp_path: Path,
                                                             model_dir: Path) -> None:
    before = (model_dir / "weights.npz").read_bytes()
    model, status = prepare_pretrained(model_dir, tiny_spec())
    assert status.startswith("cached") and (model_dir / "weights.npz").read_bytes() == before
    with pytest.raises(PretrainedError, match="another spec"):
        prepare_pretrained(model_dir, tiny_spec(budget=401))
    (tmp_path / "junk.txt").write_text("x")
    with pytest.raises(PretrainedError, match="not empty"):
        prepare_pretrained(tmp_path, tiny_spec())
    manifest = json.loads((model_dir / "manifest.json").read_text())
    assert manifest["spec_hash"] == model.hash and manifest["spec"]["budget_primitives"] == 400


def test_a_wrong_model_directory_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(PretrainedError, match=r"no manifest\.json"):
        PretrainedModel.load(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(PretrainedError, match="pretrain it again"):
        PretrainedModel.load(tmp_path)


def test_a_missing_sb3_is_a_one_line_error(monkeypatch: pytest.MonkeyPatch) -> None:
    real = sb3_model.importlib.import_module

    def no_sb3(name: str, *args: object):
        if name == "stable_baselines3":
            raise ModuleNotFoundError("No module named 'stable_baselines3'",
                                      name="stable_baselines3")
        return real(name, *args)

    monkeypatch.setattr(sb3_model.importlib, "import_module", no_sb3)
    agent = make_agent("sb3_dqn")  # making it is free; starting a task needs SB3
    with pytest.raises(SB3MissingError) as info:
        run_task(Task("M9", 3), "sb3_dqn", episodes=1, seed=0, max_primitives=5)
    text = str(info.value)
    assert "\n" not in text and "pip install" in text and "stable_baselines3" in text
    assert agent.learner is None


def test_the_run_command_refuses_sb3_methods_without_sb3(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        tmp_path: Path) -> None:
    from tdrl_mj.cli import main, validate

    monkeypatch.setattr(validate, "sb3_available", lambda: False)
    argv = ["run", "--method", "ql,sb3_dqn", "--runs", "1", "--episodes", "1",
            "--out", str(tmp_path / "r"), "--no-progress"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "stable-baselines3" in err
    assert not (tmp_path / "r").exists()


def test_the_commands_pretrain_reuse_and_run(tmp_path: Path, model_dir: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    from tdrl_mj.cli import main

    out = tmp_path / "m"
    argv = ["train-sb3", "--out", str(out), "--tasks", "1", "--primitives", "150",
            "--no-progress"]
    assert main(argv) == 0
    assert "pretrained now" in capsys.readouterr().out
    assert main(argv) == 0
    assert "cached" in capsys.readouterr().out
    assert main([*argv[:-2], "160", "--no-progress"]) == 2
    assert "another spec" in capsys.readouterr().err
    assert main(["run", "--method", "sb3_dqn", "--families", "M9", "--runs", "1",
                 "--episodes", "2", "--max-primitives", "60", "--sb3-model", str(model_dir),
                 "--out", str(tmp_path / "runs"), "--no-progress"]) == 0
    assert "sb3_dqn" in capsys.readouterr().out
    assert main(["run", "--method", "ql", "--sb3-model", str(model_dir), "--runs", "1",
                 "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    assert main(["run", "--method", "sb3_dqn", "--sb3-model", str(tmp_path), "--runs", "1",
                 "--out", str(tmp_path / "y"), "--no-progress"]) == 2


def test_numpy_greedy_equals_the_torch_q_network() -> None:
    learner = DQNLearner(replace(TINY.dqn, learning_starts=0, train_freq=1), obs_dim=38,
                         num_actions=5, net_arch=(64, 64), rng=np.random.default_rng(0))
    x = np.random.default_rng(1).normal(size=(300, 38)).astype(np.float32)
    for i in range(100):  # train, so the numpy views must follow Adam's in-place updates
        learner.add(x[i], i % 5, -0.01, x[i + 1], False)
    assert learner.updates > 0
    assert [learner.greedy(r) for r in x] == [learner.greedy_torch(r) for r in x]


def test_replay_sampling_uses_the_runs_generator_only() -> None:
    def batch(seed: int) -> np.ndarray:
        learner = DQNLearner(TINY.dqn, obs_dim=3, num_actions=5, net_arch=(4,),
                             rng=np.random.default_rng(seed))
        for i in range(50):
            learner.add(np.full(3, i, np.float32), 0, 0.0, np.zeros(3, np.float32), False)
        return learner.model.replay_buffer.sample(8).observations.numpy()[:, 0]

    np.random.seed(0)
    before = np.random.get_state()[1].copy()
    assert np.array_equal(batch(3), batch(3)) and not np.array_equal(batch(3), batch(4))
    assert np.array_equal(np.random.get_state()[1], before)


def test_the_lean_update_is_stock_sb3_dqn_bit_for_bit() -> None:
    """`DQNLearner`'s two speed-ups change no bit: its buffer's batch equals SB3's own
    `_get_samples` (values, dtypes, shapes), and 200 updates with both (our sampler, the
    foreach Adam) leave the weights stock SB3 (its sampler, its single-tensor Adam) leaves."""
    def learner() -> DQNLearner:
        return DQNLearner(replace(TINY.dqn, learning_starts=0, train_freq=1), obs_dim=38,
                          num_actions=5, net_arch=(64, 64), rng=np.random.default_rng(0))

    ours, stock = learner(), learner()
    assert all(g["foreach"] is True for g in ours.model.policy.optimizer.param_groups)
    stock.use_stock_update()
    assert all(g["foreach"] is False for g in stock.model.policy.optimizer.param_groups)
    x = np.random.default_rng(1).normal(size=(201, 38)).astype(np.float32)
    for i in range(200):
        for one in (ours, stock):
            one.add(x[i], i % 5, -0.01 * (i % 3), x[i + 1], i % 50 == 49)
    assert ours.updates == stock.updates > 150
    mine, theirs = ours.weights(), stock.weights()
    assert all(mine[k].tobytes() == theirs[k].tobytes() for k in theirs)
    state = ours.model.replay_buffer.rng.bit_generator.state
    lean = ours.model.replay_buffer.sample(32)
    ours.model.replay_buffer.rng.bit_generator.state = state
    for a, b in zip(lean, ours.model.replay_buffer.sample_reference(32), strict=True):
        assert (a is None and b is None) or (a.dtype == b.dtype and a.shape == b.shape
                                             and a.numpy().tobytes() == b.numpy().tobytes())


def test_the_bench_times_our_update_beside_stock_sb3s_on_equal_weights() -> None:
    """`tdrl-mj bench agent`'s sb3 line: both learners time the same updates (a few here)
    and, fed the same buffer and draws, end with the same weights."""
    from tdrl_mj.experiments import bench_agent

    costs = bench_agent.dqn_update_costs(updates=3, repeats=1)
    assert costs["ours_ms"] > 0 and costs["stock_ms"] > 0
    assert costs["ratio"] == pytest.approx(costs["ours_ms"] / costs["stock_ms"])
    ours, stock = bench_agent._dqn_learner(False), bench_agent._dqn_learner(True)
    for learner in (ours, stock):
        for _ in range(5):
            learner.train()
    assert all(ours.weights()[k].tobytes() == v.tobytes() for k, v in stock.weights().items())


def test_the_shipped_model_matches_the_shipped_priors_budget() -> None:
    model = PretrainedModel.load(sb3_model.DEFAULT_DIR)
    priors = resolve_priors(None, False)
    assert model.spec["budget_primitives"] == priors.meta["primitives"]
    assert model.meta["primitives"] == priors.meta["primitives"]
    assert model.spec["tasks"] == priors.meta["tasks"] and model.spec["seed"] == 0


def test_the_reproduction_baseline_step_uses_the_priors_budget_and_tasks(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from tdrl_mj.agents.tdrl.priors import DEFAULT_DIR
    from tdrl_mj.experiments import reproduce

    seen: dict = {}

    def fake(root: Path, spec: dict, **_: object) -> tuple[None, str]:
        seen.update(root=root, spec=spec)
        return None, "pretrained now"

    monkeypatch.setattr(reproduce, "prepare_pretrained", fake)
    settings = reproduce.Settings(reproduce.PROFILES["quick"], tmp_path, "grid", 1, 1, 1,
                                  "local", None, None, 0, "cmd")
    priors = reproduce.PriorsInfo(DEFAULT_DIR, "given", {})
    root, status = reproduce.prepare_baseline(settings, priors)
    meta = resolve_priors(DEFAULT_DIR, False).meta
    assert root == tmp_path / "sb3_dqn" == seen["root"] and status == "pretrained now"
    assert seen["spec"]["budget_primitives"] == meta["primitives"] == 403_624
    assert seen["spec"]["tasks"] == meta["tasks"] and seen["spec"]["families"] == meta["families"]


def test_the_memoised_encoding_is_encode_observation(monkeypatch: pytest.MonkeyPatch) -> None:
    """`SB3DQNAgent._encode` gives `encode_observation`'s array, bit for bit, for repeated
    cells, for the same cell with other features (the physics) and for another map shape;
    its arrays are read-only, and the memo is emptied when it fills."""
    from tdrl_mj.agents.base import Observation
    from tdrl_mj.agents.sb3 import agent as sb3_agent
    from tdrl_mj.agents.sb3.model import encode_observation
    from tdrl_mj.world.features import max_distance

    monkeypatch.setattr(sb3_agent, "ENCODING_MEMO", 5)
    agent = sb3_agent.SB3DQNAgent()
    rng = np.random.default_rng(0)
    base = rng.uniform(0.0, 3.0, size=18)
    observations = [Observation((r, c), features=base + k * 1e-9)
                    for k in range(3) for r, c in ((1, 1), (2, 3), (1, 1))]
    for shape in ((17, 17), (25, 25)):
        agent._shape, agent._placeholder = shape, max_distance(shape)
        for obs in observations * 2:
            got = agent._encode(obs)
            want = encode_observation(obs, shape, agent._placeholder, agent._scale)
            assert got.tobytes() == want.tobytes() and got.dtype == want.dtype
            assert not got.flags.writeable
            assert len(agent._encoded) <= 5
    assert agent._encode(observations[0]) is agent._encode(observations[0])
    with pytest.raises(ValueError, match="needs feature observations"):
        agent._encode(Observation((1, 1)))
