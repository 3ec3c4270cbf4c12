"""One exercise of the course: what it asks, how an answer is checked, and its solution.

An exercise's *checker* takes the student's answer (a function they wrote, a
number, a choice) and returns ``(correct, hint)``; the hint says what is wrong
without giving the answer away.  :func:`lego_slam.course.check` wraps it: an
answer left as ``...`` (or ``None``, or a function whose body is still
``...``) is reported as "not attempted" and never fails a notebook.
"""

from __future__ import annotations

import ast
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["KINDS", "Exercise", "Feedback", "NotAttempted", "attempted", "letter", "letter_hint"]

#: what an exercise asks of the student
KINDS = ("implement", "predict", "find the bug")


class NotAttempted(Exception):
    """Raised by a checker when the answer is still the notebook's placeholder."""


@dataclass(frozen=True)
class Exercise:
    """One exercise.

    Attributes
    ----------
    id : str
        ``"NN.K"``: notebook ``NN``, exercise ``K`` (as headed ``### Exercise K — title`` in the notebook).
    title : str
    kind : {"implement", "predict", "find the bug"}
    checker : callable
        ``checker(answer) -> (correct: bool, hint: str)``; may raise :class:`NotAttempted`.
    solution : object
        An answer the checker accepts (a function, a value).
    wrong : tuple
        Typical wrong answers the checker must reject (the tests check that it does).
    """

    id: str
    title: str
    kind: str
    checker: Callable[[Any], tuple[bool, str]]
    solution: Any
    wrong: tuple = field(default=())

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"exercise {self.id}: kind {self.kind!r} is not one of {KINDS}")


@dataclass(frozen=True)
class Feedback:
    """What :func:`lego_slam.course.check` says about an answer."""

    id: str
    status: str  # "correct", "not yet" or "not attempted"
    message: str

    @property
    def correct(self) -> bool:
        return self.status == "correct"

    def __str__(self) -> str:
        mark = {"correct": "✔", "not yet": "✘", "not attempted": "…"}[self.status]
        return f"{mark} Exercise {self.id}: {self.status}. {self.message}".rstrip()

    def __repr__(self) -> str:
        return str(self)

    def _repr_markdown_(self) -> str:
        mark = {"correct": "✔", "not yet": "✘", "not attempted": "…"}[self.status]
        return f"**{mark} Exercise {self.id}: {self.status}.** {self.message}"


def _is_placeholder_function(fn: Callable) -> bool:
    """A function whose body is only a docstring and ``...`` / ``pass`` / ``raise NotImplementedError``."""
    try:
        source = inspect.getsource(fn)
    except (OSError, TypeError):
        return False
    try:
        tree = ast.parse(inspect.cleandoc("\n" + source) if source[:1].isspace() else source)
    except SyntaxError:
        return False
    defs = [n for n in tree.body if isinstance(n, (ast.FunctionDef, ast.Lambda))]
    if not defs or not isinstance(defs[0], ast.FunctionDef):
        return False
    body = defs[0].body
    if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant):
        if isinstance(body[0].value.value, str):
            body = body[1:]  # the docstring
    for stmt in body:
        if isinstance(stmt, ast.Pass):
            continue
        if (
            isinstance(stmt, ast.Expr)
            and isinstance(stmt.value, ast.Constant)
            and stmt.value.value is Ellipsis
        ):
            continue
        if isinstance(stmt, ast.Raise) and "NotImplementedError" in ast.unparse(stmt):
            continue
        return False
    return True


def attempted(answer: Any) -> bool:
    """False for the placeholders a notebook leaves: ``...``, ``None``, a function with no body yet."""
    if answer is None or answer is Ellipsis:
        return False
    if callable(answer) and not isinstance(answer, type) and inspect.isfunction(answer):
        return not _is_placeholder_function(answer)
    return True


def letter(answer: Any, choices) -> str | None:
    """The choice a predict answer names (``"b"``, ``" B) "`` → ``"B"``), or None when it names none of ``choices``."""
    text = str(answer).strip().upper().rstrip(").:")
    return text if text in choices else None


def letter_hint(choices, answer: Any) -> str:
    """The hint for an answer that is not one of the letters ``choices``."""
    return f"answer with one letter, {', '.join(sorted(choices))}; yours is {answer!r}."
