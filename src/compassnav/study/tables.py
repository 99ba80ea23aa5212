"""The study's tables, from its results: the paper's ablation layouts plus the offline,
per-certainty, closed-loop and training tables. Every figure is a
:class:`~compassnav.study.stats.Figure` over the row's seeds; a row without results yet
shows ``pending``, a failed one ``failed``.
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from typing import Any

from compassnav.eval.decisions import CERTAINTY_EDGES, certainty_bucket
from compassnav.study.config import StudyConfig
from compassnav.study.plan import build_plan, reward_rows, trained_rows
from compassnav.study.stats import Figure, over_seeds

PENDING, FAILED = "pending", "failed"
ROW_LABELS = {
    "base": "base model (untrained)", "sft": "SFT (action only)", "rft-scratch": "RFT (from scratch)",
    "rft-sft": "RFT (from SFT), gap-aware", "rft-sft-binary": "RFT (from SFT), binary",
    "rft-sft-minmax": "RFT (from SFT), min-max", "random": "random", "forward": "forward (smallest |theta|)",
    "first": "first (always id 1)", "longest": "longest arrow", "oracle": "oracle",
}


@dataclass(frozen=True)
class Table:
    title: str
    header: list[str]
    rows: list[list[str]]
    note: str = ""

    def markdown(self) -> str:
        lines = [f"### {self.title}", "", "| " + " | ".join(self.header) + " |",
                 "|" + "---|" * len(self.header)]
        lines += ["| " + " | ".join(r) + " |" for r in self.rows]
        if self.note:
            lines += ["", self.note]
        return "\n".join(lines) + "\n"

    def html(self) -> str:
        head = "".join(f"<th>{html.escape(h)}</th>" for h in self.header)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in self.rows)
        note = f"<p>{html.escape(self.note)}</p>" if self.note else ""
        return f"<h3>{html.escape(self.title)}</h3><table><tr>{head}</tr>{body}</table>{note}"


def label(row: str) -> str:
    return ROW_LABELS.get(row, row.replace("rft-sft-", "RFT (from SFT), gap-aware "))


class StudyTables:
    """Figures of a study's results, by row."""

    def __init__(self, cfg: StudyConfig, results: dict[str, dict[str, Any]], failures: dict[str, Any]) -> None:
        self.cfg = cfg
        self.results = results
        self.failures = failures
        self.plan = build_plan(cfg)

    def _jobs(self, prefix: str, row: str, stop: str | None = None) -> tuple[list[dict[str, Any]], str | None]:
        """The results of ``row``'s jobs of kind ``prefix`` and, when some are missing, why."""
        names = [j.name for j in self.plan if j.kind == prefix and j.row == row and (stop is None or j.stop == stop)]
        found = [self.results[n] for n in names if n in self.results]
        missing = None if len(found) == len(names) and names else (
            FAILED if any(n in self.failures for n in names) else PENDING)
        return found, missing

    def figure(self, prefix: str, row: str, metric: str, stop: str | None = None,
               bucket: str | None = None) -> Figure | str:
        found, missing = self._jobs(prefix, row, stop)
        if missing is not None or not found:
            return missing or PENDING
        per_seed = [_values(r, prefix, metric, bucket) for r in found]
        fig = over_seeds(per_seed)
        return fig if fig is not None else "n/a"

    def cell(self, prefix: str, row: str, metric: str, stop: str | None = None, bucket: str | None = None,
             digits: int = 3) -> str:
        fig = self.figure(prefix, row, metric, stop, bucket)
        return fig.cell(digits) if isinstance(fig, Figure) else fig

    # -- the tables ------------------------------------------------------------------------
    def offline(self) -> Table:
        rows = [[label(r), self.cell("offline", r, "top1"), self.cell("offline", r, "reward"),
                 self.cell("offline", r, "regret_m", digits=2), self.cell("offline", r, "invalid")]
                for r in [*self.cfg.offline_heuristics, *trained_rows(self.cfg)]]
        return Table("Offline, held-out decisions (val houses)", ["row", "top-1", "mean gap-aware reward",
                     "mean regret (m)", "invalid"], rows,
                     "mean ± std over seeds [95% two-level bootstrap interval]; greedy, unmasked answers")

    def certainty(self) -> Table:
        lo, buckets = 0.0, []
        for hi in (*CERTAINTY_EDGES, 1.0):
            buckets.append(certainty_bucket(lo))
            lo = hi
        rows = [[label(r), *(self.cell("offline", r, "top1", bucket=b) for b in buckets)]
                for r in [*self.cfg.offline_heuristics, *trained_rows(self.cfg)]]
        return Table("Offline top-1 per certainty bucket g_t", ["row", *buckets], rows)

    def ablation_sft(self) -> Table:
        rows = []
        for r in [x for x in ("base", "sft", "rft-scratch", "rft-sft") if x in trained_rows(self.cfg)]:
            rows.append([label(r), *self._online_cells(r, "learned"), *self._online_cells(r, "oracle"),
                         self.cell("offline", r, "top1")])
        return Table("tab:ablation_sft: efficacy of the SFT stage (ObjectNav, val)",
                     ["config", "SR (learned stop)", "SPL (learned stop)", "SR (oracle stop)", "SPL (oracle stop)",
                      "held-out top-1"], rows,
                     "paper (7B, HM3D): base 19.8 / 5.20, SFT action only 17.9 / 5.78, RFT from scratch 23.5 / 6.95, "
                     "RFT from SFT 35.6 / 14.8 (SR / SPL)")

    def ablation_reward(self) -> Table:
        names = {"binary": "Binary", "minmax": "Min-Max", "gap_aware": "Gap-aware (ours)"}
        rows = []
        for row, reward in reward_rows(self.cfg):
            if reward.beta_max is None and reward.tau is None and "rft-sft" in self.cfg.rows:
                rows.append([names[reward.kind], *self._online_cells(row, "learned"),
                             *self._online_cells(row, "oracle"), self.cell("offline", row, "top1"),
                             self.cell("offline", row, "reward")])
        return Table("tab:ablation_reward: the reward function (RFT from the same SFT checkpoints)",
                     ["reward", "SR (learned stop)", "SPL (learned stop)", "SR (oracle stop)", "SPL (oracle stop)",
                      "held-out top-1", "held-out reward"], rows,
                     "paper: Binary 29.5 / 11.1, Min-Max 29.2 / 12.5, Gap-aware 35.6 / 14.8 (SR / SPL)")

    def bonus_temperature(self) -> Table | None:
        rows = [[label(row), *self._online_cells(row, "learned"), self.cell("offline", row, "top1")]
                for row, reward in reward_rows(self.cfg) if reward.beta_max is not None or reward.tau is not None]
        if not rows:
            return None
        return Table("tab:ablation_studies: bonus B and temperature T (gap-aware)",
                     ["row", "SR (learned stop)", "SPL (learned stop)", "held-out top-1"], rows)

    def online(self) -> Table:
        rows = []
        for stop in self.cfg.online.stops:
            for r in [*self.cfg.online.heuristics, *trained_rows(self.cfg)]:
                if stop == "learned" and "sft" not in self.cfg.rows:
                    continue
                rows.append([label(r), stop, *self._online_cells(r, stop),
                             self.cell("online", r, "soft_spl", stop), self._outcomes(r, stop)])
        n = self.cfg.online.episodes
        return Table(f"Closed loop: {n} val episodes per seed x {len(self.cfg.seeds)} seeds = "
                     f"{n * len(self.cfg.seeds)} per row (each seed's episodes the same for every row), at most "
                     f"{self.cfg.online.max_decisions} decisions each",
                     ["policy", "stop", "SR", "SPL", "soft SPL", "outcomes (all seeds)"], rows,
                     "learned stop: each seed's SFT model answers the paper's stop prompt")

    def training(self) -> Table:
        rows = []
        for job in (j for j in self.plan if j.kind == "train"):
            r = self.results.get(job.name)
            if r is None:
                rows.append([job.name, FAILED if job.name in self.failures else PENDING, "", "", ""])
                continue
            steps, runtime = r.get("global_step") or 0, r.get("train_runtime_s") or 0.0
            if r["stage"] == "sft":
                rate = f"{steps * self.cfg.sft.batch_size / runtime:.1f} samples/s" if runtime else ""
                last = r["loss"][-1][1] if r["loss"] else float("nan")
                end = f"loss {last:.3f}"
            else:
                rate = f"{steps / runtime:.2f} steps/s" if runtime else ""
                last = r["reward"][-1][1] if r["reward"] else float("nan")
                end = f"reward {last:.3f}"
            curve = " -> ".join(f"{t:.2f}" for _, t in r["heldout_top1"])
            rows.append([job.name, f"{steps} steps, {r['wall_s']:.0f} s", rate, end, curve])
        return Table("Training runs", ["job", "steps, wall", "throughput", "last logged", "held-out top-1 by checkpoint"],
                     rows, f"held-out top-1 on the first {self.cfg.curves.samples} held-out decisions at step 0 and "
                     "at each saved checkpoint")

    def all(self) -> list[Table]:
        tables = [self.ablation_sft(), self.ablation_reward(), self.bonus_temperature(), self.offline(),
                  self.certainty(), self.online(), self.training()]
        return [t for t in tables if t is not None]

    def _online_cells(self, row: str, stop: str) -> list[str]:
        return [self.cell("online", row, "success", stop), self.cell("online", row, "spl", stop)]

    def _outcomes(self, row: str, stop: str) -> str:
        found, _ = self._jobs("online", row, stop)
        counts: dict[str, int] = {}
        for r in found:
            for o in r["episodes"]["outcome"]:
                counts[o] = counts.get(o, 0) + 1
        return ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1])) or "-"


def _values(result: dict[str, Any], prefix: str, metric: str, bucket: str | None) -> list[float]:
    items = result["decisions"] if prefix == "offline" else result["episodes"]
    values = items[metric]
    if bucket is not None:
        values = [v for v, b in zip(values, items["bucket"], strict=True) if b == bucket]
    return [float(v) for v in values if v is not None]
