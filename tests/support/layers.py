"""A static scan of the project's imports (with `ast`) against its layers (DESIGN §12).

schemas < world < bus < services < iqa < benchmarks: a module may import its own layer's modules and lower
layers', never a higher one's; `world` imports no DART, Zenoh or torch; no import cycle between modules; and no
import inside a function whose only reason can be dodging a cycle (hoisting it would close one).
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

PACKAGES = ("schemas", "world", "bus", "services", "iqa", "benchmarks")
RANK = {name: i for i, name in enumerate(PACKAGES)}
WORLD_FORBIDDEN = ("dartpy", "zenoh", "torch")  # the home model stays free of simulator, bus and network


@dataclass(frozen=True)
class Import:
    """One import statement's target, as seen in a module."""

    source: str  # importing module, dotted
    target: str  # imported module, dotted (a project module, or a third-party top-level name)
    line: int
    in_function: bool


@dataclass(frozen=True)
class Violation:
    """A broken layering rule, with where it is."""

    rule: str
    where: str
    detail: str

    def __str__(self) -> str:
        return f"{self.rule}: {self.where}: {self.detail}"


def module_name(root: Path, path: Path) -> str:
    """Dotted module name of a file under the project root (a package's __init__ is the package)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def project_files(root: Path, packages: Iterable[str] = PACKAGES) -> dict[str, Path]:
    """Every Python module of the project's packages, by dotted name."""
    files = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")) if (root / pkg).is_dir() else ():
            files[module_name(root, path)] = path
    return files


def _absolute(source: str, is_package: bool, level: int, module: str | None) -> str:
    """The absolute module a relative `from ... import` names."""
    base = source.split(".") if is_package else source.split(".")[:-1]
    base = base[: len(base) - (level - 1)] if level > 1 else base
    return ".".join([*base, module] if module else base)


def _walk(node: ast.AST, in_function: bool = False) -> Iterator[tuple[ast.AST, bool]]:
    for child in ast.iter_child_nodes(node):
        inside = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
        if isinstance(child, ast.Import | ast.ImportFrom):
            yield child, in_function
        yield from _walk(child, inside)


def imports_of(source: str, path: Path, modules: Iterable[str]) -> list[Import]:
    """The imports of one module: project modules resolved to the module imported, others by top-level name."""
    known = set(modules)
    tree = ast.parse(path.read_text(), filename=str(path))
    is_package = path.name == "__init__.py"
    found = []
    for node, in_function in _walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        else:
            assert isinstance(node, ast.ImportFrom)
            base = _absolute(source, is_package, node.level, node.module) if node.level else (node.module or "")
            # `from pkg import mod` imports the module pkg.mod; `from mod import name` imports mod
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        for target in dict.fromkeys(targets):
            name = target if target.split(".")[0] in RANK else target.split(".")[0]
            found.append(Import(source, name, node.lineno, in_function))
    return found


def scan(root: Path, packages: Iterable[str] = PACKAGES) -> list[Import]:
    """Every import of every module of the project under `root`."""
    files = project_files(root, packages)
    return [imp for name, path in files.items() for imp in imports_of(name, path, files)]


def _layer(module: str) -> str:
    return module.split(".")[0]


def _reaches(graph: dict[str, set[str]], start: str, goal: str) -> bool:
    seen, todo = set(), [start]
    while todo:
        node = todo.pop()
        if node == goal:
            return True
        if node not in seen:
            seen.add(node)
            todo.extend(graph.get(node, ()))
    return False


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected groups of more than one module (or a module importing itself), Tarjan's algorithm."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1 or v in graph.get(v, ()):
                groups.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return groups


def violations(imports: Iterable[Import]) -> list[Violation]:
    """Every broken rule among the imports."""
    imports = list(imports)
    project = [i for i in imports if _layer(i.target) in RANK]
    found = []
    for imp in imports:
        src, dst = _layer(imp.source), _layer(imp.target)
        where = f"{imp.source}:{imp.line}"
        if dst in RANK and RANK[dst] > RANK[src]:
            found.append(Violation("upward import", where, f"{src} imports {imp.target} ({dst} is above it)"))
        if src == "world" and dst in WORLD_FORBIDDEN:
            found.append(Violation("world imports a runtime", where, f"world imports {dst}"))
    top: dict[str, set[str]] = {}
    for imp in project:
        if not imp.in_function and imp.target != imp.source:
            top.setdefault(imp.source, set()).add(imp.target)
    for group in cycles(top):
        found.append(Violation("import cycle", group[0], " -> ".join(group)))
    for imp in project:
        if imp.in_function and imp.target != imp.source and _reaches(top, imp.target, imp.source):
            found.append(Violation("import in a function dodging a cycle", f"{imp.source}:{imp.line}",
                                   f"{imp.target} imports {imp.source} back at its top"))
    return found
