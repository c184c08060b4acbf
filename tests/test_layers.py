"""The package's layers, checked on its source: what each layer may import, no private
simulation state read from outside ``sim/``, argparse only in ``cli.py``."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "locoadapt"

ABOVE_SIM = ("locoadapt.tasks", "locoadapt.learn", "locoadapt.experiments", "locoadapt.episode",
             "locoadapt.cli", "locoadapt.envs", "locoadapt.hardware", "locoadapt.robots.morf")


def _modules(sub: str = "") -> list[Path]:
    return sorted((SRC / sub).rglob("*.py"))


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


@pytest.mark.parametrize("path", _modules("control"), ids=lambda p: p.name)
def test_control_imports_no_robot_and_no_mujoco(path):
    bad = {n for n in _imports(path)
           if n.startswith(("locoadapt.robots", "locoadapt.sim", "locoadapt.tasks", "mujoco"))}
    assert not bad, f"{path.name} imports {sorted(bad)}"


@pytest.mark.parametrize("path", _modules("sim"), ids=lambda p: p.name)
def test_sim_imports_nothing_above_it(path):
    bad = {n for n in _imports(path) if n.startswith(ABOVE_SIM)}
    assert not bad, f"{path.name} imports {sorted(bad)}"


def test_argparse_only_in_cli():
    users = [p.relative_to(SRC).as_posix() for p in _modules() if "argparse" in _imports(p)]
    assert users == ["cli.py"]


def _private_attributes(paths: list[Path]) -> set[str]:
    """Names of the ``self._name`` attributes the given modules assign."""
    names = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store)
                    and isinstance(node.value, ast.Name) and node.value.id == "self"
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                names.add(node.attr)
    return names


def test_no_private_simulation_state_outside_sim():
    """The simulation's private index arrays and buffers (``self._qadr``, ``self._act``,
    ...) are read nowhere outside ``sim/``, and no module reaches into ``sim._...``."""
    private = _private_attributes(_modules("sim"))
    assert {"_qadr", "_act", "_vadr"} <= private
    found = []
    for path in _modules():
        if path.is_relative_to(SRC / "sim"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(node, ast.Attribute) and node.attr.startswith("_")):
                continue
            owner = node.value.id if isinstance(node.value, ast.Name) else ""
            if (owner == "sim" or node.attr in private) and owner not in ("self", "cls"):
                found.append(f"{path.relative_to(SRC)}:{node.lineno} {owner}.{node.attr}")
    assert not found, found


ROBOT_FOLDERS = ("robots/morf", "robots/quadruped")


@pytest.mark.parametrize("path", [p for p in _modules() if not any(
    p.is_relative_to(SRC / f) for f in ROBOT_FOLDERS)], ids=lambda p: p.relative_to(SRC).as_posix())
def test_no_robot_constants_outside_the_robot_folders(path):
    """Outside its own folder no module imports a robot's package or constants: robots are
    asked for by name from the registry (``locoadapt.robots.get_robot``)."""
    bad = {n for n in _imports(path) if n.startswith(("locoadapt.robots.morf",
                                                      "locoadapt.robots.quadruped"))}
    assert not bad, f"{path.relative_to(SRC)} imports {sorted(bad)}"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports, at the top or inside a function."""
    paths = {_module_name(p): p for p in _modules()}
    return {m: {n for n in _imports(p) if n in paths and n != m} for m, p in paths.items()}


def test_no_import_cycle():
    """No module imports itself through others (Tarjan's strongly connected components,
    function-level imports included)."""
    graph = _import_graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, cycles


LAYER_RANK = {"metrics": 1, "control": 1, "robots": 2, "sim": 3, "tasks": 4, "episode": 5,
              "assembly": 5, "learn": 5, "parallel": 6, "hardware": 6, "envs": 7, "replay": 7,
              "experiments": 8, "cli": 9}
"""The layers from the bottom (README, Layout); the modules not named (errors, io, schema,
paths, signals, budget, ...) are the base, rank 0."""


def _rank(module: str) -> int:
    parts = module.split(".")
    return LAYER_RANK.get(parts[1], 0) if len(parts) > 1 else 0


def test_no_import_runs_upward():
    graph = _import_graph()
    up = [f"{m} -> {d}" for m, deps in sorted(graph.items()) for d in sorted(deps)
          if _rank(d) > _rank(m)]
    assert not up, up
