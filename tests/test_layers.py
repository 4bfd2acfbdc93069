"""The package's layers import only downwards, and no module imports itself back through others.

Every import counts, a function's lazy one and a type-checking one included: a lazy import still
ties the two modules together. The layers, lowest first, are the package docstring's
(``mvvbench/__init__.py``); packages on one layer do not import each other.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import mvvbench

PACKAGE_ROOT = Path(mvvbench.__file__).resolve().parent
LAYERS: tuple[tuple[str, ...], ...] = (
    ("base",),
    ("skeleton",),
    ("capture",),
    ("studio",),
    ("volume",),
    ("evaluation",),
    ("embeddings", "models"),
    ("report",),
    ("estimate",),
    ("experiments",),
    ("cli", "tracking_server"),
)


def _module_files() -> dict[str, Path]:
    modules = {}
    for path in PACKAGE_ROOT.rglob("*.py"):
        parts = ("mvvbench", *path.relative_to(PACKAGE_ROOT).with_suffix("").parts)
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


MODULES = _module_files()


def _imported(module: str, path: Path) -> Iterator[str]:
    """The package modules ``module`` imports (``from pkg import sub`` names ``pkg.sub``, not ``pkg``)."""
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names if alias.name in MODULES)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                source = ".".join([*base, node.module] if node.module else base)
            else:
                source = node.module or ""
            submodules = [f"{source}.{alias.name}" for alias in node.names if f"{source}.{alias.name}" in MODULES]
            yield from submodules
            if len(submodules) < len(node.names) and source in MODULES:
                yield source


IMPORTS: dict[str, set[str]] = {module: set(_imported(module, path)) - {module} for module, path in MODULES.items()}


def _layer_package(module: str) -> str:
    """The package a module belongs to for layering: ``mvvbench`` itself (the version) is base."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "base"


def _layer_of(package: str) -> int:
    for index, layer in enumerate(LAYERS):
        if package in layer:
            return index
    raise AssertionError(f"mvvbench.{package} is on no layer: add it to LAYERS and the package docstring")


def test_every_package_is_on_a_layer() -> None:
    for module in MODULES:
        _layer_of(_layer_package(module))


def test_modules_import_only_their_own_package_or_lower_layers() -> None:
    upward = []
    for module, imported in sorted(IMPORTS.items()):
        package = _layer_package(module)
        for target in sorted(imported):
            target_package = _layer_package(target)
            if target_package != package and _layer_of(target_package) >= _layer_of(package):
                upward.append(f"{module} -> {target}")
    assert not upward, "imports that do not go downwards:\n" + "\n".join(upward)


def _cycles() -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(module: str) -> None:
        index[module] = low[module] = len(index)
        stack.append(module)
        on_stack.add(module)
        for target in IMPORTS[module]:
            if target not in index:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in on_stack:
                low[module] = min(low[module], index[target])
        if low[module] == index[module]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == module:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for module in sorted(MODULES):
        if module not in index:
            visit(module)
    return found


def test_no_module_imports_itself_back_through_others() -> None:
    assert _cycles() == []


def test_the_import_graph_sees_lazy_and_relative_imports() -> None:
    # The checks above are only as good as the graph: a lazy import inside a function is an edge.
    assert "mvvbench.base.tracking_store" in IMPORTS["mvvbench.report.write"]
    assert "mvvbench.capture.reader" in IMPORTS["mvvbench.capture.validation"]
