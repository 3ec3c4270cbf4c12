"""The package's shape, checked from its source: layout, import graph, parameter counts, docstrings.

These tests read ``lego_slam/`` with :mod:`ast` (nothing is imported), so they
describe the code a reader opens, not what happens to be loaded at run time.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from package_graph import HEAVY, PACKAGE, find_cycles, heavy_modules, import_graph, imports, package_modules

#: the algorithm packages whose functions a student reads
ALGORITHM_PACKAGES = ("odometry", "icp", "grid", "posegraph", "aruco", "marker_slam")
MAX_PARAMETERS = 6


def test_top_level_holds_only_subpackages():
    loose = sorted(p.name for p in PACKAGE.glob("*.py") if p.name not in {"__init__.py", "__main__.py"})
    assert loose == []
    for sub in PACKAGE.iterdir():
        if sub.is_dir() and sub.name != "__pycache__" and any(sub.rglob("*.py")):
            assert (sub / "__init__.py").exists(), f"{sub.name} has modules but no __init__.py"


def test_import_graph_has_no_cycles():
    cycles = find_cycles(import_graph(package_modules()))
    assert cycles == [], "import cycles:\n" + "\n".join(" ↔ ".join(c) for c in cycles)


def test_function_level_imports_only_defer_heavy_or_optional_libraries():
    modules = package_modules()
    heavy = heavy_modules(modules)
    bad = []
    for imp in imports(modules):
        if not imp.deferred:
            continue
        for target in imp.targets:
            # importing a.b.c runs a/b/__init__ first: the target is as heavy as its packages
            parts = target.split(".")
            loaded = {".".join(parts[:k]) for k in range(2, len(parts) + 1)}
            loaded = {m for m in loaded if not imp.module.startswith(m + ".")}
            if parts[0] in HEAVY or loaded & heavy:
                continue
            bad.append(f"{modules[imp.module].relative_to(PACKAGE.parent)}:{imp.line} imports {target}")
    assert bad == [], "function-level imports of light modules (import them at the top):\n" + "\n".join(bad)


def test_every_deferred_import_says_why():
    """A function-level import has a comment on its line or the line above saying what it defers."""
    modules = package_modules()
    missing = []
    for imp in imports(modules):
        if not imp.deferred:
            continue
        lines = modules[imp.module].read_text().splitlines()
        here = lines[imp.line - 1]
        above = lines[imp.line - 2] if imp.line >= 2 else ""
        if "#" not in here and not above.strip().startswith("#"):
            missing.append(f"{modules[imp.module].relative_to(PACKAGE.parent)}:{imp.line}")
    assert missing == [], "deferred imports without a comment:\n" + "\n".join(missing)


def _parameter_count(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    a = fn.args
    names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
    if names and names[0] in {"self", "cls"}:
        names = names[1:]
    return len(names) + (a.vararg is not None) + (a.kwarg is not None)


def long_signatures(packages: tuple[str, ...] = ALGORITHM_PACKAGES) -> list[tuple[str, int]]:
    out = []
    for pkg in packages:
        for path in sorted((PACKAGE / pkg).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    n = _parameter_count(node)
                    if n > MAX_PARAMETERS:
                        out.append((f"{path.relative_to(PACKAGE.parent)}:{node.lineno} {node.name}", n))
    return out


def test_algorithm_functions_take_at_most_six_parameters():
    long = long_signatures()
    assert long == [], "\n".join(f"{where} takes {n}" for where, n in long)


#: a measured result in prose: a ratio, a rate, a score, a time per call, a result on a named recording
_MEASURED = re.compile(
    "|".join(
        [
            r"\bmeasured\s+(?:on|against|at|with)\b.*[0-9]|[0-9].*\bmeasured\s+on\b",
            r"[0-9][0-9.,]*\s*(?:×|x)\s*(?:faster|slower|more|fewer|less|real[- ]?time|better|worse)\b",
            r"\b(?:faster|slower|better|worse)\s+than\b.*[0-9]",
            r"[0-9][0-9.,]*\s*(?:scans|frames|poses|images|messages|samples)/s\b",
            r"\b(?:ATE|RMSE?|precision|recall|scores?|accuracy)\b[^.;]{0,25}?\b[0-9]+\.[0-9]+",
            r"\bRPE\b[^.;]{0,25}?:\s*[0-9]",
            r"[0-9]+(?:\.[0-9]+)?\s*(?:ms|µs|us|s)\s+(?:of\s+)?(?:CPU|per\b|a\s+(?:scan|frame|call))",
            r"\bon\s+``?(?:ACES|aces|Intel|intel|room_loop|room_spin|exp1|FR079|fr079|CSAIL|csail)\b.*[0-9]",
            r"(?:ACES|Intel|room_loop|room_spin|exp1\.dat|FR079|CSAIL)``?[^.;]{0,30}\b[0-9]+(?:\.[0-9]+)?"
            r"\s*(?:cm|mm|m\b|°|%|s\b)",
            r"\b[0-9]+(?:\.[0-9]+)?\s*%\s+of\s+(?:the\s+)?"
            r"(?:ranges|pairs|points|beams|scans|frames|readings|markers|distance|its)",
            r"\babout\s+[0-9][0-9.,]*\s*(?:ms|µs|us|s|×|x)\b",
            r"->\s*[0-9]+(?:\.[0-9]+)?\s*(?:cm|mm|m\b|°|%)",
        ]
    )
)


def _docstring_and_comment_lines(path: Path) -> Iterator[tuple[int, str]]:
    source = path.read_text()
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=False)
            if doc and node.body and isinstance(node.body[0], ast.Expr):
                start = node.body[0].lineno
                for k, line in enumerate(doc.splitlines()):
                    yield start + k, line
    for k, line in enumerate(source.splitlines(), 1):
        if "#" in line:
            comment = line[line.index("#") :]
            yield k, comment


def measured_lines() -> list[str]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for line_no, text in _docstring_and_comment_lines(path):
            if ">>>" in text or "..." in text[:8]:
                continue
            if _MEASURED.search(text):
                out.append(f"{path.relative_to(PACKAGE.parent)}:{line_no}: {text.strip()}")
    return out


def test_docstrings_state_what_not_how_well():
    """Measured results live in docs/benchmarks, not in docstrings or comments."""
    lines = measured_lines()
    assert lines == [], "\n".join(lines)


@pytest.mark.parametrize(
    "sample",
    [
        "lidar: ATE 1.2 cm, against 2.7 cm with the lidar odometry as front end.",
        "# fast path: straight from the bytes (about 3x faster than deserialising)",
        "About 25 ms of CPU per 640×480 frame",
        "and a 17-keyframe submap.  On ACES it scores 0.081 m with the relations",
        "#: Measured on ``room_loop`` against the ground truth: 0.3 mm and 0.2° per 3 cm step",
    ],
)
def test_the_measurement_detector_sees_a_measurement(sample):
    assert _MEASURED.search(sample)


@pytest.mark.parametrize(
    "sample",
    [
        "points : (N, 2) float, metres, laser frame",
        "Default: the report's 20 × 20 m at 5 cm centred on the origin.",
        "The 95 % point of χ² with 3 degrees of freedom",
        "RPE over 1 m, drift after aligning the first poses",
    ],
)
def test_the_measurement_detector_passes_a_description(sample):
    assert not _MEASURED.search(sample)


#: names every module of a kind defines by convention (a command's hooks, a launch file's entry point)
CONVENTIONAL = {"add_arguments", "run", "main", "generate_launch_description"}


def test_one_name_per_concept():
    """No two modules define a public function or class of the same name (re-exports aside)."""
    where: dict[str, list[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not node.name.startswith("_"):
                where.setdefault(node.name, []).append(str(path.relative_to(PACKAGE.parent)))
    twice = {name: paths for name, paths in where.items() if len(paths) > 1 and name not in CONVENTIONAL}
    assert twice == {}


def test_settings_are_frozen_dataclasses():
    """Every ``…Config`` / ``…Params`` class is a frozen dataclass."""
    loose = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ClassDef) and node.name.endswith(("Config", "Params", "Options")):
                frozen = any(
                    isinstance(d, ast.Call)
                    and getattr(d.func, "id", "") == "dataclass"
                    and any(k.arg == "frozen" and getattr(k.value, "value", False) for k in d.keywords)
                    for d in node.decorator_list
                )
                if not frozen or node.name.endswith("Options"):
                    loose.append(f"{path.relative_to(PACKAGE.parent)}: {node.name}")
    assert loose == []
