"""The course at a glance: per notebook, its exercises, their checker tests, words of prose and CPU seconds.

Run: ``./kit bench -k notebooks`` (or ``pytest -s tests/benchmarks/bench_notebooks.py``).
Each notebook is executed as CI executes it (a fresh kernel, no outputs kept);
its CPU time is that of the executing process and of the kernel it starts
(``RUSAGE_CHILDREN``), so it counts both cores.  Goal: every notebook under
30 s of CPU.  The table is printed in markdown.
"""

from __future__ import annotations

import json
import re
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
LIMIT_CPU_S = 30.0


def prose_words(nb: dict) -> int:
    """Words of markdown (LaTeX and code spans counted as words, as a reader meets them)."""
    return sum(len("".join(c["source"]).split()) for c in nb["cells"] if c["cell_type"] == "markdown")


def exercise_headings(nb: dict) -> int:
    """Markdown headings ``### Exercise K — title``."""
    text = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "markdown")
    return len(re.findall(r"^### Exercise \d+", text, flags=re.M))


def checker_tests() -> dict[str, int]:
    """Collected tests that run an exercise's checker, by notebook number ``"NN"``."""
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-o", "addopts=", "tests/test_course.py"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    counts: dict[str, int] = {}
    for nn in re.findall(r"\[(\d\d)\.\d+\]", out):
        counts[nn] = counts.get(nn, 0) + 1
    return counts


def cpu_seconds(path: Path) -> float:
    """User + system CPU of executing ``path`` in a fresh kernel (the executor and the kernel)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(
            [sys.executable, "-m", "jupyter", "nbconvert", "--to", "notebook", "--execute"]
            + ["--output-dir", tmp, "--ExecutePreprocessor.timeout=600", str(path)],
            cwd=path.parent,
            capture_output=True,
            check=True,
        )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def test_course_table():
    tests = checker_tests()
    rows, slow = [], []
    for path in NOTEBOOKS:
        nb = json.loads(path.read_text())
        nn = path.name[:2]
        cpu = cpu_seconds(path)
        rows.append((path.name, exercise_headings(nb), tests.get(nn, 0), prose_words(nb), cpu))
        if cpu > LIMIT_CPU_S:
            slow.append(f"{path.name}: {cpu:.1f} s")
    print("\n| notebook | exercises | checker tests | words of prose | CPU s |")
    print("|---|---:|---:|---:|---:|")
    for name, ex, t, words, cpu in rows:
        print(f"| {name} | {ex} | {t} | {words} | {cpu:.1f} |")
    total = sum(r[1] for r in rows)
    print(
        f"| **all** | **{total}** | **{sum(r[2] for r in rows)}** | {sum(r[3] for r in rows)} | {sum(r[4] for r in rows):.0f} |"
    )
    assert not slow, f"notebooks over {LIMIT_CPU_S:.0f} s of CPU: {slow}"
