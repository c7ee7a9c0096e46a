"""The stable-baselines3 pieces the baseline uses, behind a small, tested surface.

The harness drives the loop (act → world steps → observe), so SB3's `DQN.learn()` (which
drives an env itself) is not used. What is used of SB3 2.9:

- `DQN(...)` built on a spaces-only env (`_SpacesOnly`, never stepped): its `policy.q_net`
  and `policy.q_net_target`, its optimizer and its `replay_buffer`;
- the update of `DQN.train(gradient_steps, batch_size)` (Huber loss, Adam, gradient
  clipping): `DQNLearner.train` makes the same tensor calls in the same order without the
  per-call bookkeeping that changes no number here (`_lean_step`; the stock call stays as
  the reference, `use_stock_update`, and the two leave the same weights bit for bit);
- `ReplayBuffer`, subclassed (`_seeded_buffer_class`) so that `sample` draws its indices
  from the run's explicit `numpy.random.Generator` instead of the global `np.random`;
- `stable_baselines3.common.utils.polyak_update` for the hard target copies (τ = 1), which
  SB3 does inside `DQN._on_step` — a private method that also runs SB3's own ε schedule;
- `set_logger(Logger(None, []))`: `train` records its loss into the model's logger, which
  only `learn()` would otherwise create.

Everything else (ε-greedy from the run's Generator, when to train, when to copy the target)
is `DQNLearner`'s own, ~40 lines. `tests/test_sb3.py` pins the SB3 behaviour relied on.

torch and SB3 are imported only here and only when a learner is built (`require_sb3`), so
`import tdrl_mj` never loads torch; without SB3 the error is one line naming the install.

A pretrained model is a directory: `manifest.json` (format, the pretraining spec and its
hash, the network's shape, the observation encoding, versions, what the pretraining spent)
and `weights.npz` (the Q-network's float32 arrays, no pickle). `PretrainedModel.load`
refuses another format in one line (`PretrainedError`).
"""

from __future__ import annotations

import hashlib
import importlib
import json
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

import tdrl_mj
from tdrl_mj.agents.base import Observation
from tdrl_mj.agents.manifest import file_stamp, fingerprint
from tdrl_mj.agents.manifest import read_manifest as read_versioned_manifest
from tdrl_mj.agents.sb3.config import DQNConfig
from tdrl_mj.agents.tdrl.priors import encode_state

FORMAT = "tdrl_mj.sb3_dqn"
FORMAT_VERSION = 1
ENCODING = ("f(s) as TDRL's priors encode it: slot->(visible, distance/distance_scale, "
            "sin(bearing), cos(bearing)), empty->(0,1,0,0); then the cell as "
            "(row/(rows-1), col/(cols-1))")
INSTALL_HINT = ("the sb3 baseline needs stable-baselines3: pip install "
                "'stable-baselines3==2.9.2' (or make venv)")
DEFAULT_DIR = Path(__file__).resolve().parents[2] / "priors" / "sb3_dqn"


class SB3MissingError(ImportError):
    """stable-baselines3 (or torch) is not installed; `str()` is one line naming the fix."""


class PretrainedError(ValueError):
    """A model directory that cannot serve (absent, another format or spec); one line."""


def require_sb3() -> tuple[Any, Any]:
    """(torch, stable_baselines3), imported now; `SB3MissingError` when absent."""
    try:
        torch = importlib.import_module("torch")
        sb3 = importlib.import_module("stable_baselines3")
    except ImportError as exc:
        raise SB3MissingError(f"{INSTALL_HINT} ({exc.name or exc} is missing)") from None
    return torch, sb3


# --------------------------------------------------------------------------- encoding
def observation_size(num_features: int) -> int:
    """Inputs of the net: 4 per (distance, bearing) slot of f(s), plus row and col."""
    return 2 * num_features + 2


def encode_observation(obs: Observation, shape: tuple[int, int], placeholder: float,
                       scale: float) -> np.ndarray:
    """The net's input for `obs` (see `ENCODING`), float32."""
    if obs.features is None:
        raise ValueError("the sb3 baseline needs feature observations (needs_features=True)")
    rows, cols = shape
    r, c = obs.cell
    out = np.empty(observation_size(len(obs.features)), dtype=np.float32)
    out[:-2] = encode_state(obs.features, placeholder, scale)
    out[-2] = r / max(rows - 1, 1)
    out[-1] = c / max(cols - 1, 1)
    return out


