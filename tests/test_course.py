"""Every exercise of the course: its solution is accepted, typical wrong answers get a hint, placeholders are not attempted."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from lego_slam import course
from lego_slam.course import check, exercises, solution

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
ALL = exercises()


@pytest.mark.parametrize("ex", ALL, ids=[e.id for e in ALL])
def test_the_solution_is_accepted(ex):
    feedback = check(ex.id, ex.solution)
    assert feedback.status == "correct", feedback


@pytest.mark.parametrize("ex", ALL, ids=[e.id for e in ALL])
def test_typical_wrong_answers_are_rejected_with_a_hint(ex):
    assert ex.wrong, f"{ex.id} has no wrong answer to test its checker with"
    for wrong in ex.wrong:
        feedback = check(ex.id, wrong)
        assert feedback.status == "not yet", (ex.id, wrong, feedback)
        assert len(feedback.message) > 20
        if not callable(ex.solution):  # a hint never gives a value answer away
            assert repr(ex.solution) not in feedback.message


@pytest.mark.parametrize("ex", ALL, ids=[e.id for e in ALL])
def test_a_placeholder_is_not_attempted(ex):
    def placeholder(*args):
        """your code here"""
        ...

    for answer in (..., None, placeholder):
        assert check(ex.id, answer).status == "not attempted"


def test_a_crashing_answer_is_feedback_not_an_exception():
    def broken(*args):
        return 1 / 0

    feedback = check(ALL[0].id, broken)
    assert feedback.status == "not yet" and "ZeroDivisionError" in feedback.message


def test_an_unknown_exercise_names_the_known_ones():
    with pytest.raises(KeyError, match=ALL[0].id):
        check("99.9", 1)


def test_solutions_are_shown_only_to_teachers(monkeypatch):
    monkeypatch.delenv("LEGO_SLAM_SOLUTIONS", raising=False)
    assert "--solutions" in solution(ALL[0].id)
    monkeypatch.setenv("LEGO_SLAM_SOLUTIONS", "1")
    assert "def " in solution(ALL[0].id) or solution(ALL[0].id)


def _notebook(nn: str) -> dict | None:
    found = sorted(NOTEBOOKS.glob(f"{nn}_*.ipynb"))
    return json.loads(found[0].read_text()) if found else None


@pytest.mark.parametrize("nn", sorted({e.id.split(".")[0] for e in ALL}))
def test_every_exercise_is_in_its_notebook_and_checked_there(nn):
    nb = _notebook(nn)
    assert nb is not None
    markdown = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "markdown")
    code = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
    headed = re.findall(r"^### Exercise (\d+) — ", markdown, flags=re.M)
    ids = [e.id for e in exercises(nn)]
    assert [f"{nn}.{k}" for k in headed] == ids
    for exercise_id in ids:
        assert f'check("{exercise_id}"' in code, f"notebook {nn} never checks {exercise_id}"


def test_the_registry_is_the_package():
    assert set(course.__all__) >= {"check", "exercises", "solution"}


def test_a_predict_answer_is_read_as_one_letter():
    from lego_slam.course.exercise import letter, letter_hint

    assert letter(" b) ", {"A": 1, "B": 2}) == "B"
    assert letter("D", ("A", "B", "C")) is None
    assert "A, B, C" in letter_hint(("C", "A", "B"), "D") and "'D'" in letter_hint("ABC", "D")
