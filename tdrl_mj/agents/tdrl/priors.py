"""The prior functions TDRL transfers between tasks (thesis §3.4.1, §3.5), as small nets.

Per subgoal type i, one MLP each (thesis: one hidden layer, 1–18 units, back-propagation):

- ``h.<type>``: H⁻_i(f(s), f_g(s)) → log H (a monotone transform that gives more resolution
  to good subgoals). With f_g = placeholder it is the type-level H⁻_i(f(s)) of "search for
  type i". The gold has no H net: H_G = 1 by eq. (1).
- ``q.<type>``: Q⁻_i(f(s), f_g(s)) → 5 values, one per primitive. The net predicts
  "steps until success after the primitive" y_a; Q⁻ = 1 − 0.01·y_a (the converged value of
  the local reward +1 at g, −0.01 per primitive).
- ``ha``: H⁻_a(f(s)) → log H of each primitive's outcome seen as a relative subgoal.

Plus the achievability histograms (`Achievability`) collected from TDRL's own pursuits.

**Input encoding** (inside the nets, recorded in the manifest): every (distance, bearing)
slot becomes (visible, distance / distance_scale, sin, cos); an empty slot (placeholder
distance) becomes (0, 1, 0, 0). The placeholder is recognised from the task's own map
diagonal, so priors move between map sizes. Bearings as sin/cos avoid the ±π seam.

**Determinism**: training is seeded, on CPU, with `torch.use_deterministic_algorithms(True)`
and one thread; the agent evaluates the nets in numpy (float64), which is also ~10× faster
than torch for the handful of rows it needs per new cell.

**Persistence**: a directory with `manifest.json` (feature layout, slot counts, type set,
versions, fit quality), `weights.npz` (float32 arrays, no pickle) and `achievability.json`.
Loading into a world with another feature layout raises a one-line `PriorsError` naming
what differs and the fix.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import tdrl_mj
from tdrl_mj.agents.manifest import file_stamp, fingerprint, read_manifest
from tdrl_mj.agents.tdrl.achievability import Achievability

FORMAT = "tdrl_mj.priors"
FORMAT_VERSION = 1
ENCODING = ("slot->(visible, distance/distance_scale, sin(bearing), cos(bearing)); "
            "empty->(0,1,0,0); f_g of a remembered out-of-sight instance->(0,d,sin,cos)")
STEP_COST = 0.01
DEFAULT_DIR = Path(__file__).resolve().parents[2] / "priors" / "default"
VARIANTS = ("unsplit", "split")


class PriorsError(ValueError):
    """Priors that cannot serve this world. `str()` is one line naming the difference."""


# --------------------------------------------------------------------------- encoding
def encode_pairs(pairs: np.ndarray, placeholder: float, scale: float) -> np.ndarray:
    """(..., k, 2) (distance, bearing) → (..., 4k) encoded; placeholders → (0, 1, 0, 0)."""
    d = pairs[..., 0].astype(np.float64)
    th = pairs[..., 1].astype(np.float64)
    vis = d < placeholder - 1e-6
    out = np.empty((*pairs.shape[:-1], 4), dtype=np.float64)
    out[..., 0] = vis
    out[..., 1] = np.where(vis, d / scale, 1.0)
    out[..., 2] = np.where(vis, np.sin(th), 0.0)
    out[..., 3] = np.where(vis, np.cos(th), 0.0)
    return out.reshape((*pairs.shape[:-2], -1))


def encode_state(features: np.ndarray, placeholder: float, scale: float) -> np.ndarray:
    """f(s) (flat, 2 per slot) → the nets' state encoding (4 per slot)."""
    f = np.asarray(features, dtype=np.float64)
    return encode_pairs(f.reshape((*f.shape[:-1], -1, 2)), placeholder, scale)


