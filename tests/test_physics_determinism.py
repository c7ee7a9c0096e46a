"""Same seed, same primitives -> bitwise-equal physics and observations, in and across processes.

Hashes are compared between two runs on the same machine (CPU MuJoCo is deterministic for one
build and instruction set); no golden hash is stored, since those differ across CPUs.
"""

import hashlib
import subprocess
import sys

import numpy as np

SCRIPT = """
import hashlib, sys
import numpy as np
from tdrl_mj.envs.foraging import ForagingEnv

def run(seed, steps):
    env = ForagingEnv("physics", family="M6", max_primitives=10**6)
    obs, _ = env.reset(seed=seed)
    h = hashlib.sha256()
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(int(rng.integers(0, 5)))
        d = env.world.physics.data
        for array in (d.qpos, d.qvel, obs["cell"], obs["features"], obs["scan"]):
            h.update(np.ascontiguousarray(array).tobytes())
        if terminated or truncated:
            obs, _ = env.reset()
    return h.hexdigest()

print(run(int(sys.argv[1]), int(sys.argv[2])))
"""


def _in_process(seed, steps):
    namespace = {}
    exec(compile(SCRIPT.replace("print(run(int(sys.argv[1]), int(sys.argv[2])))", ""),
                 "determinism", "exec"), namespace)
    return namespace["run"](seed, steps)


def _fresh_process(seed, steps):
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(seed), str(steps)],
                         capture_output=True, text=True, check=True, timeout=300)
    return out.stdout.strip()


def test_500_primitives_bitwise_equal_in_process_and_across_processes():
    first = _in_process(7, 500)
    assert first == _in_process(7, 500)
    assert _fresh_process(7, 500) == _fresh_process(7, 500) == first
    assert _in_process(8, 50) != _in_process(7, 50)  # the hash does see the trajectory


def test_reset_with_seed_gives_the_same_state_hash():
    from tdrl_mj.envs.foraging import ForagingEnv

    env = ForagingEnv("physics", family="M4")
    hashes = []
    for _ in range(2):
        obs, _ = env.reset(seed=11)
        h = hashlib.sha256(env.world.physics.state_hash().encode())
        h.update(obs["features"].tobytes())
        hashes.append(h.hexdigest())
        env.step(0)
    assert hashes[0] == hashes[1]
    assert np.isfinite(obs["scan"]).all()
