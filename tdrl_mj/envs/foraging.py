"""Gymnasium environments: `tdrl_mj/Foraging-v0` (MuJoCo physics) and
`tdrl_mj/ForagingGrid-v0` (the exact grid model), one class over the `World` protocol.
The full reference, with the reasons, is ``docs/ENVIRONMENT.md``; in short:

Observation (a `Dict`):

- ``cell``: the (row, col) the robot is in (for the physics: the cell its base settled in);
- ``features``: f(s) of thesis §3.4.1, §4.1, (distance in cells, bearing in radians counter-
  clockwise from east) per slot: gold 1, doors 3, corners 5 (18 floats; ``split_corners``:
  gold 1, doors 3, convex 3, concave 3: 20 floats). A slot no visible instance fills holds the
  placeholder (the map's diagonal, π): 24.04 cells on a 17×17 map;
- ``scan``: the rangefinder ring, distance in cells from the base centre to the nearest wall
  along each of `NUM_RAYS` directions, (k + ½)·22.5° counter-clockwise from east.

Action: ``Discrete(5)``, `get_action_meanings` — NORTH, EAST, SOUTH, WEST (one cell; a wall
stops the move and the robot drives back) and GRAB (succeeds only on the gold's cell).

Reward: +1 on a successful grab, −0.01 per primitive; `info["reward_terms"]` names the terms
and they sum to the reward exactly. An episode terminates on the grab. Through `gym.make`
it is truncated by Gymnasium's `TimeLimit` after ``spec.max_episode_steps`` =
`DEFAULT_MAX_PRIMITIVES` primitives (the registered kwargs set ``max_primitives=None``, so
the env does not count a second budget); made directly, `ForagingEnv` truncates after
``max_primitives`` itself (its default the same 2,000).

Info (after a step): ``layout``, ``start``, ``gold``, ``primitives``, ``cell``,
``blocked``, ``grabbed``, ``reward_terms``, ``physics_steps``, ``peak_contact_force``,
``dt`` (simulated seconds of this primitive) and ``sim_time`` (simulated seconds since the
reset); after `reset`, the first four and ``sim_time``. The grid model has no clock: its
``dt`` and ``sim_time`` are 0.

``reset(seed=..., options=...)`` options (at most one of layout/family; task on top; any
other key raises ``ValueError``):

- ``{"layout": Layout | "thesis_table1" | map file path | map text}``: use this map;
- ``{"family": "M3"}``: a new map of that family, its seed drawn from the env's RNG;
- ``{"task": {"start": (r, c), "gold": (r, c)}}`` or ``{"task": {"transposed": True}}``:
  another start/gold in the current map (for the physics: a state write, no recompile).

Without options, every reset draws a *new map* of ``family`` (default `DEFAULT_FAMILY`, M1)
from the env's RNG, unless the env was made with a fixed ``layout``.

``layout=`` (at construction, so at ``gym.make``, and in the reset option) may be the path of
a map file (``gym.make("tdrl_mj/ForagingGrid-v0", layout="my_map.txt")``, a `str` or a
`pathlib.Path`): it is read and validated at once (a bad file raises a one-line
`LayoutError`/`MapFileError` naming its line and column), its ``S`` and ``G`` kept, the ones
it leaves out placed as ``tdrl-mj run --maps`` places task seed 0 (``docs/MAPS.md``). Its
shape sets the spaces.

Version history: v0 — first release.
"""

from __future__ import annotations

import inspect
import math
import os
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from tdrl_mj.envs.backends import BACKENDS, World, make_world
from tdrl_mj.envs.reward import reward_terms
from tdrl_mj.render.renderer import SceneRenderer
from tdrl_mj.world.actions import NUM_ACTIONS, Action
from tdrl_mj.world.features import FeatureLayout, max_distance
from tdrl_mj.world.generate import DEFAULT_SIZE, FAMILIES, NAMED_LAYOUTS, generate, named_layout
from tdrl_mj.world.geometry import NUM_SCAN_RAYS
from tdrl_mj.world.layout import Layout, parse_layout
from tdrl_mj.world.mapfiles import load_map

NUM_RAYS = NUM_SCAN_RAYS
DEFAULT_FAMILY = "M1"
DEFAULT_MAX_PRIMITIVES = 2000
"""The primitive budget of an episode (registered as ``max_episode_steps``)."""
TYPICAL_PRIMITIVE_SECONDS = 0.55
"""Mean simulated duration of a primitive over random primitives (54.6 physics steps of
0.01 s on M6, `tdrl-mj bench sim`; a move 0.4-0.5 s, a grab 0.7-0.8 s). One rendered frame
per primitive at ``render_fps`` = 1 / this plays at about simulated time."""
RESET_OPTIONS = ("layout", "family", "task")
_KWARGS = ("backend", "layout", "family", "size", "max_primitives", "split_corners",
           "render_mode", "render_size", "backend_options")