def encode_instance(pair: tuple[float, float] | None, scale: float, *,
                    in_sight: bool = True) -> np.ndarray:
    """f_g(s) → 4 numbers; None (a search entry: no instance) → the empty-slot code.

    `in_sight=False` encodes a *remembered* instance: one seen earlier, out of sight from s,
    whose (distance, bearing) the agent works out from its own cell and the instance's
    (instances carry their cells, thesis §3.4.1, §4.1). Flag 0 with a unit (sin, cos) cannot be
    mistaken for the empty code, whose (sin, cos) is (0, 0).
    """
    if pair is None:
        return np.array([0.0, 1.0, 0.0, 0.0])
    d, th = pair
    return np.array([1.0 if in_sight else 0.0, d / scale, math.sin(th), math.cos(th)])


# --------------------------------------------------------------------------- nets
@dataclass
class Net:
    """One-hidden-layer tanh MLP with input/output standardisation, evaluated in numpy."""

    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray
    x_mean: np.ndarray
    x_std: np.ndarray
    y_mean: np.ndarray
    y_std: np.ndarray
    fit: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("w1", "b1", "w2", "b2", "x_mean", "x_std", "y_mean", "y_std"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=np.float64))
        self._w2_by_output = np.ascontiguousarray(self.w2.T)   # (outputs, hidden)
        self._splits: dict[int, tuple[np.ndarray, ...]] = {}   # `paired`'s views, per k

    @property
    def inputs(self) -> int:
        return self.w1.shape[0]

    @property
    def outputs(self) -> int:
        return self.w2.shape[1]

    @property
    def hidden(self) -> int:
        return self.w1.shape[1]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The net on rows of x (BLAS products: for training checks and whole sample sets;
        a row's rounding depends on the rows beside it, see `paired`)."""
        z = (np.atleast_2d(x) - self.x_mean) / self.x_std
        h = np.tanh(z @ self.w1 + self.b1)
        return (h @ self.w2 + self.b2) * self.y_std + self.y_mean

    def paired(self, state: np.ndarray, items: np.ndarray) -> np.ndarray:
        """The net on [state, item] for every row of `items` (n, m): what the agent asks.

        Each row's float does not depend on the rows evaluated with it, so the agent may
        batch its queries as it likes (`TDRLAgent._fill_priors`) and get what one-by-one
        queries give, bit for bit. BLAS's blocked products round a row differently with
        the batch's size and the row's place in it; here the state's share of the first
        layer is one fixed-shape product, each item's share is added input by input, and
        the second layer sums every output over the hidden units in one fixed order.
        Equal to `__call__` on the concatenated rows up to rounding, and bit for bit to
        `paired_reference`, the same arithmetic written plainly (both tested); this one
        keeps the input split per state size and forms the items' products in one step,
        since the agent asks after every new cell.
        """
        k = state.size
        split = self._splits.get(k)
        if split is None:
            split = self._splits[k] = (self.x_mean[:k], self.x_std[:k], self.w1[:k],
                                       self.x_mean[k:], self.x_std[k:], self.w1[k:])
        mean_s, std_s, w_s, mean_i, std_i, w_i = split
        pre = ((np.ravel(state) - mean_s) / std_s) @ w_s + self.b1    # (hidden,): shared
        shares = ((np.atleast_2d(items) - mean_i) / std_i)[:, :, None] * w_i   # (n, m, hidden)
        for j in range(shares.shape[1]):
            pre = pre + shares[:, j]                                   # input by input
        h = np.tanh(np.broadcast_to(pre, (len(shares), self.hidden)))
        out = (h[:, None, :] * self._w2_by_output).sum(axis=-1)       # (n, outputs)
        return (out + self.b2) * self.y_std + self.y_mean

    def paired_reference(self, state: np.ndarray, items: np.ndarray) -> np.ndarray:
        """`paired` written plainly: the same operations in the same order."""
        k = state.size
        z_state = (np.ravel(state) - self.x_mean[:k]) / self.x_std[:k]
        pre = z_state @ self.w1[:k] + self.b1
        z_items = (np.atleast_2d(items) - self.x_mean[k:]) / self.x_std[k:]
        for j, weights in enumerate(self.w1[k:]):
            pre = pre + z_items[:, j:j + 1] * weights
        h = np.tanh(np.broadcast_to(pre, (len(z_items), self.hidden)))
        out = (h[:, None, :] * self._w2_by_output).sum(axis=-1)
        return (out + self.b2) * self.y_std + self.y_mean

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}.{k}": getattr(self, k).astype(np.float32)
                for k in ("w1", "b1", "w2", "b2", "x_mean", "x_std", "y_mean", "y_std")}

    @classmethod
    def from_arrays(cls, arrays: Any, prefix: str, fit: dict[str, float] | None = None) -> Net:
        return cls(**{k: arrays[f"{prefix}.{k}"] for k in
                      ("w1", "b1", "w2", "b2", "x_mean", "x_std", "y_mean", "y_std")},
                   fit=dict(fit or {}))


