"""The README's CPU training recipe as a new user runs it: every path a command reads is one
an earlier command of the recipe wrote (``train plot runs/rft runs/rft-binary`` used to
name a run the recipe never created), and the scores come from a held-out set."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"
READS = ("--data", "--model", "--val-data")


def _recipe() -> list[list[str]]:
    """The commands of section "Training"'s bash block that starts from a clean checkout
    (the one with ``train tiny-model``; continuations joined, comments dropped)."""
    section = README.read_text().split("\n## Training\n", 1)[1].split("\n## ", 1)[0]
    blocks = [b for b in re.findall(r"```bash\n(.*?)```", section, re.S) if "train tiny-model" in b]
    assert len(blocks) == 1
    lines = blocks[0].replace("\\\n", " ").splitlines()
    return [shlex.split(line, comments=True) for line in lines if line.strip() and not line.lstrip().startswith("#")]


def _written_before(path: str, outs: list[str]) -> bool:
    return any(path == o or path.startswith(o + "/") for o in outs)


def test_every_path_the_recipe_reads_was_written_by_an_earlier_command() -> None:
    commands = _recipe()
    assert commands and all(c[0] == "compassnav" for c in commands)
    outs: list[str] = []
    for cmd in commands:
        reads = [cmd[i + 1] for i, a in enumerate(cmd[:-1]) if a in READS]
        if cmd[1:3] == ["train", "plot"]:
            reads += cmd[3:cmd.index("--out")]
        for path in reads:
            assert _written_before(path, outs), f"{' '.join(cmd[:3])} reads {path!r}, which no earlier command writes"
        if "--out" in cmd:
            outs.append(cmd[cmd.index("--out") + 1])
    plot = next(c for c in commands if c[1:3] == ["train", "plot"])
    assert plot[3:5] == ["runs/rft", "runs/rft-binary"]


def test_the_recipe_scores_a_held_out_set_from_val_houses() -> None:
    commands = _recipe()
    gen = {c[c.index("--out") + 1]: c[c.index("--split") + 1] for c in commands if c[1:3] == ["data", "generate"]}
    train_sets = {c[c.index("--data") + 1] for c in commands if c[1:3] in (["train", "sft"], ["train", "rft"])}
    scored = [c[c.index("--data") + 1] for c in commands if c[1:3] == ["train", "evaluate"]]
    assert {gen[d] for d in train_sets} == {"train"}
    assert scored and all(gen[d] == "val" for d in scored)