class ForagingEnv(gym.Env):
    """Find and grab the gold; every primitive is a grid transition or real MuJoCo physics.

    Observation, actions (`get_action_meanings`), reward, info keys, placeholders,
    termination and truncation, simulated time per primitive, reset options, seeding,
    copying and vector envs: this module's docstring, in full ``docs/ENVIRONMENT.md``."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"],
                                          "render_fps": 1.0 / TYPICAL_PRIMITIVE_SECONDS}

    def __init__(self, backend: str = "physics", *, layout: Layout | str | None = None,
                 family: str = DEFAULT_FAMILY, size: int = DEFAULT_SIZE,
                 max_primitives: int | None = DEFAULT_MAX_PRIMITIVES,
                 split_corners: bool = False, render_mode: str | None = None,
                 render_size: tuple[int, int] = (240, 320),
                 backend_options: dict[str, Any] | None = None, **unknown: Any) -> None:
        _check_kwargs(unknown, backend, family, backend_options)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} unsupported (use 'rgb_array')")
        if max_primitives is not None and max_primitives <= 0:
            raise ValueError(f"max_primitives must be positive or None, got {max_primitives}")
        self.backend = backend
        self.family = family
        self.size = size
        self.max_primitives = max_primitives
        self.split_corners = split_corners
        self.render_mode = render_mode
        self.render_size = render_size
        self._backend_options = dict(backend_options or {})
        self._fixed_layout = _as_layout(layout) if layout is not None else None
        self.feature_layout = FeatureLayout.for_corners(split_corners)
        shape = self._fixed_layout.shape if self._fixed_layout is not None else (size, size)
        self.shape = shape
        dmax = max_distance(shape)
        low = np.tile(np.array([0.0, -math.pi], dtype=np.float32), self.feature_layout.size // 2)
        high = np.tile(np.array([dmax, math.pi], dtype=np.float32), self.feature_layout.size // 2)
        self.observation_space = spaces.Dict({
            "cell": spaces.MultiDiscrete(np.array(shape, dtype=np.int64)),
            "features": spaces.Box(low, high, dtype=np.float32),
            "scan": spaces.Box(0.0, dmax, shape=(NUM_RAYS,), dtype=np.float32),
        })
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        self.world: World | None = None
        self._renderer = None
        self._primitives = 0
        self._done = True
        self._label_of: tuple[Layout | None, str] = (None, "")

    # ----------------------------------------------------------------- episode
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = _check_options(options)
        layout = self._choose_layout(options)
        layout = _apply_task(layout, options.get("task"))
        if layout.shape != self.shape:
            raise ValueError(f"layout {layout.label} is {layout.shape[0]}x{layout.shape[1]} but "
                             f"this env was made for {self.shape[0]}x{self.shape[1]} "
                             "(make a new env with layout= this map: its shape sets the spaces)")
        if self.world is not None and self.world.layout.rows == layout.rows:
            self.world.set_task(layout)  # same map: a state write, no rebuild
        else:
            self.world = make_world(layout, self.backend, split_corners=self.split_corners,
                                    **self._backend_options)
            self._renderer = None
        self.world.reset(layout.start)
        self._primitives = 0
        self._done = False
        return self._observation(), self._info(None)

    def _choose_layout(self, options: dict[str, Any]) -> Layout:
        if "layout" in options and "family" in options:
            raise ValueError("reset options: give 'layout' or 'family', not both")
        if "layout" in options:
            return _as_layout(options["layout"])
        if self.world is not None and "task" in options and "family" not in options:
            return self.world.layout
        if "family" in options or self._fixed_layout is None:
            family = options.get("family", self.family)
            seed = int(self.np_random.integers(2**31 - 1))
            return generate(family, seed, size=self.shape[0])
        return self._fixed_layout

    def step(self, action):
        if self.world is None or self._done:
            raise RuntimeError("step() called after the episode ended (or before reset()); "
                               "call reset() first")
        if not self._valid_action(action):
            raise ValueError(f"action {action!r} is outside the action space Discrete(5)")
        outcome = self.world.step(int(action))
        self._primitives += 1
        terms = reward_terms(outcome.grabbed)
        reward = 0.0
        for value in terms.values():  # in their fixed order: the sum `reward.reward` takes
            reward += value
        terminated = bool(outcome.grabbed)
        truncated = (not terminated and self.max_primitives is not None
                     and self._primitives >= self.max_primitives)
        self._done = terminated or truncated
        return self._observation(), reward, terminated, truncated, self._info(outcome, terms)

    def get_action_meanings(self) -> list[str]:
        """The primitive of each action index (`tdrl_mj.world.actions.Action`)."""
        return [action.name for action in Action]

    def _valid_action(self, action: Any) -> bool:
        """`action_space.contains`, with a fast path for the plain ints (and numpy integers)
        an agent passes on every step: for those, contains is exactly the range test. Any
        other value goes to `contains` itself."""
        if type(action) is int or isinstance(action, np.integer):
            space = self.action_space
            return int(space.start) <= int(action) < int(space.start) + int(space.n)
        return self.action_space.contains(action)

    # ----------------------------------------------------------------- observation
    def _observation(self) -> dict[str, np.ndarray]:
        world = self.world
        return {
            "cell": np.array(world.cell, dtype=np.int64),
            "features": np.array(world.features(), dtype=np.float32),
            "scan": np.array(world.scan(), dtype=np.float32),
        }

    def _info(self, outcome, terms: dict[str, float] | None = None) -> dict[str, Any]:
        layout = self.world.layout
        if layout is not self._label_of[0]:  # `Layout.label` is computed: once per layout
            self._label_of = (layout, layout.label)
        info: dict[str, Any] = {"layout": self._label_of[1], "start": layout.start,
                                "gold": layout.gold, "primitives": self._primitives,
                                "sim_time": self._sim_time()}
        if outcome is not None:
            info.update(cell=outcome.cell, blocked=outcome.blocked, grabbed=outcome.grabbed,
                        reward_terms=terms if terms is not None else {},
                        physics_steps=getattr(outcome, "physics_steps", 0),
                        peak_contact_force=getattr(outcome, "peak_contact_force", 0.0),
                        dt=getattr(outcome, "sim_time", 0.0))
        return info

    def _sim_time(self) -> float:
        """Simulated seconds since the reset (MuJoCo's clock restarts at every task
        placement); 0 on the grid model, which has no clock."""
        physics = getattr(self.world, "physics", None)
        return float(physics.data.time) if physics is not None else 0.0

    # ----------------------------------------------------------------- rendering
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self.world is None:
            raise RuntimeError("render() before reset()")
        if self._renderer is None:
            height, width = self.render_size
            self._renderer = SceneRenderer(self.world.layout, width=width, height=height)
        return self._renderer.render_world(self.world)

    # ----------------------------------------------------------------- copying
    def __getstate__(self) -> dict[str, Any]:
        """Pickle/deepcopy: the world copies itself (the physics rebuilds its compiled
        binding and restores the exact MuJoCo state); the renderer's GL context cannot be
        copied and is made again on the next `render`."""
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()


def _check_kwargs(unknown: dict[str, Any], backend: str, family: str,
                  backend_options: dict[str, Any] | None) -> None:
    """Fail at construction (so at `gym.make`), in one line naming the valid values, rather
    than at the first reset or never."""
    if unknown:
        raise TypeError(f"ForagingEnv: unknown option(s) {', '.join(sorted(unknown))} "
                        f"(valid: {', '.join(_KWARGS)})")
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r} (use one of {', '.join(BACKENDS)})")
    _check_family(family)
    valid = _backend_options(backend)
    wrong = sorted(set(backend_options or {}) - set(valid))
    if wrong:
        raise ValueError(f"backend_options for {backend!r}: unknown {', '.join(wrong)} "
                         f"(valid: {', '.join(valid)})")


def _check_family(family: Any) -> None:
    if family not in FAMILIES:
        raise ValueError(f"unknown map family {family!r} (valid: {', '.join(FAMILIES)})")


def _backend_options(backend: str) -> tuple[str, ...]:
    """The keyword options the backend's world takes besides the layout and split_corners."""
    if backend == "grid":
        from tdrl_mj.world.grid import GridWorld as world
    else:
        from tdrl_mj.sim.world import PhysicsWorld as world
    names = inspect.signature(world.__init__).parameters
    return tuple(n for n in names if n not in ("self", "layout", "split_corners"))