# --------------------------------------------------------------------------- the set
@dataclass
class Priors:
    """The prior nets and achievability of one feature layout (one type set)."""

    feature_layout: dict[str, Any]
    types: tuple[str, ...]
    split_corners: bool
    nets: dict[str, Net]
    achievability: Achievability
    distance_scale: float = 24.0
    p_prior: float = 2.0
    meta: dict[str, Any] = field(default_factory=dict)
    source: str = "<memory>"
    gold_samples: str = "everywhere"
    """What Q⁻_G and H⁻_a were trained on (`TrainConfig.gold_samples`); sets saved before
    the option existed were trained ``everywhere``."""

    def gold_prior_defined(self, gold_in_sight: bool) -> bool:
        """Whether Q⁻_G and H⁻_a may be used at a state: always when trained everywhere,
        else only with the gold in sight (thesis §4.3.3: "undefined for other regions")."""
        return gold_in_sight or self.gold_samples == "everywhere"

    # ----------------------------------------------------------------- queries
    def h_minus(self, kind: str, state_enc: np.ndarray, inst_enc: np.ndarray) -> np.ndarray:
        """H⁻ of type `kind` for rows of instance encodings (shape (n, 4)); gold → 1."""
        net = self.nets.get(f"h.{kind}")
        if net is None:
            return np.ones(inst_enc.shape[0])
        return np.exp(net.paired(state_enc, inst_enc)[:, 0])

    def q_minus(self, kind: str, state_enc: np.ndarray, inst_enc: np.ndarray) -> np.ndarray:
        """Q⁻ rows (n, 5) = 1 − 0.01 · predicted steps until success after each primitive.
        A row does not depend on the rows queried with it (`Net.paired`)."""
        return 1.0 - STEP_COST * self.nets[f"q.{kind}"].paired(state_enc, inst_enc)

    def h_action(self, state_enc: np.ndarray) -> np.ndarray:
        """H⁻_a(f(s)): five utilities of the primitives' outcomes as relative subgoals."""
        return np.exp(self.nets["ha"](state_enc)[0])

    # ----------------------------------------------------------------- checks
    def check_layout(self, feature_layout: dict[str, Any], split_corners: bool) -> None:
        """PriorsError (one line) unless these priors were trained for this layout."""
        if feature_layout and _norm(feature_layout) != _norm(self.feature_layout):
            mine, theirs = _slots(self.feature_layout), _slots(feature_layout)
            raise PriorsError(
                f"priors {self.source} expect feature layout {mine} but the world has "
                f"{theirs}; train priors for this layout (tdrl-mj train-priors --variant "
                f"{'split' if split_corners else 'unsplit'}) or pass --priors with a "
                f"matching set")
        if split_corners != self.split_corners:
            want = "split" if split_corners else "unsplit"
            have = "split" if self.split_corners else "unsplit"
            raise PriorsError(f"priors {self.source} use {have} corner types but the world "
                              f"uses {want} ones; load the "
                              f"'{want}' variant (tdrl-mj train-priors --variant {want})")

    def fingerprint(self) -> str:
        """What of this set decides an agent's behaviour — the nets' weights, the
        achievability, the layout and encoding settings — in 16 hex digits (not the fit
        statistics or the command that trained it); kept in every TDRL run record."""
        arrays: dict[str, np.ndarray] = {}
        for name, net in sorted(self.nets.items()):
            arrays.update(net.arrays(name))
        return fingerprint(arrays, {
            "feature_layout": self.feature_layout, "types": list(self.types),
            "split_corners": self.split_corners, "distance_scale": self.distance_scale,
            "p_prior": self.p_prior, "gold_samples": self.gold_samples,
            "achievability": self.achievability.to_dict()})

    # ----------------------------------------------------------------- persistence
    def manifest(self) -> dict[str, Any]:
        return {"format": FORMAT, "format_version": FORMAT_VERSION,
                "package_version": tdrl_mj.__version__, "numpy_version": np.__version__,
                "torch_version": self.meta.get("torch_version"),
                "feature_layout": self.feature_layout,
                "slot_counts": {t: n for t, n in self.feature_layout.get("slots", [])},
                "types": list(self.types), "split_corners": self.split_corners,
                "encoding": ENCODING, "distance_scale": self.distance_scale,
                "p_prior": self.p_prior, "gold_samples": self.gold_samples,
                "nets": {name: {"inputs": net.inputs, "hidden": net.hidden,
                                "outputs": net.outputs, "fit": net.fit}
                         for name, net in sorted(self.nets.items())},
                "meta": {k: v for k, v in self.meta.items() if k != "torch_version"}}

    def save(self, directory: str | Path) -> Path:
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {}
        for name, net in sorted(self.nets.items()):
            arrays.update(net.arrays(name))
        np.savez_compressed(out / "weights.npz", **arrays)
        (out / "achievability.json").write_text(
            json.dumps(self.achievability.to_dict(), sort_keys=True) + "\n")
        (out / "manifest.json").write_text(json.dumps(self.manifest(), indent=1,
                                                      sort_keys=True) + "\n")
        return out

    @classmethod
    def load(cls, directory: str | Path) -> Priors:
        path = Path(directory)
        manifest = read_manifest(path, format=FORMAT, version=FORMAT_VERSION,
                                 what="a prior set", make="tdrl-mj train-priors --out DIR",
                                 fix="retrain the priors", error=PriorsError)
        with np.load(path / "weights.npz", allow_pickle=False) as arrays:
            nets = {name: Net.from_arrays(arrays, name, info.get("fit"))
                    for name, info in manifest["nets"].items()}
        ach_path = path / "achievability.json"
        achievability = (Achievability.from_dict(json.loads(ach_path.read_text()))
                         if ach_path.is_file() else Achievability())
        meta = dict(manifest.get("meta", {}))
        meta["torch_version"] = manifest.get("torch_version")
        return cls(feature_layout=manifest["feature_layout"], types=tuple(manifest["types"]),
                   split_corners=bool(manifest["split_corners"]), nets=nets,
                   achievability=achievability,
                   distance_scale=float(manifest["distance_scale"]),
                   p_prior=float(manifest["p_prior"]), meta=meta, source=str(path),
                   gold_samples=str(manifest.get("gold_samples", "everywhere")))


