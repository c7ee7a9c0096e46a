"""Hyperparameters of the stable-baselines3 DQN baseline on a held-out task (`sb3_dqn`).

The pretrained network (its architecture, observation encoding and the pretraining that made
it) lives in the model directory (`model.PretrainedModel`); these are the settings of the
*continued* learning on one task, chosen on the training families M1–M8 only
(docs/BASELINES.md gives what was tried and measured).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class DQNConfig:
    """Continued learning of one run: ε-greedy exploration and SB3 DQN's update schedule."""

    epsilon0: float = 0.5
    """ε of episode 0. The pretrained net does not find the gold by itself (docs/BASELINES.md):
    at ε0 = 0.1 its near-deterministic greedy policy loops (5 of 6 episodes capped on a
    training-family task); at 0.5 more episodes find the gold."""
    epsilon_decay: float = 0.85
    """Per-episode factor: ε_e = max(ε_min, ε0 · decay^e)."""
    epsilon_min: float = 0.05
    """Floor of ε (SB3's `exploration_final_eps`; a greedy net can loop forever)."""
    learning_rate: float = 5e-4
    """Adam step size of the continued learning (a fresh optimizer per run)."""
    gamma: float = 0.99
    """Discount: DQN's bootstrapped targets diverge at γ = 1; the step penalty still makes
    shorter paths better."""
    batch_size: int = 32
    """Transitions per gradient step (SB3's default)."""
    train_freq: int = 4
    """A gradient step every `train_freq` primitives (SB3's default)."""
    gradient_steps: int = 1
    """Gradient steps each time (SB3's default)."""
    learning_starts: int = 100
    """Primitives of the run before the first gradient step (SB3's default)."""
    target_update_interval: int = 500
    """Primitives between hard target-network copies (τ = 1)."""
    buffer_size: int = 50_000
    """Replay capacity: more than any run's primitives at the usual caps."""
    max_grad_norm: float = 10.0
    """Gradient-norm clip (SB3's default)."""
    model: str | None = None
    """Pretrained model directory (`tdrl-mj train-sb3`); None: the shipped one."""

    def __post_init__(self) -> None:
        checks = (("epsilon0", 0.0 <= self.epsilon0 <= 1.0, "in [0, 1]"),
                  ("epsilon_decay", 0.0 <= self.epsilon_decay <= 1.0, "in [0, 1]"),
                  ("epsilon_min", 0.0 <= self.epsilon_min <= 1.0, "in [0, 1]"),
                  ("learning_rate", self.learning_rate >= 0.0, ">= 0"),
                  ("gamma", 0.0 <= self.gamma < 1.0, "in [0, 1)"),
                  ("batch_size", self.batch_size >= 1, ">= 1"),
                  ("train_freq", self.train_freq >= 1, ">= 1"),
                  ("gradient_steps", self.gradient_steps >= 0, ">= 0"),
                  ("learning_starts", self.learning_starts >= 0, ">= 0"),
                  ("target_update_interval", self.target_update_interval >= 1, ">= 1"),
                  ("buffer_size", self.buffer_size >= 1, ">= 1"),
                  ("max_grad_norm", self.max_grad_norm > 0.0, "> 0"))
        for name, ok, want in checks:
            if not ok:
                raise ValueError(f"DQNConfig.{name}={getattr(self, name)!r} must be {want}")

    def epsilon(self, episode: int) -> float:
        """ε of `episode` (counted from 0)."""
        return max(self.epsilon_min, self.epsilon0 * self.epsilon_decay ** episode)
