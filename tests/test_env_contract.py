"""The Gymnasium env explains itself: env_checker, spec, validation at make/reset, action
meanings, simulated time in info, and pickle/deepcopy of the physics env mid-episode."""

import copy
import pickle
import shutil

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tdrl_mj  # noqa: F401  (registers the ids)
from tdrl_mj.envs.foraging import DEFAULT_MAX_PRIMITIVES, ForagingEnv

HAVE_CC = shutil.which("cc") is not None or shutil.which("gcc") is not None
IDS = ["tdrl_mj/Foraging-v0", "tdrl_mj/ForagingGrid-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_env_checker_passes(env_id):
    env = gym.make(env_id, family="M2")
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_spec_shows_the_budget_and_the_defaults(env_id):
    spec = gym.spec(env_id)
    assert spec.max_episode_steps == DEFAULT_MAX_PRIMITIVES
    assert spec.kwargs["family"] == "M1" and spec.kwargs["max_primitives"] is None


def test_truncation_happens_once_at_the_budget():
    """Through gym.make the TimeLimit truncates at max_episode_steps, and only it."""
    env = gym.make("tdrl_mj/ForagingGrid-v0", family="M1", max_episode_steps=4)
    env.reset(seed=0)
    flags = [env.step(4)[2:4] for _ in range(4)]  # GRAB off the gold: never terminates
    assert flags == [(False, False)] * 3 + [(False, True)]
    assert env.unwrapped.max_primitives is None


def test_validation_at_make_and_reset():
    with pytest.raises(ValueError, match=r"unknown map family 'M99' \(valid: M1, "):
        gym.make("tdrl_mj/ForagingGrid-v0", family="M99")
    with pytest.raises(TypeError, match=r"unknown option\(s\) famliy \(valid: backend"):
        gym.make("tdrl_mj/ForagingGrid-v0", famliy="M7")
    with pytest.raises(ValueError, match=r"backend_options for 'physics': unknown nosie"):
        ForagingEnv("physics", backend_options={"nosie": 1})
    env = gym.make("tdrl_mj/ForagingGrid-v0")
    with pytest.raises(ValueError, match=r"unknown key\(s\) 'famliy' \(valid: layout, fam"):
        env.reset(options={"famliy": "M7"})
    with pytest.raises(ValueError, match="unknown map family 'M99'"):
        env.reset(options={"family": "M99"})


def test_action_meanings_render_fps_and_sim_time():
    env = ForagingEnv("physics", family="M3")
    assert env.get_action_meanings() == ["NORTH", "EAST", "SOUTH", "WEST", "GRAB"]
    assert 1.0 < env.metadata["render_fps"] < 3.0  # one frame per ~0.55 s primitive
    _, info = env.reset(seed=1)
    assert info["sim_time"] == 0.0
    total = 0.0
    for action in (1, 2, 3, 0, 4):
        info = env.step(action)[4]
        assert info["dt"] == pytest.approx(info["physics_steps"] * 0.01)
        total += info["dt"]
        assert info["sim_time"] == pytest.approx(total)
    grid = ForagingEnv("grid", family="M3")
    grid.reset(seed=1)
    assert grid.step(1)[4]["sim_time"] == 0.0


def _equal(a: dict, b: dict) -> bool:
    return all(a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes() for k in a)


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("native", [pytest.param(True, id="compiled", marks=pytest.mark.skipif(
    not HAVE_CC, reason="no C compiler")), pytest.param(False, id="python")])
def test_physics_env_copies_mid_episode_step_identically(how, native):
    env = ForagingEnv("physics", family="M4", backend_options={"native": native})
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for a in rng.integers(0, 5, size=15):
        env.step(int(a))
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    assert (twin.world.physics.native is not None) == native
    assert twin.world.physics.state_hash() == env.world.physics.state_hash()
    for a in rng.integers(0, 5, size=40):
        one, two = env.step(int(a)), twin.step(int(a))
        assert _equal(one[0], two[0]) and one[1:4] == two[1:4]
        assert one[4]["sim_time"] == two[4]["sim_time"]
        if one[2]:
            break
    assert twin.world.physics.state_hash() == env.world.physics.state_hash()
    assert twin.world.physics.data is not env.world.physics.data


def test_record_video_plays_at_simulated_time(tmp_path):
    """RecordVideo (moviepy, from the video extra) takes the env's render_fps."""
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("tdrl_mj/ForagingGrid-v0", family="M2", render_mode="rgb_array",
                               render_size=(48, 64)), str(tmp_path / "v"), disable_logger=True)
    env.reset(seed=0)
    for action in (1, 2, 3):
        env.step(action)
    env.close()
    assert env.frames_per_sec == pytest.approx(1 / 0.55)
    assert [p.suffix for p in (tmp_path / "v").iterdir()] == [".mp4"]
