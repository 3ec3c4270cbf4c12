"""The course: exercises in the notebooks, checked by the kit.

In a notebook::

    from lego_slam.course import check

    def compose(a, b):
        ...                       # your code here

    check("01.1", compose)        # ✔ correct, ✘ not yet (with a hint), or … not attempted

* :func:`check` — is an answer right?  A hint when it is not; "not attempted"
  while the answer is still the placeholder, so an unanswered notebook runs.
* :func:`exercises` — every exercise of a notebook (or of the course).
* :func:`solution` — the solution, shown only where a teacher asked for them
  (``./kit lab --solutions``, i.e. ``LEGO_SLAM_SOLUTIONS=1``).

The exercises of notebook ``NN`` live in :mod:`lego_slam.course.nbNN`, each
with its checker, its solution and typical wrong answers; the tests run every
checker against both.
"""

from __future__ import annotations

import importlib
import inspect
import os
import pkgutil
from typing import Any

from .exercise import Exercise, Feedback, NotAttempted, attempted

__all__ = ["Exercise", "Feedback", "check", "exercises", "solution", "solutions_shown"]


def _registry() -> dict[str, Exercise]:
    out: dict[str, Exercise] = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("nb"):
            module = importlib.import_module(f"{__name__}.{info.name}")
            for ex in module.EXERCISES:
                if ex.id in out:
                    raise ValueError(f"exercise {ex.id} is defined twice")
                out[ex.id] = ex
    return out


def exercises(notebook: str | None = None) -> list[Exercise]:
    """Every exercise, or those of notebook ``"NN"``, in order."""
    items = sorted(_registry().values(), key=lambda e: tuple(int(p) for p in e.id.split(".")))
    return [e for e in items if notebook is None or e.id.split(".")[0] == notebook]


def _get(exercise_id: str) -> Exercise:
    reg = _registry()
    if exercise_id not in reg:
        raise KeyError(f"no exercise {exercise_id!r}; there are {', '.join(sorted(reg))}")
    return reg[exercise_id]


def check(exercise_id: str, answer: Any) -> Feedback:
    """Check a student's ``answer`` to exercise ``"NN.K"``; never raises on a wrong answer."""
    ex = _get(exercise_id)
    if not attempted(answer):
        return Feedback(
            ex.id, "not attempted", f"{ex.title}: replace the `...` with your answer, then run the cell."
        )
    try:
        correct, hint = ex.checker(answer)
    except NotAttempted:
        return Feedback(
            ex.id, "not attempted", f"{ex.title}: replace the `...` with your answer, then run the cell."
        )
    except Exception as exc:  # a student's code may fail in any way: say how, do not crash the notebook
        return Feedback(ex.id, "not yet", f"your answer raised {type(exc).__name__}: {exc}")
    return Feedback(
        ex.id, "correct" if correct else "not yet", hint if not correct else (hint or "well done.")
    )


def solutions_shown() -> bool:
    """True where a teacher asked to see the solutions (``LEGO_SLAM_SOLUTIONS=1``, set by ``./kit lab --solutions``)."""
    return os.environ.get("LEGO_SLAM_SOLUTIONS", "") not in ("", "0")


def solution(exercise_id: str) -> str:
    """The solution of ``"NN.K"`` as text (its source for a function), if solutions are shown."""
    ex = _get(exercise_id)
    if not solutions_shown():
        return "Solutions are shown to teachers: start JupyterLab with ./kit lab --solutions."
    if inspect.isfunction(ex.solution):
        return inspect.getsource(ex.solution)
    return repr(ex.solution)