def _check_options(options: dict[str, Any] | None) -> dict[str, Any]:
    """The reset options as a dict; a misspelled key or an unknown family raises at once."""
    options = dict(options or {})
    wrong = sorted(set(options) - set(RESET_OPTIONS))
    if wrong:
        raise ValueError(f"reset options: unknown key(s) {', '.join(map(repr, wrong))} "
                         f"(valid: {', '.join(RESET_OPTIONS)})")
    if "family" in options:
        _check_family(options["family"])
    return options


def _as_layout(value: Layout | str | os.PathLike[str]) -> Layout:
    """A `Layout`; a named layout; a map file's path (its missing start/gold placed as task
    seed 0 of ``tdrl-mj run --maps`` places them); or map text (with a 'G')."""
    if isinstance(value, Layout):
        return value
    if isinstance(value, os.PathLike):
        return load_map(value).task(0)[0]
    if isinstance(value, str) and "\n" not in value:
        if value in NAMED_LAYOUTS:
            return named_layout(value)
        if not os.path.exists(value):
            raise ValueError(f"layout {value!r} is neither a named layout "
                             f"({', '.join(NAMED_LAYOUTS)}) nor an existing map file "
                             "(give a path, a Layout or map text)")
        return load_map(value).task(0)[0]
    if not isinstance(value, str):
        raise TypeError(f"layout must be a Layout, a map file path, a named layout or map "
                        f"text, not {type(value).__name__}")
    return parse_layout(value)


def _apply_task(layout: Layout, task: dict[str, Any] | None) -> Layout:
    if not task:
        return layout
    unknown = set(task) - {"start", "gold", "transposed"}
    if unknown:
        raise ValueError(f"reset options 'task': unknown keys {sorted(unknown)} "
                         "(use start, gold, transposed)")
    if "start" in task or "gold" in task:
        layout = layout.with_task(start=tuple(task.get("start", layout.start)),
                                  gold=tuple(task.get("gold", layout.gold)))
    if task.get("transposed"):
        layout = layout.transposed()
    return layout
