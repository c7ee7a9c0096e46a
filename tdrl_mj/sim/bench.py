"""`tdrl-mj bench sim`: physics speed, measured side by side in one run on the same model.

Rows printed:

- primitives/s through `PhysicsWorld` with the sensors read after every primitive (visible
  set, features, rangefinder scan) — the full cost an agent sees — on the compiled fast
  path (`tdrl_mj.sim.native`, the default) and on the Python reference path;
- the physics-only limit: the primitives' own batches of controls replayed with bare
  `mj_step` (the same steps, the same states bitwise, checked: the physics those primitives
  cost, without the controller, the sensors or the observations), and the ratio of the
  full rate to it (target ≥ 0.8). Beside it, informational: the same number of steps with
  the robot holding its cell. Those steps are cheaper physics (no motion, no contacts, no
  grasp), so no controller could reach that rate with real primitives;
- new-layout reset (build + compile + data) and same-layout reset (a state write);
- simulated seconds per wall second through the Gymnasium API, beside Gymnasium-Robotics'
  `PointMaze_Large-v3` when that optional package is installed (``pip install
  tdrl_mj[bench]``), and their ratio (target ≥ 8×).
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from tdrl_mj.sim import primitives
from tdrl_mj.sim.world import PhysicsWorld
from tdrl_mj.world.generate import generate


def _primitive_rate(world: PhysicsWorld, actions: np.ndarray, *, sensors: bool
                    ) -> tuple[float, int]:
    world.reset()
    steps = 0
    start = time.perf_counter()
    for a in actions:
        outcome = world.step(int(a))
        steps += outcome.physics_steps
        if sensors:
            world.features()
            world.scan()
        if outcome.grabbed:
            world.reset()
    return len(actions) / (time.perf_counter() - start), steps


def _raw_step_rate(world: PhysicsWorld, total_steps: int) -> float:
    """Bare `mj_step` over the same number of steps, in the same batch size, with the robot
    holding its cell: no control logic at all, an upper bound on what primitives can reach."""
    physics = world.physics
    model, data = physics.model, physics.data
    batch = physics.config.batch_steps
    world.reset()
    start = time.perf_counter()
    done = 0
    while done < total_steps:
        n = min(batch, total_steps - done)
        mujoco.mj_step(model, data, nstep=n)
        done += n
    return total_steps / (time.perf_counter() - start)


_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _state(physics_model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    out = np.empty(mujoco.mj_stateSize(physics_model, _STATE))
    mujoco.mj_getState(physics_model, data, out, _STATE)
    return out


def _replayed_step_rate(world: PhysicsWorld, actions: np.ndarray) -> tuple[float, int]:
    """Bare `mj_step` over the primitives' own control sequence: the controller's batches
    are recorded once (ctrl, nstep), then replayed from the same start with no Python
    between them but the ctrl write. Raises if the replay does not end in the recorded
    final state bitwise (then it would not be the same physics). `world` must run the
    Python controller (``native=False``), whose `mj_step` calls can be recorded; the
    compiled one steps bitwise the same (tests/test_native.py)."""
    if world.physics.native is not None:
        raise ValueError("the replay records the Python controller: pass a world built "
                         "with native=False")
    physics = world.physics
    model, data = physics.model, physics.data
    events: list[tuple[np.ndarray, int]] = []

    def recording_step(m: mujoco.MjModel, d: mujoco.MjData, n: int) -> None:
        events.append((d.ctrl.copy(), n))
        mujoco.mj_step(m, d, n)

    world.reset()
    initial = _state(model, data)
    primitives._mj_step = recording_step
    try:
        for a in actions:
            if world.step(int(a)).grabbed:
                world.reset()
                events.append((_state(model, data), 0))   # a reset: a state write
    finally:
        primitives._mj_step = mujoco.mj_step
    final = _state(model, data)
    steps = sum(n for _, n in events)
    mujoco.mj_setState(model, data, initial, _STATE)
    start = time.perf_counter()
    for values, n in events:
        if n:
            data.ctrl[:] = values
            mujoco.mj_step(model, data, n)
        else:
            mujoco.mj_setState(model, data, values, _STATE)
    elapsed = time.perf_counter() - start
    if not np.array_equal(_state(model, data), final):
        raise RuntimeError("bench sim: the replayed controls did not reproduce the "
                           "primitives' final state; the replay limit would be meaningless")
    return steps / elapsed, steps


def _reset_times(repeats: int) -> tuple[float, float]:
    layouts = [generate("M6", seed) for seed in range(repeats)]
    start = time.perf_counter()
    worlds = [PhysicsWorld(layout) for layout in layouts]
    new_layout = (time.perf_counter() - start) / repeats
    world = worlds[0]
    starts = list(world.layout.free_cells)
    start = time.perf_counter()
    for i in range(repeats * 20):
        world.reset(starts[i % len(starts)])
    same_layout = (time.perf_counter() - start) / (repeats * 20)
    return new_layout, same_layout


def _gym_sim_seconds_per_second(seconds: float) -> float:
    import gymnasium as gym  # the ids are registered by importing tdrl_mj, our parent

    env = gym.make("tdrl_mj/Foraging-v0", family="M6", max_episode_steps=10**9)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    sim_time, start = 0.0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        _, _, terminated, truncated, info = env.step(int(rng.integers(0, 5)))
        sim_time += info["physics_steps"] * env.unwrapped.world.physics.timestep
        if terminated or truncated:
            env.reset()
    return sim_time / (time.perf_counter() - start)


def _pointmaze_sim_seconds_per_second(seconds: float) -> float | None:
    try:
        import contextlib
        import io

        import gymnasium as gym

        # its import prints a notice about its Adroit envs, unrelated here
        with contextlib.redirect_stdout(io.StringIO()):
            import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)
        env = gym.make("PointMaze_Large-v3")
    except Exception:  # optional comparison: any import or make failure skips it
        return None
    env.reset(seed=0)
    dt = env.unwrapped.point_env.dt if hasattr(env.unwrapped, "point_env") else 0.01
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        steps += 1
        if terminated or truncated:
            env.reset()
    return steps * dt / (time.perf_counter() - start)


def print_bench_sim(quick: bool = False) -> None:
    """Every rate is measured in interleaved rounds (each row once per round, in turn) and
    the median printed, so that a slow stretch of a shared machine falls on all rows alike
    rather than on whichever row it happened to meet."""
    primitives = 300 if quick else 2000
    rounds = 1 if quick else 5
    layout = generate("M6", 0)
    world = PhysicsWorld(layout)
    reference = PhysicsWorld(layout, native=False)
    compiled = world.physics.native is not None
    actions = np.random.default_rng(0).integers(0, 5, size=primitives)
    _primitive_rate(world, actions[:50], sensors=True)  # warm up
    _primitive_rate(reference, actions[:50], sensors=True)
    samples: dict[str, list[float]] = {}
    for _ in range(rounds):
        full_rate, steps = _primitive_rate(world, actions, sensors=True)
        reference_rate, _ = _primitive_rate(reference, actions, sensors=True)
        bare_rate, _ = _primitive_rate(world, actions, sensors=False)
        replay_steps, replayed = _replayed_step_rate(reference, actions)
        raw_steps = _raw_step_rate(world, steps)
        for name, value in (("full", full_rate), ("reference", reference_rate),
                            ("bare", bare_rate), ("replay", replay_steps), ("raw", raw_steps)):
            samples.setdefault(name, []).append(value)
    full_rate, reference_rate, bare_rate, replay_steps, raw_steps = (
        float(np.median(samples[k])) for k in ("full", "reference", "bare", "replay", "raw"))
    replay_limit = replay_steps / (replayed / primitives)
    idle_limit = raw_steps / (steps / primitives)
    new_layout, same_layout = _reset_times(10 if quick else 50)
    seconds = 0.8
    gym_samples = [(_gym_sim_seconds_per_second(seconds),
                    _pointmaze_sim_seconds_per_second(seconds)) for _ in range(rounds)]
    ours = float(np.median([g for g, _ in gym_samples]))
    maze = None if gym_samples[0][1] is None else float(np.median([m for _, m in gym_samples]))
    path = "compiled fast path" if compiled else "Python (no compiled fast path)"
    rows = [
        ("primitives/s, sensors + observations", f"{full_rate:,.0f}", path),
        ("primitives/s, same, Python reference path", f"{reference_rate:,.0f}",
         "controller and ray post-processing in Python"),
        ("primitives/s, no sensors", f"{bare_rate:,.0f}", path),
        ("physics-only limit: the primitives' own steps", f"{replay_limit:,.0f}",
         f"{steps / primitives:.1f} steps/primitive replayed with bare mj_step, "
         f"{replay_steps:,.0f} steps/s, same states bitwise"),
        ("ratio with sensors / physics-only limit", f"{full_rate / replay_limit:.2f}",
         "target >= 0.8"),
        ("  same steps with the robot idle (cheaper physics)", f"{idle_limit:,.0f}",
         f"{raw_steps:,.0f} steps/s: no motion, no contacts"),
        ("  ratio with sensors / idle-robot steps", f"{full_rate / idle_limit:.2f}", ""),
        ("new-layout reset (build+compile)", f"{new_layout * 1e3:.2f} ms", "target <= 3 ms"),
        ("same-layout reset (state write)", f"{same_layout * 1e6:.1f} us", ""),
        ("Gymnasium API: simulated s per wall s", f"{ours:,.0f}", path),
    ]
    if maze is None:
        rows.append(("PointMaze_Large-v3", "n/a", "pip install 'tdrl_mj[bench]' to compare"))
    else:
        rows.append(("PointMaze_Large-v3: simulated s per wall s", f"{maze:,.0f}", ""))
        rows.append(("ratio ours / PointMaze", f"{ours / maze:.1f}x", "target >= 8x"))
    width = max(len(r[0]) for r in rows)
    print(f"tdrl-mj bench sim  ({primitives} random primitives on M6/seed0; "
          f"median of {rounds} interleaved round{'s' * (rounds > 1)})")
    for name, value, note in rows:
        print(f"  {name:<{width}}  {value:>12}  {note}")