# --------------------------------------------------------------------------- SB3 pieces
@cache
def _seeded_buffer_class() -> type:
    """`ReplayBuffer` whose `sample` draws from an explicit Generator (`rng` kwarg)."""
    _, _ = require_sb3()
    from stable_baselines3.common.buffers import ReplayBuffer
    from stable_baselines3.common.type_aliases import ReplayBufferSamples

    class SeededReplayBuffer(ReplayBuffer):
        """SB3's buffer, sampled with the run's Generator, one env (the harness drives one
        world), no observation or reward normalisation (DQN passes no VecNormalize).

        `sample` draws the batch's indices from `rng`, then gathers the batch itself
        instead of through SB3's `_get_samples`, which asks the global `np.random` for
        env indices (`randint(0, 1)`: zeros, no state consumed) and converts with copies:
        ~180 µs a batch against ~90 µs here, once per DQN update. The tensors equal
        `_get_samples`'s, dtype and bits (`sample_reference`, tests/test_sb3.py)."""

        def __init__(self, *args: Any, rng: np.random.Generator, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            if self.n_envs != 1 or self.optimize_memory_usage:
                raise ValueError("SeededReplayBuffer serves one env without "
                                 "optimize_memory_usage")
            self.rng = rng

        def _batch_indices(self, batch_size: int) -> np.ndarray:
            upper = self.buffer_size if self.full else self.pos
            return self.rng.integers(0, upper, size=batch_size)

        def sample(self, batch_size: int, env: Any = None) -> Any:
            if env is not None:
                raise ValueError("SeededReplayBuffer does not normalise (env must be None)")
            torch = require_sb3()[0]
            idx = self._batch_indices(batch_size)
            dones = self.dones[idx, 0] * (1 - self.timeouts[idx, 0])
            data = (self.observations[idx, 0, :], self.actions[idx, 0, :],
                    self.next_observations[idx, 0, :], dones.reshape(-1, 1),
                    self.rewards[idx, 0].reshape(-1, 1))
            return ReplayBufferSamples(*(torch.from_numpy(np.ascontiguousarray(a))
                                         for a in data))

        def sample_reference(self, batch_size: int) -> Any:
            """The same batch through SB3's own `_get_samples` (the same `rng` draw)."""
            return self._get_samples(self._batch_indices(batch_size), env=None)

    return SeededReplayBuffer


def _spaces_only_env(obs_dim: int, num_actions: int) -> Any:
    """A Gymnasium env that only carries the spaces DQN is built from; never stepped."""
    import gymnasium

    class _SpacesOnly(gymnasium.Env):
        observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        action_space = gymnasium.spaces.Discrete(num_actions)

        def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any:
            raise RuntimeError("the tdrl_mj harness drives this model; the env is never run")

        def step(self, action: Any) -> Any:
            raise RuntimeError("the tdrl_mj harness drives this model; the env is never run")

    return _SpacesOnly()


class DQNLearner:
    """One SB3 DQN model driven step by step: greedy values, replay, train, target copy.

    Built from `weights` (a pretrained Q-network) or, when None, from torch's default
    initialisation seeded by `init_seed` inside `torch.random.fork_rng` (the global torch
    stream is left as it was). The replay buffer samples from `rng`.
    """

    def __init__(self, cfg: DQNConfig, *, obs_dim: int, num_actions: int,
                 net_arch: tuple[int, ...], rng: np.random.Generator,
                 weights: dict[str, np.ndarray] | None = None, init_seed: int = 0) -> None:
        torch, sb3 = require_sb3()
        from stable_baselines3.common.logger import Logger

        self.cfg, self.torch = cfg, torch
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(init_seed))
            self.model = sb3.DQN(
                "MlpPolicy", _spaces_only_env(obs_dim, num_actions),
                learning_rate=cfg.learning_rate, buffer_size=cfg.buffer_size,
                learning_starts=cfg.learning_starts, batch_size=cfg.batch_size,
                tau=1.0, gamma=cfg.gamma, train_freq=cfg.train_freq,
                gradient_steps=cfg.gradient_steps,
                target_update_interval=cfg.target_update_interval,
                max_grad_norm=cfg.max_grad_norm, device="cpu", seed=None,
                replay_buffer_class=_seeded_buffer_class(),
                replay_buffer_kwargs={"rng": rng, "handle_timeout_termination": False},
                policy_kwargs={"net_arch": list(net_arch),
                               "optimizer_kwargs": {"foreach": True}})
        # foreach: Adam's multi-tensor step, ~25 % cheaper on CPU than the single-tensor
        # one SB3 gets by default there, and bit for bit the same weights (tested)
        self.model.set_logger(Logger(folder=None, output_formats=[]))
        self.q_net = self.model.policy.q_net
        if weights is not None:
            self.load_weights(weights)
        self.copy_target()
        self.steps = 0
        self.updates = 0
        self._layers = self._numpy_layers()
        self._stock = False
        self._check_lean_update_applies()

    def use_stock_update(self) -> None:
        """Switch this learner to stock SB3's update, SB3's own batch gathering
        (`sample_reference`) and its default single-tensor Adam: the reference our two
        speed-ups are compared with (`tdrl-mj bench agent`; tests/test_sb3.py: the same
        weights, bit for bit)."""
        buffer = self.model.replay_buffer
        buffer.sample = lambda batch_size, env=None: buffer.sample_reference(batch_size)
        for group in self.model.policy.optimizer.param_groups:
            group["foreach"] = False
        self._stock = True

    # ----------------------------------------------------------------- acting
    def _numpy_layers(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(Wᵀ, b) of each Linear of the Q-network as numpy *views* of the parameters:
        Adam and `load_state_dict` write the tensors in place, so the views always hold
        the current weights. One torch call costs ~20 µs here against ~3 µs for numpy."""
        return [(w.detach().numpy().T, b.detach().numpy())
                for w, b in self._linear_params(self.q_net)]

    def greedy(self, x: np.ndarray) -> int:
        """argmax_a Q(x, a) (the first maximum), the Q-network evaluated in numpy."""
        h = x
        last = len(self._layers) - 1
        for i, (w, b) in enumerate(self._layers):
            h = h @ w + b
            if i < last:
                h = np.maximum(h, 0.0)
        return int(h.argmax())

    def greedy_torch(self, x: np.ndarray) -> int:
        """`greedy` through torch (the reference `tests/test_sb3.py` compares it with)."""
        torch = self.torch
        with torch.no_grad():
            q = self.q_net(torch.from_numpy(x).unsqueeze(0))
        return int(q.argmax())

    def q_values(self, x: np.ndarray) -> np.ndarray:
        """Q(x, ·) for rows of inputs, float64 (tests, inspection)."""
        torch = self.torch
        with torch.no_grad():
            return self.q_net(torch.from_numpy(np.atleast_2d(x))).double().numpy()

    # ----------------------------------------------------------------- learning
    def add(self, x: np.ndarray, action: int, reward: float, x_next: np.ndarray,
            done: bool) -> None:
        """Store a transition, then train / copy the target on SB3 DQN's schedule."""
        self.model.replay_buffer.add(x, x_next, np.array([action]), np.array([reward]),
                                     np.array([done]), [{}])
        self.steps += 1
        cfg = self.cfg
        if (self.steps >= cfg.learning_starts and self.steps % cfg.train_freq == 0
                and cfg.gradient_steps and self.model.replay_buffer.size() >= cfg.batch_size):
            self.train()
        if self.steps % cfg.target_update_interval == 0:
            self.copy_target()

    def train(self) -> None:
        """One call of SB3 DQN's `train(gradient_steps, batch_size)` with this config: stock
        SB3's after `use_stock_update`, else `_lean_step` per gradient step."""
        cfg = self.cfg
        if self._stock:
            self.model.train(gradient_steps=cfg.gradient_steps, batch_size=cfg.batch_size)
        else:
            for _ in range(cfg.gradient_steps):
                self._lean_step(cfg.batch_size)
            self.model._n_updates += cfg.gradient_steps
        self.updates += cfg.gradient_steps

    def _lean_step(self, batch_size: int) -> None:
        """One gradient step of `DQN.train` (SB3 2.9, `stable_baselines3/dqn/dqn.py`), the
        same tensor operations in the same order, so the same weights bit for bit
        (tests/test_sb3.py). Left out, as they change no number for this network: the
        train-mode switch (Linear and ReLU only), the learning-rate update (a constant
        schedule), the loss's `.item()` and the logger; the networks are evaluated through
        `F.linear`/`relu` on their parameters, which is what their modules' `forward`
        calls, without the module machinery around each call (~20 µs a call here). About
        0.75 of the stock call's time (`tdrl-mj bench agent`)."""
        torch, functional = self.torch, self.torch.nn.functional
        model = self.model
        data = model.replay_buffer.sample(batch_size, env=None)
        discounts = data.discounts if data.discounts is not None else model.gamma
        with torch.no_grad():
            next_q = self._forward(data.next_observations, self._target_params)
            next_q, _ = next_q.max(dim=1)
            next_q = next_q.reshape(-1, 1)
            target_q = data.rewards + (1 - data.dones) * discounts * next_q
        current_q = self._forward(data.observations, self._online_params)
        current_q = torch.gather(current_q, dim=1, index=data.actions.long())
        loss = functional.smooth_l1_loss(current_q, target_q)
        optimizer = model.policy.optimizer
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self._clipped, model.max_grad_norm)
        optimizer.step()

    def _forward(self, x: Any, params: list[tuple[Any, Any]]) -> Any:
        """The MlpPolicy Q-network (Linear, ReLU, …, Linear) on a batch."""
        functional = self.torch.nn.functional
        last = len(params) - 1
        for i, (weight, bias) in enumerate(params):
            x = functional.linear(x, weight, bias)
            if i < last:
                x = self.torch.relu(x)
        return x

    def _check_lean_update_applies(self) -> None:
        """`_lean_step`'s premises, checked once: SB3's Q-network is Flatten then
        Linear/ReLU layers (`_linear_params` checks those), the learning rate is constant,
        and the optimizer holds exactly the online network's parameters (those
        `clip_grad_norm_` clips: the target's have no gradient)."""
        torch, policy = self.torch, self.model.policy
        for net in (policy.q_net, policy.q_net_target):
            if not isinstance(net.features_extractor.flatten, torch.nn.Flatten):
                raise RuntimeError("DQNLearner's update assumes SB3's FlattenExtractor")
        schedule = self.model.lr_schedule
        if schedule(1.0) != schedule(0.0):
            raise RuntimeError("DQNLearner's update assumes a constant learning rate")
        online = list(policy.q_net.parameters())
        held = [p for group in policy.optimizer.param_groups for p in group["params"]]
        if [id(p) for p in held] != [id(p) for p in online]:
            raise RuntimeError("DQNLearner's update assumes the optimizer holds q_net's "
                               "parameters only")
        self._online_params = self._linear_params(policy.q_net)
        self._target_params = self._linear_params(policy.q_net_target)
        self._clipped = online

    def _linear_params(self, net: Any) -> list[tuple[Any, Any]]:
        """(weight, bias) of each Linear of an MlpPolicy Q-network, the live tensors; what
        `greedy` and `_forward` evaluate, so its layers must be Linear, ReLU, …, Linear."""
        torch = self.torch
        linears = [m for m in net.q_net if isinstance(m, torch.nn.Linear)]
        acts = [m for m in net.q_net if not isinstance(m, torch.nn.Linear)]
        if not all(isinstance(m, torch.nn.ReLU) for m in acts) or len(acts) != len(linears) - 1:
            raise RuntimeError("DQNLearner assumes SB3's MlpPolicy: Linear/ReLU layers")
        return [(m.weight, m.bias) for m in linears]

    def copy_target(self) -> None:
        """θ⁻ ← θ (SB3's `polyak_update` with τ = 1)."""
        from stable_baselines3.common.utils import polyak_update

        polyak_update(self.q_net.parameters(), self.model.policy.q_net_target.parameters(), 1.0)

    # ----------------------------------------------------------------- weights
    def weights(self) -> dict[str, np.ndarray]:
        """The Q-network's parameters as float32 numpy arrays (copies)."""
        return {k: v.detach().cpu().numpy().copy() for k, v in self.q_net.state_dict().items()}

    def load_weights(self, weights: dict[str, np.ndarray]) -> None:
        """Set the Q-network (and the target) from `weights`; a shape mismatch is an error."""
        torch = self.torch
        state = {k: torch.from_numpy(np.asarray(v, dtype=np.float32)) for k, v in
                 weights.items()}
        self.q_net.load_state_dict(state, strict=True)
        self.copy_target()


