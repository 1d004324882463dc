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
    "plugins": 0,
    "world": 1,
    "observers": 2,
    "planning": 3,
    "execution": 4,
    "review": 5,
    "outputs": 6,
    "folders": 6,
    "experiments": 7,
    "background": 7,
    "existing_cache": 7,
    "commands": 8,
    "pipeline": 8,
    "cli": 9,
    "cli_parser": 9,
}
"""The data flow: a module may import from its own layer and the layers before it."""

ENGINES = {
    "ruckig": "execution/timing.py",
    "mujoco": "execution/tracking.py",
    "rerun": "review/recording.py",
    "matplotlib": "review/figures.py",
    "imageio_ffmpeg": "review/video.py",
    "ray": "experiments/sweep.py",
}
"""Each engine is imported by exactly one module, which translates its errors into ours."""


def modules(package: Path = PACKAGE) -> list[Path]:
    return sorted(p for p in package.rglob("*.py") if p.name != "__init__.py")


def top(path: Path) -> str:
    """The layer a file belongs to: its subpackage, or its module name at the top."""
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def dotted(path: Path, package: Path = PACKAGE) -> str:
    """The module name of a file of the package, e.g. dubious_sim.planning.direct."""
    rel = path.relative_to(package.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def imports(path: Path, package: Path = PACKAGE) -> list[tuple[int, str]]:
    """(line, dotted name) of every import in the file, at any depth (inside functions and
    `if TYPE_CHECKING:` too), relative ones resolved against the file's package: `from . import
    b` in pkg/a.py is pkg.b, `from .b import f` is pkg.b.f (the module is found by `module_of`).
    """
    here = dotted(path, package).split(".")
    if path.name != "__init__.py":
        here = here[:-1]  # the package the module is in
    found = []
    for node in ast.walk(ast.parse(path.read_text("utf-8"))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = here[:len(here) - node.level + 1] if node.level else []
            module = ".".join([*base, *([node.module] if node.module else [])])
            found += [(node.lineno, f"{module}.{alias.name}") for alias in node.names]
            if node.module:
                found.append((node.lineno, module))
    return found


def module_of(name: str, known: set[str]) -> str | None:
    """The longest prefix of `name` that is a module of the package (`known`), or None."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        candidate = ".".join(parts[:end])
        if candidate in known:
            return candidate
    return None


def import_circles(package: Path) -> list[list[str]]:
    """Every import circle among the package's modules (its __init__ files included), each as
    the modules in order with the first repeated at the end; [] when imports form no circle.
    Every import counts: a lazy one inside a function closes a circle as surely as one at the
    top of the file (the import of either module then depends on the other)."""
    files = sorted(package.rglob("*.py"))
    known = {dotted(p, package) for p in files}
    edges: dict[str, set[str]] = {}
    for p in files:
        source = dotted(p, package)
        targets = {module_of(name, known) for _, name in imports(p, package)}
        edges[source] = {t for t in targets if t is not None and t != source
                         and not source.startswith(t + ".")}  # a package's own parents
    circles, state, stack = [], dict.fromkeys(edges, 0), []

    def visit(node: str) -> None:  # depth first: 0 new, 1 on the stack, 2 done
        state[node] = 1
        stack.append(node)
        for target in sorted(edges[node]):
            if state[target] == 1:
                circles.append([*stack[stack.index(target):], target])
            elif state[target] == 0:
                visit(target)
        stack.pop()
        state[node] = 2

    for node in sorted(edges):
        if state[node] == 0:
            visit(node)
    return circles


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


def test_no_import_circle():
    assert import_circles(PACKAGE) == []


def test_the_circle_check_sees_relative_imports_and_lazy_ones(tmp_path: Path):
    """The check on a planted package: a circle closed by a relative import inside a function
    (as planner.py and direct.py once made one), one through a package's __init__, and none."""
    def plant(files: dict[str, str]) -> Path:
        root = tmp_path / f"pkg{len(list(tmp_path.iterdir()))}"
        for name, text in {"__init__.py": "", **files}.items():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            (root / name).write_text(text)
        return root

    lazy = plant({"a.py": "from . import b\n",
                  "b.py": "def f():\n    from .a import thing\n    return thing\n"})
    assert import_circles(lazy) == [[f"{lazy.name}.a", f"{lazy.name}.b", f"{lazy.name}.a"]]
    deep = plant({"sub/__init__.py": "from .c import x\n", "sub/c.py": "from ..d import y\n",
                  "d.py": "from .sub import x\n"})
    name = deep.name
    assert import_circles(deep) == [[f"{name}.d", f"{name}.sub", f"{name}.sub.c", f"{name}.d"]]
    clean = plant({"a.py": "from . import b\nfrom .b import f\n", "b.py": "import os\n",
                   "sub/__init__.py": "", "sub/c.py": "from .. import a\n"})
    assert import_circles(clean) == []
