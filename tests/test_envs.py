"""The Gymnasium ids and the dm_env adapter: checker, registration, vector envs, errors."""

import functools
import math

import dm_env
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tdrl_mj  # noqa: F401  (registers the ids)
from tdrl_mj.envs.dm_env_adapter import ForagingDmEnv
from tdrl_mj.envs.foraging import ForagingEnv
from tdrl_mj.world.actions import Action
from tdrl_mj.world.generate import generate

IDS = ["tdrl_mj/ForagingGrid-v0", "tdrl_mj/Foraging-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_with_render(env_id):
    env = gym.make(env_id, render_mode="rgb_array", family="M2")
    check_env(env.unwrapped)  # includes the render check
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


def test_physics_render_draws_the_physics_state():
    """`env.render()` on the physics backend draws the physics state itself, not the grid
    pose of the robot's cell: here the base is put a third of a cell east of its centre
    (as an interrupted move would leave it)."""
    env = ForagingEnv("physics", layout=generate("M1", 0), render_mode="rgb_array")
    env.reset(seed=0)
    physics = env.world.physics
    physics.data.qpos[physics.ids.base_q] += physics.cell_size / 3
    frame = env.render()
    scene = env._renderer
    np.testing.assert_array_equal(frame, scene.render_qpos(physics.data.qpos))
    grid_pose = scene.render_qpos(scene.grid_qpos(env.world.cell, env.world.layout.gold))
    assert np.abs(frame.astype(int) - grid_pose).sum() > 0, "the off-centre base is not drawn"
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_reward_terms_sum_and_termination(env_id):
    layout = generate("M1", 0)
    env = gym.make(env_id, layout=layout, max_primitives=50)
    obs, info = env.reset(seed=1)
    assert tuple(obs["cell"]) == layout.start
    _, reward, terminated, truncated, info = env.step(int(Action.GRAB))  # not on the gold
    assert reward == sum(info["reward_terms"].values()) == -0.01
    assert not terminated and not truncated
    # Walk the BFS path, then grab: terminated with +1 - 0.01.
    env.reset(options={"task": {"start": layout.start}})
    from tdrl_mj.world.paths import bfs_distances
    dist = bfs_distances(layout, layout.gold)
    cell = layout.start
    while cell != layout.gold:
        for action, (dr, dc) in enumerate(((-1, 0), (0, 1), (1, 0), (0, -1))):
            nxt = (cell[0] + dr, cell[1] + dc)
            if layout.is_free(nxt) and dist[nxt] == dist[cell] - 1:
                obs, reward, terminated, _, info = env.step(action)
                cell = nxt
                assert tuple(obs["cell"]) == cell
                break
    _, reward, terminated, _, info = env.step(int(Action.GRAB))
    assert terminated and reward == sum(info["reward_terms"].values())
    assert math.isclose(reward, 0.99)
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step(0)
    env.close()


def test_truncation_and_bad_actions():
    env = ForagingEnv("grid", layout=generate("M1", 0), max_primitives=3)
    env.reset(seed=0)
    for _ in range(2):
        assert not env.step(int(Action.GRAB))[3]
    assert env.step(int(Action.GRAB))[3]  # truncated at the budget
    env.reset()
    for bad in (5, -1, 2.5, "N"):
        with pytest.raises(ValueError, match="outside the action space"):
            env.step(bad)
    with pytest.raises(ValueError, match="unknown backend"):
        ForagingEnv("quantum")


def test_reset_options():
    env = ForagingEnv("grid", family="M3")
    obs_a, info_a = env.reset(seed=5)
    obs_b, info_b = env.reset(seed=5)
    assert info_a == info_b and all((obs_a[k] == obs_b[k]).all() for k in obs_a)
    _, info = env.reset(options={"layout": "thesis_table1"})
    assert info["gold"] == (9, 9)
    _, info = env.reset(options={"task": {"transposed": True}})
    assert info["start"] == (9, 9)
    with pytest.raises(ValueError, match="not both"):
        env.reset(options={"layout": "thesis_table1", "family": "M2"})
    with pytest.raises(ValueError, match="make a new env with layout="):
        env.reset(options={"layout": "#########\n#S.....G#\n#########\n"})


def test_same_layout_new_task_is_a_state_write():
    env = ForagingEnv("physics", layout=generate("M2", 1))
    env.reset(seed=0)
    model = env.world.physics.model
    env.reset(options={"task": {"transposed": True}})
    assert env.world.physics.model is model  # no recompile


@pytest.mark.parametrize("env_id", IDS)
def test_async_vector_env_two_workers(env_id):
    # 'spawn': an EGL context made earlier in this process must not be forked into workers.
    # "tdrl_mj:<id>" makes each fresh worker import the package, which registers the ids.
    make = functools.partial(gym.make, f"tdrl_mj:{env_id}", family="M1", render_mode="rgb_array")
    envs = gym.vector.AsyncVectorEnv([make] * 2, context="spawn")
    envs.reset(seed=[0, 1])
    rng = np.random.default_rng(0)
    for _ in range(100):
        obs, reward, _, _, _ = envs.step(rng.integers(0, 5, size=2))
        assert np.isfinite(obs["features"]).all() and np.isfinite(reward).all()
    frames = envs.call("render")  # renderers are created inside the workers
    assert all(f.shape == (240, 320, 3) for f in frames)
    envs.close()


def test_dm_env_adapter():
    env = ForagingDmEnv(backend="grid", layout=generate("M1", 0), max_primitives=5, seed=0)
    step = env.reset()
    assert step.step_type == dm_env.StepType.FIRST
    assert set(env.observation_spec()) == {"cell", "features", "scan"}
    env.observation_spec()["features"].validate(step.observation["features"])
    for _ in range(5):
        step = env.step(int(Action.GRAB))
    assert step.step_type == dm_env.StepType.LAST and step.discount == 1.0  # truncation
    assert env.action_spec().num_values == 5
    env.close()