def _norm(layout: dict[str, Any]) -> Any:
    return json.loads(json.dumps(layout, sort_keys=True))


def _slots(layout: dict[str, Any]) -> str:
    slots = layout.get("slots", [])
    return "{" + ", ".join(f"{t}:{n}" for t, n in slots) + "}"


def resolve_priors(directory: str | Path | None, split_corners: bool) -> Priors:
    """Load a prior set: DIR itself when it holds a manifest, else DIR/split or DIR/unsplit
    by the world's corner types; None means the shipped default set."""
    base = Path(directory) if directory is not None else DEFAULT_DIR
    if (base / "manifest.json").is_file():
        return Priors.load(base)
    variant = base / ("split" if split_corners else "unsplit")
    if (variant / "manifest.json").is_file():
        return Priors.load(variant)
    raise PriorsError(f"{base}: no prior set here (want manifest.json or {variant.name}/"
                      "manifest.json; make one with tdrl-mj train-priors --out DIR)")


_CACHE: dict[tuple[str, bool, tuple[Any, ...]], Priors] = {}


def cached_priors(directory: str | Path | None, split_corners: bool) -> Priors:
    """`resolve_priors` memoised per process: many runs in one worker load once; a set
    saved anew in the same directory (`file_stamp`) is loaded again. The nets are read-only
    after loading; achievability is copied by each agent before it learns."""
    base = (Path(directory) if directory is not None else DEFAULT_DIR).resolve()
    stamp = file_stamp(*(base / sub / name for sub in ("", "unsplit", "split")
                         for name in ("manifest.json", "weights.npz", "achievability.json")))
    key = (str(base), split_corners, stamp)
    hit = _CACHE.get(key)
    if hit is None:
        hit = _CACHE[key] = resolve_priors(directory, split_corners)
    return hit


