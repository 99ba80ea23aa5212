"""One success test and one averaging for the whole package: ``within_success_distance``
is strict (the paper's "within 1 m", habitat-lab's ``<``), ``mean_measures`` is what SR /
SPL are everywhere, and no module re-codes the comparison against ``success_distance``."""

from __future__ import annotations

import ast
from pathlib import Path

import compassnav
from compassnav.data.units import aggregate
from compassnav.eval.results import summarize
from compassnav.rollout.measures import mean_measures, within_success_distance

PACKAGE = Path(compassnav.__file__).parent
HOME = "rollout/measures.py"
KNOWN_ELSEWHERE = {
    # below rollout (sim cannot import it): the episode sampler's vectorised complement,
    # "a start must not already be a success", over a batch of candidate starts
    "sim/episodes.py",
}


def test_success_is_strictly_below_the_success_distance() -> None:
    assert within_success_distance(0.999, 1.0) and not within_success_distance(1.0, 1.0)
    assert not within_success_distance(float("inf"), 1.0) and not within_success_distance(float("nan"), 1.0)
    assert within_success_distance(0.2, 0.25) is True


def test_mean_measures_is_sr_and_spl_for_eval_and_data_alike() -> None:
    rows = [{"success": True, "spl": 0.5}, {"success": False, "spl": 0.0}, {"success": True, "spl": 0.9},
            {"success": True, "spl": 1.0}]
    assert mean_measures(rows, ("success", "spl")) == {"success": 0.75, "spl": 0.6}
    assert mean_measures([], ("success", "spl")) == {"success": 0.0, "spl": 0.0}
    eval_rows = [{**r, "soft_spl": r["spl"], "distance_to_goal": 1.0, "path_length": 2.0, "decisions": 2,
                  "primitive_steps": 9, "invalid": 1, "stop_calls": 3} for r in rows]
    s = summarize(eval_rows)
    assert (s["sr"], s["spl"], s["invalid_rate"], s["episodes"]) == (0.75, 0.6, 0.5, 4)
    stats = [{**r, "branches_run": 0, "branches_succeeded": 0, "primitive_steps": 1, "filtered": {}} for r in rows]
    stats.append({"success": True, "spl": 1.0, "error": "boom", "filtered": {}})  # failed units do not count
    counts, _ = aggregate(stats)
    assert (counts["rollout_sr"], counts["rollout_spl"]) == (0.75, 0.6)


def _success_comparisons(path: Path, root: Path = PACKAGE) -> list[str]:
    """Comparisons of a non-constant against something named ``*success_distance`` (a
    check of the setting itself, against a constant, is not a success test)."""
    hits = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if not isinstance(node, ast.Compare):
            continue
        operands = [node.left, *node.comparators]
        named = [o for o in operands if ast.unparse(o).endswith("success_distance")]
        if named and any(not isinstance(o, ast.Constant) for o in operands if o not in named):
            hits.append(f"{path.relative_to(root)}:{node.lineno}: {ast.unparse(node)}")
    return hits


def test_the_scan_sees_a_recoded_success_test(tmp_path: Path) -> None:
    src = tmp_path / "m.py"
    src.write_text("def f(d, sim, cfg):\n    ok = cfg.success_distance > 0.0\n"
                   "    return ok and d.goal < sim.success_distance\n")
    assert [h.split(": ", 1)[1] for h in _success_comparisons(src, tmp_path)] == ["d.goal < sim.success_distance"]


def test_no_module_recodes_the_success_test() -> None:
    hits = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel != HOME and (found := _success_comparisons(path)):
            hits[rel] = found
    assert sorted(hits) == sorted(KNOWN_ELSEWHERE), hits
