"""The layout of docs/architecture.md, enforced: imports flow one way, engines stay in one module.

Every import in the package is read from the source (module level and inside functions), so a
lazy import cannot slip an arrow back up the flow.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "dubious_sim"

LAYERS = {
    "errors": 0,
    "world": 1,
    "observers": 2,
    "planning": 3,
    "execution": 4,
    "review": 5,
    "outputs": 6,
    "folders": 6,
    "experiments": 7,
    "background": 7,
    "commands": 8,
    "pipeline": 8,
    "cli": 9,
}
"""The data flow: a module may import from its own layer and the layers before it."""

ENGINES = {
    "ruckig": "execution/timing.py",
    "mujoco": "execution/tracking.py",
    "rerun": "review/recording.py",
    "matplotlib": "review/figures.py",
    "ray": "experiments/sweep.py",
}
"""Each engine is imported by exactly one module, which translates its errors into ours."""


def modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if p.name != "__init__.py")


def top(path: Path) -> str:
    """The layer a file belongs to: its subpackage, or its module name at the top."""
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, dotted name) of every import in the file, at any depth."""
    found = []
    for node in ast.walk(ast.parse(path.read_text("utf-8"))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "dubious_sim":
                found += [(node.lineno, f"dubious_sim.{alias.name}") for alias in node.names]
            else:
                found.append((node.lineno, node.module))
    return found


def test_every_module_belongs_to_a_layer():
    assert {top(p) for p in modules()} <= set(LAYERS)


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_down_the_flow(path: Path):
    here = LAYERS[top(path)]
    wrong = []
    for line, name in imports(path):
        parts = name.split(".")
        if parts[0] != "dubious_sim" or len(parts) < 2:
            continue
        target = parts[1]
        if target == "__version__":
            continue  # the package's own metadata
        if target not in LAYERS:
            wrong.append(f"line {line}: {name}: no such part of the package")
        elif LAYERS[target] > here:
            wrong.append(f"line {line}: {name} ({target} comes after {top(path)})")
    assert not wrong, "\n".join(wrong)


def test_only_the_command_line_imports_the_pipeline():
    users = {str(p.relative_to(PACKAGE)) for p in modules()
             if any(n.startswith("dubious_sim.pipeline") for _, n in imports(p))}
    assert users <= {"cli.py"}


@pytest.mark.parametrize("engine", sorted(ENGINES))
def test_each_engine_is_imported_in_one_module(engine: str):
    users = {str(p.relative_to(PACKAGE)) for p in modules()
             if any(n == engine or n.startswith(f"{engine}.") for _, n in imports(p))}
    assert users <= {ENGINES[engine]}, users
