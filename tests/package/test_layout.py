"""The package's layout follows docs/architecture.md: layers import only the
layers above them, the import graph has no circles, the root holds only
packages, and the moved modules still answer to their old names."""

from __future__ import annotations

import ast
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import rubbersheet

PACKAGE = Path(rubbersheet.__file__).parent

# Layer of each top-level subpackage (docs/architecture.md); a module may import
# its own layer and those with a smaller number. The root's __init__ is layer 0.
LAYERS = {"physics": 1, "engine": 2, "spacetime": 3, "analysis": 4, "io": 5,
          "experiments": 6, "plot": 6, "sweep": 6, "report": 6, "validation": 6, "api": 6,
          "cli": 7, "__main__": 8}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports(path: Path, top_level_only: bool):
    """The rubbersheet modules one file imports (``from . import x`` counts x if it is a module)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else ast.walk(tree)
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("rubbersheet"))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("rubbersheet"):
                continue
            for alias in node.names:
                candidate = f"{target}.{alias.name}"
                found.add(candidate if candidate in ALL_MODULES else target)
    found.discard(name)
    return found


ALL_FILES = sorted(PACKAGE.rglob("*.py"))
ALL_MODULES = {module_name(p) for p in ALL_FILES}


def layer(module: str) -> int:
    parts = module.split(".")
    return 0 if len(parts) == 1 else LAYERS[parts[1]]


def test_root_holds_only_packages():
    loose = sorted(p.name for p in PACKAGE.glob("*.py") if p.name not in ("__init__.py", "__main__.py"))
    assert loose == []
    assert set(LAYERS) - {"__main__"} == {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}


@pytest.mark.parametrize("path", ALL_FILES, ids=lambda p: module_name(p))
def test_no_module_imports_a_layer_below_its_own(path):
    name = module_name(path)
    if name == "rubbersheet":
        return  # the root re-exports the API's names (lazily) and maps the moved names
    upward = sorted(m for m in imports(path, top_level_only=False) if layer(m) > layer(name))
    assert upward == [], f"{name} (layer {layer(name)}) imports {upward}"


def test_import_graph_has_no_circles():
    graph = {module_name(p): imports(p, top_level_only=False) for p in ALL_FILES}
    # a package's __init__ runs before its submodules: an edge to the parent is not a circle
    for name, targets in graph.items():
        targets -= {p for p in targets if name.startswith(p + ".")}
    state: dict[str, int] = {}

    def visit(node, trail):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                pytest.fail("import circle: " + " -> ".join(trail[trail.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt, trail + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])


MAX_FUNCTION_LINES = 80  # docs/architecture.md, Conventions


def test_no_function_is_longer_than_80_lines():
    long = []
    for path in ALL_FILES:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{module_name(path)}.{node.name}: {lines} lines")
    assert long == []

def test_command_modules_do_not_import_the_app():
    for path in (PACKAGE / "cli").glob("*.py"):
        if path.name != "__init__.py":
            assert "rubbersheet.cli" not in imports(path, top_level_only=False), path.name


@pytest.mark.parametrize("old, new, attribute", [("rubbersheet.fem", "rubbersheet.physics.fem", "solve"),
                                                  ("rubbersheet.runner", "rubbersheet.experiments.runner",
                                                   "run_scenario"),
                                                  ("rubbersheet.spacetime.figures", "rubbersheet.plot.spacetime",
                                                   "potential_figure")])
def test_moved_modules_answer_to_their_old_names(old, new, attribute):
    code = (f"import warnings, importlib; warnings.simplefilter('error')\n"
            f"try:\n    importlib.import_module({old!r})\nexcept DeprecationWarning as w:\n    print(w)\n"
            f"warnings.simplefilter('ignore'); a = importlib.import_module({old!r}); "
            f"b = importlib.import_module({new!r}); print(getattr(a, {attribute!r}) is getattr(b, {attribute!r}))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert f"moved to {new}" in result.stdout
    assert result.stdout.strip().endswith("True")


def test_python_dash_m_is_the_command():
    by_module = subprocess.run([sys.executable, "-m", "rubbersheet", "cite"], capture_output=True, text=True)
    assert by_module.returncode == 0
    assert "Field-mediated locomotor dynamics" in by_module.stdout


def test_the_installed_command_runs_the_same_main_as_python_m():
    """The console script and ``python -m rubbersheet`` both call ``cli.main``
    (the figure worker's early start, the exit without a last collection)."""
    from importlib.metadata import entry_points

    from rubbersheet import cli

    (script,) = [e for e in entry_points(group="console_scripts") if e.name == "rubbersheet"]
    assert script.load() is cli.main
    tree = ast.parse((PACKAGE / "__main__.py").read_text())
    calls = [node.func.id for node in ast.walk(tree) if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)]
    assert calls == ["main"]
