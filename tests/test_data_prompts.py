"""The prompt templates are the paper's Appendix tables, word for word."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from compassnav.prompts import raw_template, render_prompt, template_version

PAPER = Path(__file__).resolve().parent / "data" / "paper_prompts.tex"
"""The paper's Appendix prompt tables, shipped with the tests (its header says where
they came from) so this check runs in every clone instead of skipping."""

CAPTIONS = {
    "objectnav": "Prompt for CompassNav in the Object Navigation Task.",
    "stop_objectnav": "Prompt for Stop Agent in the Object Navigation Task.",
    "iin": "Prompt for CompassNav in the Instance Image-goal Navigation Task.",
    "stop_iin": "Prompt for Stop Agent in the Instance Image-goal Navigation Task.",
}


def _latex_words(tex: str) -> list[str]:
    t = tex
    t = t.replace("\\{$num_{actions} - 1$\\}", "\\{num_arrows\\}")
    t = re.sub(r"\\textcolor\[HTML\]\{[0-9A-F]+\}\{\\\{(.*?)\\\}\}", r"{\1}", t)
    t = re.sub(r"\\textcolor\[HTML\]\{[0-9A-F]+\}\{\{(goal\.upper\(\))\}\}", r"{\1}", t)
    t = re.sub(r"\\textcolor\[HTML\]\{[0-9A-F]+\}\{(.*?)\}", r"\1", t)
    t = t.replace("{goal.upper()}", "{goal}").replace("{goal['name']}", "{goal}")
    t = re.sub(r"\\(begin|end)\{[a-z]+\}", " ", t)
    t = re.sub(r"\\\\(\[1ex\])?", " ", t)
    t = t.replace("\\vspace{1em}", " ").replace("\\item", " ")
    return t.split()


def _template_words(text: str) -> list[str]:
    return [w for w in text.split() if not re.fullmatch(r"\d\.|-", w)]


def _paper_table(caption: str) -> tuple[list[str], list[str]]:
    tex = PAPER.read_text()
    start = tex.index(f"\\caption{{{caption}}}")
    body = tex[start : tex.index("\\end{longtable}", start)]
    sys_part = body[body.index("\\textbf{SYSTEM PROMPT:}") + len("\\textbf{SYSTEM PROMPT:}") : body.index("\\textbf{USER PROMPT:}")]
    user_part = body[body.index("\\textbf{USER PROMPT:}") + len("\\textbf{USER PROMPT:}") :]
    return _latex_words(sys_part), _latex_words(user_part)


@pytest.mark.parametrize("task", sorted(CAPTIONS))
def test_templates_match_paper(task: str) -> None:
    want_sys, want_user = _paper_table(CAPTIONS[task])
    system, user = raw_template(task)
    assert _template_words(system) == want_sys
    assert _template_words(user) == want_user


def test_render_fills_goal_and_arrows() -> None:
    p = render_prompt("objectnav", "chair", 5)
    assert "navigate to the nearest CHAIR," in p.user
    assert "Current observation has 4 potential actions" in p.user
    assert "{" not in p.user and "{" not in p.system
    q = render_prompt("iin", "potted_plant", 3)
    assert "(the potted plant) you need to find" in q.user and "has 2 potential actions" in q.user
    s = render_prompt("stop_objectnav", "sofa")
    assert "The target object is: SOFA." in s.system and "{goal}" not in s.user
    assert p.version == q.version == template_version() and "+" in p.version


@pytest.mark.parametrize(
    ("category", "shown"),
    [("potted_plant", "POTTED PLANT"), ("tv_monitor", "TV MONITOR"), ("chair", "CHAIR"), ("sofa", "SOFA")],
)
def test_goal_ids_are_shown_as_words(category: str, shown: str) -> None:
    from compassnav.sim.types import GOAL_CATEGORIES

    assert category in GOAL_CATEGORIES
    p = render_prompt("objectnav", category, 3)
    assert f"navigate to the nearest {shown}," in p.user and "_" not in shown
    assert f"The target object is: {shown}." in render_prompt("stop_objectnav", category).system
    assert f"(the {shown.lower()})" in render_prompt("iin", category, 3).user
    assert p.version.startswith("paper-appendix-v2+")


@pytest.mark.parametrize("args", [("objectnav", "chair", 0), ("nav", "chair", 3), ("iin", "", 3), ("iin", "_", 3), ("iin", "chair", None)])
def test_render_rejects_bad_input(args) -> None:
    with pytest.raises(ValueError):
        render_prompt(*args)
