"""The bench's module import graph, read from the source (nothing is imported), and the shape of
the code: lines per package, the longest functions, import cycles.

    python -m tests.import_graph          # the figures of the code's shape
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("kernel", "friction", "protocols", "drive_emulator", "hil")
"""The bench's top-level packages."""


@dataclass(frozen=True)
class Module:
    """One module of the bench: its dotted name, file and what it imports (absolute names;
    ``module:member`` for ``from module import member``)."""

    name: str
    path: Path
    imports: frozenset[str]

    @property
    def package(self) -> str:
        """Its top-level package."""
        return self.name.split(".")[0]


def _module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _docstrings(tree: ast.Module) -> set[int]:
    """ids of the string constants that are docstrings (module, class, function)."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                found.add(id(body[0].value))
    return found


def _imported(name: str, path: Path, tree: ast.Module, known: frozenset[str]) -> Iterator[str]:
    """Every name imported anywhere in the module (functions and TYPE_CHECKING blocks too):
    ``import a.b`` as ``a.b``, ``from a import b`` as ``a:b``; and, since a module may be
    imported by name at run time (``importlib.import_module``, the lazy CLI's table of
    subcommands), every string constant that is not a docstring and names a module of
    ``known``."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    docstrings = _docstrings(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            if node.value in known and id(node) not in docstrings:
                yield node.value
        elif isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                source = ".".join([*base, *([node.module] if node.module else [])])
            else:
                source = node.module or ""
            yield from (f"{source}:{alias.name}" for alias in node.names)


def modules(root: Path = ROOT) -> dict[str, Module]:
    """Every module of the bench's packages below ``root``, by name."""
    paths = {
        _module_name(path, root): path
        for package in PACKAGES
        for path in sorted((root / package).rglob("*.py"))
    }
    known = frozenset(paths)
    found = {}
    for name, path in paths.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        found[name] = Module(name, path, frozenset(_imported(name, path, tree, known)))
    return found


def graph(mods: dict[str, Module]) -> dict[str, set[str]]:
    """Module -> the bench modules it imports (a name resolves to its longest known prefix)."""
    edges: dict[str, set[str]] = {}
    for name, module in mods.items():
        targets = set()
        for imported in module.imports:
            source, _, member = imported.partition(":")
            if member and f"{source}.{member}" in mods:
                source = f"{source}.{member}"  # from a package import one of its modules
            while source and source not in mods:
                source = source.rpartition(".")[0]
            if source and source != name:
                targets.add(source)
        edges[name] = targets
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles: strongly connected sets of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def longest_functions(mods: dict[str, Module], count: int) -> list[tuple[int, str]]:
    """The ``count`` longest functions and methods: (lines, module.name)."""
    rows = []
    for name, module in mods.items():
        for node in ast.walk(ast.parse(module.path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                assert node.end_lineno is not None
                rows.append((node.end_lineno - node.lineno + 1, f"{name}.{node.name}"))
    return sorted(rows, reverse=True)[:count]


def lines_per_package(mods: dict[str, Module]) -> dict[str, int]:
    """Lines of source per top-level package (``hil`` per sub-package)."""
    lines: dict[str, int] = {}
    for name, module in mods.items():
        parts = name.split(".")
        key = ".".join(parts[:2]) if parts[0] == "hil" and len(parts) > 1 else parts[0]
        lines[key] = lines.get(key, 0) + len(module.path.read_text(encoding="utf-8").splitlines())
    return dict(sorted(lines.items()))


def main() -> None:
    mods = modules()
    for package, count in lines_per_package(mods).items():
        print(f"{package:24s} {count:6d}")
    print(f"{'total':24s} {sum(lines_per_package(mods).values()):6d}")
    print(f"import cycles: {cycles(graph(mods)) or 0}")
    print("longest functions:")
    for length, function in longest_functions(mods, 10):
        print(f"  {length:4d}  {function}")


if __name__ == "__main__":
    main()
