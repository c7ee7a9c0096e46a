"""The package's imports point down only: world → sim → render → envs → agents → experiments
→ cli, and no cycle between packages or between files.

Every module under `tdrl_mj/` is parsed (ast, nothing imported), each package-internal
import — at the top of a module or inside a function, under `TYPE_CHECKING` or not — is
mapped to the file it names and to that file's layer. `render` sits beside `envs`: it knows
worlds, physics and frames, never agents, experiments or the envs (the one edge between the
two, Gymnasium's `render()`, points from envs down to render).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "tdrl_mj"
LAYERS: tuple[str, ...] = ("world", "sim", "render", "envs", "agents", "experiments", "cli")
"""Bottom to top: a module may import its own package and the packages before it."""
ROOT_MODULE = "tdrl_mj"
"""`tdrl_mj/__init__.py` only sets the GL default and registers the Gymnasium ids."""


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES: dict[str, Path] = {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def resolve(name: str) -> str | None:
    """The longest prefix of a dotted name that is one of our modules (None: not ours)."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in MODULES:
            return candidate
        parts.pop()
    return None


def imports_of(module: str) -> set[str]:
    """Our modules that `module` imports (`from pkg import sub` counts as importing sub,
    `from pkg import name` as importing pkg)."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            names = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base
                     for alias in node.names]
        for name in names:
            target = resolve(name)
            if target is not None and target != module:
                found.add(target)
    return found


GRAPH: dict[str, set[str]] = {m: imports_of(m) for m in MODULES}


def layer(module: str) -> str | None:
    """The top-level package of `module` (None for the root module)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def test_every_module_belongs_to_a_layer() -> None:
    strays = sorted(m for m in MODULES if m != ROOT_MODULE and layer(m) not in LAYERS)
    assert not strays, f"modules outside the layers {LAYERS}: {strays}"


def test_no_upward_or_sideways_import() -> None:
    bad = []
    for module, targets in GRAPH.items():
        here = layer(module)
        if here is None:
            continue
        for target in sorted(targets):
            there = layer(target)
            if there is None:
                continue  # `import tdrl_mj` (its version): the root sits under everything
            if LAYERS.index(there) > LAYERS.index(here) or (
                    there != here and LAYERS.index(there) == LAYERS.index(here)):
                bad.append(f"{module} → {target}")
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of `graph` as a path (first node repeated at the end), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt):], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_no_cycle_between_files() -> None:
    cycle = _cycle(GRAPH)
    assert cycle is None, "import cycle: " + " → ".join(cycle or [])


def test_no_cycle_between_packages() -> None:
    """Packages at every depth (tdrl_mj.agents, tdrl_mj.agents.tdrl, ...): an edge from a
    module's package to the imported module's package when they differ."""
    packages: dict[str, set[str]] = {}

    def package_of(module: str) -> str:
        return module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]

    for module, targets in GRAPH.items():
        src = package_of(module)
        for target in targets:
            dst = package_of(target)
            if dst != src and not src.startswith(dst + ".") and not dst.startswith(src + "."):
                packages.setdefault(src, set()).add(dst)
    cycle = _cycle(packages)
    assert cycle is None, "package cycle: " + " → ".join(cycle or [])


@pytest.mark.parametrize(("source", "expected"), [
    ("from tdrl_mj.experiments.runner import run_task\n", {"tdrl_mj.experiments.runner"}),
    ("from tdrl_mj.sim import native\n", {"tdrl_mj.sim.native"}),
    ("from tdrl_mj.agents.tdrl import TDRLAgent\n", {"tdrl_mj.agents.tdrl"}),
    ("def f():\n    import tdrl_mj.world.layout\n", {"tdrl_mj.world.layout"}),
])
def test_the_walker_sees_imports(tmp_path: Path, source: str, expected: set[str],
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """The checker itself: top-level, `from pkg import sub` and function-local imports."""
    probe = "tdrl_mj.world._probe"
    path = tmp_path / "_probe.py"
    path.write_text(source, encoding="utf-8")
    monkeypatch.setitem(MODULES, probe, path)
    assert imports_of(probe) == expected
