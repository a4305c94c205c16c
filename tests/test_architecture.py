"""The package's shape: folders that follow the data flow, imports one way, short functions."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "flypar"
#: The order of the layers, lowest first: a module imports only from its own layer or lower.
LAYERS = (
    ("errors", "validation", "config"),
    ("robot",),
    ("world",),
    ("control",),
    ("engine",),
    ("planning",),
    ("viz",),
    ("sim",),
    ("studies",),
    ("envs",),
    ("cli",),
    ("__init__",),
)
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}
#: The longest body (lines, docstring excluded) a function of flypar may have.
MAX_BODY_LINES = 80


def _modules() -> dict[str, Path]:
    """flypar's modules by dotted name (``flypar.robot.model``; a package by its own name)."""
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The flypar modules ``name`` imports anywhere: at the top, in functions, for type hints."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            targets = [f"{base}.{alias.name}" for alias in node.names] + [base]
        else:
            continue
        for target in targets:
            if target.startswith(f"{PACKAGE.name}._kernel"):
                continue  # the compiled module (flypar/cpp), under everything
            while target and target not in modules:  # a name in a module: the module
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    graph = {name: _imports(name, path, modules) for name, path in modules.items()}
    for name, targets in graph.items():  # a module's packages are imported before it anyway
        parts = name.split(".")
        targets.difference_update(".".join(parts[:k]) for k in range(1, len(parts)))
    return graph


def _layer(module: str) -> str:
    parts = module.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def test_every_module_sits_in_a_layer():
    unknown = sorted({_layer(m) for m in _modules()} - set(RANK) - {"_kernel"})
    assert not unknown, f"modules outside the layers of tests/test_architecture.py: {unknown}"


def test_imports_run_one_way_from_the_errors_up_to_the_cli():
    upward = [
        f"{module} imports {target}"
        for module, targets in _graph().items()
        for target in targets
        if target != "flypar" and RANK[_layer(target)] > RANK[_layer(module)]
    ]
    assert not upward, "imports against the data flow:\n" + "\n".join(sorted(upward))


def test_the_import_graph_has_no_cycle_type_hints_included():
    graph = _graph()
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                return path[path.index(target) :] + [target]
            if target not in state and (cycle := visit(target)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for module in sorted(graph):
        if module not in state and (cycle := visit(module)):
            pytest.fail("an import cycle: " + " → ".join(cycle))


def test_no_function_is_longer_than_80_lines():
    long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            body = node.body
            if isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                body = body[1:]  # the docstring
            if body and body[-1].end_lineno - body[0].lineno + 1 > MAX_BODY_LINES:
                long.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name}")
    assert not long, "functions longer than 80 lines of body: " + ", ".join(long)


def test_the_kernel_mirrors_the_packages_folder_by_folder():
    cpp = PACKAGE / "cpp"
    for source in [*cpp.rglob("*.cpp"), *cpp.rglob("*.hpp")]:
        folder = source.parent.relative_to(cpp)
        if folder.parts:  # each C++ folder is a Python package of flypar
            assert (PACKAGE / folder / "__init__.py").exists(), source
            text = source.read_text()
            assert f"flypar/{folder.as_posix()}/" in text, f"{source} names no Python twin"