# --------------------------------------------------------------------------- persistence
def spec_hash(spec: dict[str, Any]) -> str:
    """A short hash of a pretraining spec (its canonical JSON)."""
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass
class PretrainedModel:
    """A pretrained Q-network with what made it."""

    weights: dict[str, np.ndarray]
    net_arch: tuple[int, ...]
    feature_layout: dict[str, Any]
    distance_scale: float
    spec: dict[str, Any]
    meta: dict[str, Any] = field(default_factory=dict)
    source: str = "<memory>"

    @property
    def hash(self) -> str:
        return spec_hash(self.spec)

    def fingerprint(self) -> str:
        """The weights and the settings they are read with (not the spec that made them:
        the same spec pretrained by other code is another model)."""
        return fingerprint(self.weights, {"net_arch": list(self.net_arch),
                                          "feature_layout": self.feature_layout,
                                          "distance_scale": self.distance_scale})

    def manifest(self) -> dict[str, Any]:
        torch, sb3 = require_sb3()
        return {"format": FORMAT, "format_version": FORMAT_VERSION,
                "package_version": tdrl_mj.__version__, "sb3_version": sb3.__version__,
                "torch_version": torch.__version__, "numpy_version": np.__version__,
                "net_arch": list(self.net_arch), "feature_layout": self.feature_layout,
                "encoding": ENCODING, "distance_scale": self.distance_scale,
                "spec": self.spec, "spec_hash": self.hash, "meta": self.meta}

    def save(self, directory: str | Path) -> Path:
        """Write weights.npz, then manifest.json (last: a directory with one is complete)."""
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(out / "weights.npz", **self.weights)
        tmp = out / "manifest.json.tmp"
        tmp.write_text(json.dumps(self.manifest(), indent=1, sort_keys=True) + "\n")
        tmp.replace(out / "manifest.json")
        return out

    @classmethod
    def load(cls, directory: str | Path) -> PretrainedModel:
        path = Path(directory)
        manifest = read_manifest(path)
        with np.load(path / "weights.npz", allow_pickle=False) as arrays:
            weights = {k: arrays[k] for k in arrays.files}
        return cls(weights=weights, net_arch=tuple(manifest["net_arch"]),
                   feature_layout=manifest["feature_layout"],
                   distance_scale=float(manifest["distance_scale"]), spec=manifest["spec"],
                   meta=dict(manifest.get("meta", {})), source=str(path))

    def check_layout(self, feature_layout: dict[str, Any]) -> None:
        """`PretrainedError` unless the model was pretrained on this feature layout."""
        if feature_layout and _norm(feature_layout) != _norm(self.feature_layout):
            raise PretrainedError(f"sb3 model {self.source} was pretrained on feature layout "
                                  f"{self.feature_layout.get('slots')} but the world has "
                                  f"{feature_layout.get('slots')}; pretrain one for it "
                                  "(tdrl-mj train-sb3)")


def read_manifest(path: Path) -> dict[str, Any]:
    """The manifest of a model directory, checked for format (`PretrainedError`)."""
    return read_versioned_manifest(path, format=FORMAT, version=FORMAT_VERSION,
                                   what="an sb3 model", make="tdrl-mj train-sb3 --out DIR",
                                   fix="pretrain it again: tdrl-mj train-sb3",
                                   error=PretrainedError)


def _norm(value: Any) -> Any:
    return json.loads(json.dumps(value, sort_keys=True))


_CACHE: dict[tuple[str, tuple[Any, ...]], PretrainedModel] = {}


def cached_model(directory: str | Path | None) -> PretrainedModel:
    """`PretrainedModel.load` memoised per process (runs in one worker load once; a model
    saved anew in the same directory is loaded again, see `manifest.file_stamp`)."""
    path = Path(directory) if directory is not None else DEFAULT_DIR
    key = (str(path.resolve()), file_stamp(path / "manifest.json", path / "weights.npz"))
    hit = _CACHE.get(key)
    if hit is None:
        hit = _CACHE[key] = PretrainedModel.load(path)
    return hit

