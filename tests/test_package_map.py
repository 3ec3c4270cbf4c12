"""``lego_slam/README.md``, the package map, agrees with the package."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from callgraph import README, readme_diagram

PACKAGE = README.parent
ROOT = PACKAGE.parent


def _links(text: str) -> list[str]:
    return [t for t in re.findall(r"\]\(([^)#\s]+)\)", text) if "://" not in t]


def test_every_link_of_the_map_resolves():
    text = README.read_text()
    links = _links(text)
    assert len(links) > 30
    missing = [t for t in links if not (PACKAGE / t).exists()]
    assert missing == []


def test_every_subpackage_is_on_the_map():
    text = README.read_text()
    subpackages = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists())
    absent = [name for name in subpackages if f"[`{name}`]({name}/)" not in text]
    assert absent == []


def test_the_top_readme_links_the_map():
    assert "(lego_slam/README.md)" in (ROOT / "README.md").read_text()


def test_the_stage_table_names_every_numbered_notebook_but_the_setup():
    text = README.read_text()
    notebooks = sorted(p.name for p in (ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    absent = [n for n in notebooks if not n.startswith("00_") and f"notebooks/{n}" not in text]
    assert absent == []


@pytest.mark.slow
def test_the_diagram_is_what_lego_slam_slam_calls():
    """The README's diagram equals a fresh trace (refresh with ``python tests/callgraph.py --write``)."""
    diagram = readme_diagram(README.read_text())
    # a fresh interpreter: what was imported before must not change the trace
    script = Path(__file__).with_name("callgraph.py")
    fresh = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, check=True, timeout=300
    )
    traced = fresh.stdout[fresh.stdout.index("```mermaid") :].strip()
    assert diagram == traced, "run: python tests/callgraph.py --write"
    modules = set(re.findall(r'\["([\w.]+)"\]', diagram))
    assert {"pipeline", "core", "slam", "optimize"} <= modules


def test_the_diagram_names_only_modules_that_exist():
    diagram = readme_diagram(README.read_text())
    nodes = re.findall(r"^\s+(\w+)\[", diagram, flags=re.M)
    assert nodes
    for node in nodes:
        package, _, module = node.partition("_")
        candidates = [PACKAGE / package / f"{module}.py", PACKAGE / package / module / "__init__.py"]
        assert any(c.exists() for c in candidates), node
