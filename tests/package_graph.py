"""The kit's import graph, read from the source with :mod:`ast` (nothing is imported).

Used by ``tests/test_architecture.py`` (cycles, deferred imports) and
``tests/callgraph.py`` (the package map's diagram).
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "lego_slam"

#: libraries slow to import (over 0.1 s here) or optional: the only ones a function may import late
HEAVY = {
    "open3d",  # optional, over 1 s
    "numba",  # 0.4-0.8 s, the plain ICP loop and the ArUco edge fits only
    "matplotlib",  # over 1 s, needs a backend
    "scipy",  # 0.4-0.6 s
    "cv2",  # 0.2 s
    "rosbags",  # 0.15 s
    "tqdm",  # 0.1 s, progress bars only
    "ipywidgets",  # notebooks only
    "IPython",  # notebooks only
    "gtsam",  # optional, benchmarks only
    "PIL",  # images only
    "fcntl",  # POSIX only
    # the optional ROS 2 extra
    "rclpy",
    "launch",
    "launch_ros",
    "builtin_interfaces",
    "geometry_msgs",
    "nav_msgs",
    "rosgraph_msgs",
    "sensor_msgs",
    "tf2_msgs",
    "tf2_ros",
    "visualization_msgs",
    "std_msgs",
    # the EV3 brick's own libraries
    "ev3dev2",
    "usb",
}


@dataclass(frozen=True)
class Import:
    """One import statement inside the package, resolved to absolute module names."""

    module: str  # the importing module, dotted
    targets: tuple[str, ...]  # the modules it names (lego_slam.* resolved; others as written)
    line: int
    deferred: bool  # inside a function
    type_only: bool  # under ``if TYPE_CHECKING:``


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def package_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _resolve(module: str, is_package: bool, node: ast.ImportFrom, known: set[str]) -> tuple[str, ...]:
    if node.level == 0:
        base = node.module or ""
    else:
        parts = module.split(".")
        if not is_package:
            parts = parts[:-1]
        parts = parts[: len(parts) - (node.level - 1)]
        base = ".".join(parts + ([node.module] if node.module else []))
    targets = []
    for alias in node.names:
        sub = f"{base}.{alias.name}"
        targets.append(sub if sub in known else base)
    return tuple(dict.fromkeys(targets))


def imports(modules: dict[str, Path]) -> Iterator[Import]:
    known = set(modules)
    for name, path in modules.items():
        tree = ast.parse(path.read_text(), str(path))
        is_package = path.name == "__init__.py"

        def visit(
            node: ast.AST, deferred: bool, type_only: bool, name: str = name, is_package: bool = is_package
        ) -> Iterator[Import]:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, ast.Import):
                    yield Import(name, tuple(a.name for a in child.names), child.lineno, deferred, type_only)
                elif isinstance(child, ast.ImportFrom):
                    targets = _resolve(name, is_package, child, known)
                    yield Import(name, targets, child.lineno, deferred, type_only)
                elif isinstance(child, ast.If) and _is_type_checking(child):
                    yield from visit(child, deferred, True)
                elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                    yield from visit(child, True, type_only)
                else:
                    yield from visit(child, deferred, type_only)

        yield from visit(tree, False, False)


def import_graph(modules: dict[str, Path], *, include_deferred: bool = True) -> dict[str, set[str]]:
    """Module → the kit's modules it imports at run time (a package import counts as its ``__init__``)."""
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for imp in imports(modules):
        if imp.type_only or (imp.deferred and not include_deferred):
            continue
        for target in imp.targets:
            if target in modules and target != imp.module:
                graph[imp.module].add(target)
                # importing a.b.c runs a/__init__ and a/b/__init__ first
                parts = target.split(".")
                for k in range(1, len(parts)):
                    parent = ".".join(parts[:k])
                    if parent in modules and parent != imp.module and not imp.module.startswith(parent + "."):
                        graph[imp.module].add(parent)
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10 * len(graph)))
    try:
        for v in sorted(graph):
            if v not in index:
                strong(v)
    finally:
        sys.setrecursionlimit(limit)
    return out


def heavy_modules(modules: dict[str, Path]) -> set[str]:
    """The kit's modules whose import (at module level, transitively) loads a library in :data:`HEAVY`."""
    direct = {m: set() for m in modules}
    for imp in imports(modules):
        if not (imp.deferred or imp.type_only):
            direct[imp.module].update(imp.targets)
    graph = import_graph(modules, include_deferred=False)
    heavy = {m for m, targets in direct.items() if any(t.split(".")[0] in HEAVY for t in targets)}
    changed = True
    while changed:
        changed = False
        for m, deps in graph.items():
            if m not in heavy and deps & heavy:
                heavy.add(m)
                changed = True
    return heavy