# --------------------------------------------------------------------------- training
def fit_net(x: np.ndarray, y: np.ndarray, *, hidden: int, seed: int, epochs: int = 60,
            batch: int = 512, lr: float = 3e-3, center_weight: float = 0.0,
            weight_decay: float = 1e-5) -> Net:
    """Train one MLP deterministically (seeded, CPU, deterministic algorithms, 1 thread).

    `center_weight` adds a loss on the outputs minus their row mean: for Q⁻ what decides
    exploration is the ranking of the five primitives, a difference of 1–2 steps on a level
    of tens, which plain MSE would drown in the level's error.
    """
    import torch

    if not 1 <= hidden <= 18:
        raise ValueError(f"hidden units must be in 1..18 (thesis §3.4.1), got {hidden}")
    threads = torch.get_num_threads()
    deterministic = torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    try:
        return _fit(torch, x, y, hidden=hidden, seed=seed, epochs=epochs, batch=batch, lr=lr,
                    center_weight=center_weight, weight_decay=weight_decay)
    finally:
        torch.use_deterministic_algorithms(deterministic)
        torch.set_num_threads(threads)


def _fit(torch: Any, x: np.ndarray, y: np.ndarray, *, hidden: int, seed: int, epochs: int,
         batch: int, lr: float, center_weight: float, weight_decay: float) -> Net:
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64).reshape(len(x), -1)
    x_mean, x_std = x.mean(0), x.std(0)
    x_std = np.where(x_std < 1e-6, 1.0, x_std)
    y_mean, y_std = y.mean(0), y.std(0)
    y_std = np.where(y_std < 1e-6, 1.0, y_std)
    if center_weight:  # one scale for all outputs keeps their differences meaningful
        y_mean = np.full_like(y_mean, y.mean())
        y_std = np.full_like(y_std, max(float(y.std()), 1e-6))
    gen = torch.Generator().manual_seed(int(seed))
    torch.manual_seed(int(seed))
    xt = torch.tensor((x - x_mean) / x_std, dtype=torch.float32)
    yt = torch.tensor((y - y_mean) / y_std, dtype=torch.float32)
    model = torch.nn.Sequential(torch.nn.Linear(x.shape[1], hidden), torch.nn.Tanh(),
                                torch.nn.Linear(hidden, y.shape[1]))
    opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, epochs))
    n = len(xt)
    for _ in range(epochs):
        order = torch.randperm(n, generator=gen)
        for lo in range(0, n, batch):
            idx = order[lo:lo + batch]
            pred = model(xt[idx])
            target = yt[idx]
            loss = torch.mean((pred - target) ** 2)
            if center_weight:
                pc = pred - pred.mean(1, keepdim=True)
                tc = target - target.mean(1, keepdim=True)
                loss = loss + center_weight * torch.mean((pc - tc) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
        sched.step()
    first, last = model[0], model[2]
    return Net(w1=first.weight.detach().double().numpy().T, b1=first.bias.detach().double().numpy(),
               w2=last.weight.detach().double().numpy().T, b2=last.bias.detach().double().numpy(),
               x_mean=x_mean, x_std=x_std, y_mean=y_mean, y_std=y_std)


def fit_quality(net: Net, x: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """MSE and R² of a net on samples (in the net's target units)."""
    if len(x) == 0:
        return {"mse": float("nan"), "r2": float("nan"), "n": 0}
    y = np.asarray(y, dtype=np.float64).reshape(len(x), -1)
    pred = net(x)
    mse = float(np.mean((pred - y) ** 2))
    var = float(np.mean((y - y.mean(0)) ** 2))
    return {"mse": mse, "r2": 1.0 - mse / var if var > 0 else float("nan"), "n": len(x)}
