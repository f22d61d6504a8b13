"""The house's shape: data flows one way. Every import among ``lift_bench``'s modules (at the
top of a file or inside a function, where the commands import lazily) goes to a module of
the same layer or a lower one, and no chain of imports comes back to where it started."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "lift_bench"

# bottom to top; a module belongs to the layer of its longest matching prefix
LAYERS = [
    # helpers every layer may use: errors, validation, files written whole, the store, processes
    ["errors", "schema", "staging", "store", "workers", "progress", "sumo_tools", "edgedata", "standstills",
     "seed_stats", "__init__"],
    ["config", "scenario_files", "presets"],  # what to simulate, and with which parameters
    ["scenarios"],  # config -> SUMO files and departures
    ["models"],  # scenario -> one model's run
    ["runner", "measures", "edge_table", "sweep_plan"],  # model runs -> the run folder's edge series
    ["analysis", "plots", "evaluate", "diagrams", "sweep_compare"],  # edge series -> metrics and figures
    ["views"],
    ["report", "bench", "sweep", "calibration"],
    ["cli", "__main__"],
]


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" and len(parts) > 1 else parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The package's modules ``name`` imports (a name imported from a package counts as its
    submodule where there is one)."""
    package = name.split(".") if path.name == "__init__.py" and name != "__init__" else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name.removeprefix("lift_bench.") for a in node.names if a.name.startswith("lift_bench")]
        elif isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("lift_bench")):
            if node.level:
                base = ".".join(package[:len(package) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module.removeprefix("lift_bench").removeprefix(".")
            targets = [f"{base}.{a.name}".strip(".") for a in node.names]
        else:
            continue
        for target in targets:
            while target and target not in MODULES:
                target = target.rpartition(".")[0]
            found.add(target or "__init__")
    found.discard(name)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def layer(name: str) -> int:
    matches = [(len(prefix), i) for i, layer_ in enumerate(LAYERS) for prefix in layer_
               if name == prefix or name.startswith(prefix + ".")]
    if not matches:
        pytest.fail(f"lift_bench.{name} has no layer in tests/test_house.py: place it")
    return max(matches)[1]


def test_the_graph_sees_lazy_imports():
    """The reader finds what a command imports inside its function, and a package's names."""
    assert "report" in GRAPH["cli.analysis"] and "errors" in GRAPH["cli.analysis"]
    assert "models.lift.engine" in GRAPH["models.lift"]


def test_no_import_goes_up_a_layer():
    upward = [f"{a} (layer {layer(a)}) imports {b} (layer {layer(b)})"
              for a, targets in GRAPH.items() for b in targets if layer(b) > layer(a)]
    assert not upward, upward


def test_no_import_circle():
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(name: str, path: list[str]) -> None:
        state[name] = 1
        for target in sorted(GRAPH[name]):
            if state.get(target) == 1:
                pytest.fail("import circle: " + " -> ".join(path[path.index(target):] + [name, target]))
            if target not in state:
                visit(target, path + [name])
        state[name] = 2

    for name in sorted(GRAPH):
        if name not in state:
            visit(name, [])
