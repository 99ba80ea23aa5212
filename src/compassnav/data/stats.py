"""Dataset statistics of a Compass-Data directory: the paper's Figure 8 (targets per
category) plus what a user needs to judge a generated set before training on it:
steps per trajectory, candidates per step, the certainty histogram, the share of
ambiguous decision points (where backtracking branches), filter counts, SR / SPL of the
generated trajectories. Reads only the light columns (never decodes images).

Samples, trajectories, ambiguous points and single-choice samples are counted by
:class:`~compassnav.data.counts.Tally`, the definition the writer's manifest totals use,
so ``data stats`` and ``manifest.json`` agree on every dataset.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from compassnav.data.counts import ROW_COLUMNS, Tally, Thresholds
from compassnav.data.manifest import DatasetError, read_manifest, read_shard, shard_paths

COLUMNS = sorted({"episode_id", "goal", "task", "num_candidates", *ROW_COLUMNS})


@dataclass
class DatasetStats:
    kind: str
    samples: int
    episodes: int
    trajectories: int
    ambiguous_points: int
    single_choice: int  # samples offering only the turn-around
    samples_per_category: dict[str, int]
    episodes_per_category: dict[str, int]
    steps_per_trajectory: list[int]
    candidates_per_step: dict[int, int]
    certainty: list[float]
    ambiguous_share: float
    branch_share: float
    filters: dict[str, int]
    counts: dict[str, Any]
    thresholds: dict[str, float] = field(default_factory=dict)
    status: str = "complete"  # the manifest's: an in-progress run's statistics are partial
    stop_samples: int = 0  # the Stop Agent's samples in the stop shards (data.stop_samples)
    stop_positives: int = 0  # of which labelled "stop"

    def summary(self) -> dict[str, Any]:
        out = asdict(self)
        out["steps_per_trajectory"] = _describe(self.steps_per_trajectory)
        out["certainty"] = _describe(self.certainty)
        return out


def _describe(values: list[float] | list[int]) -> dict[str, float]:
    if not values:
        return {"n": 0}
    a = np.asarray(values, dtype=np.float64)
    return {
        "n": int(a.size),
        "mean": float(a.mean()),
        "median": float(np.median(a)),
        "min": float(a.min()),
        "max": float(a.max()),
    }


def thresholds(manifest: dict[str, Any]) -> tuple[float, float]:
    """The certainty threshold and distance tolerance the run generated with (its
    manifest's ``config.backtracking``), ``BacktrackConfig``'s defaults where absent."""
    th = Thresholds.of_config(manifest.get("config"))
    return th.certainty_threshold, th.distance_tolerance


def compute_stats(data_dir: str | Path, verify: bool = False) -> DatasetStats:
    """Statistics of ``data_dir``; ``verify`` checks every shard's sha256 first."""
    manifest = read_manifest(data_dir)
    tally = Tally(Thresholds.of_config(manifest.get("config")))
    per_cat: Counter[str] = Counter()
    ep_cat: dict[int, str] = {}
    n_cands: Counter[int] = Counter()
    certs: list[float] = []
    branch_samples = 0
    for p in shard_paths(data_dir, verify=verify):
        for row in read_shard(p, columns=COLUMNS).to_pylist():
            tally.add_row(row)
            per_cat[row["goal"]] += 1
            ep_cat[row["provenance"]["unit"]] = row["goal"]  # the unit is the episode (counts.py)
            n_cands[int(row["num_candidates"])] += 1
            certs.append(float(row["certainty"]))
            branch_samples += row["provenance"]["branch"] != "0"
    stop_labels = [row["label"] for p in shard_paths(data_dir, verify=verify, file_key="stop_file")
                   for row in read_shard(p, columns=["label"]).to_pylist()]
    counted = tally.counts()
    samples = counted.samples
    cert_thr, tol = tally.thresholds.certainty_threshold, tally.thresholds.distance_tolerance
    return DatasetStats(
        kind=manifest["kind"],
        samples=samples,
        episodes=len(ep_cat),
        trajectories=counted.trajectories,
        ambiguous_points=counted.ambiguous_points,
        single_choice=counted.single_choice,
        samples_per_category=dict(sorted(per_cat.items(), key=lambda kv: -kv[1])),
        episodes_per_category=dict(sorted(Counter(ep_cat.values()).items(), key=lambda kv: -kv[1])),
        steps_per_trajectory=sorted(tally.steps.values()),
        candidates_per_step=dict(sorted(n_cands.items())),
        certainty=certs,
        ambiguous_share=counted.ambiguous_points / samples if samples else 0.0,
        branch_share=branch_samples / samples if samples else 0.0,
        filters=dict(manifest.get("filters", {})),
        counts=dict(manifest.get("counts", {})),
        thresholds={"certainty_threshold": cert_thr, "distance_tolerance": tol},
        status=manifest["status"],
        stop_samples=len(stop_labels),
        stop_positives=sum(int(v == 1) for v in stop_labels),
    )


def _plots(st: DatasetStats, out: Path) -> list[str]:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    files = []

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        files.append(name)

    fig, ax = plt.subplots(figsize=(6, 3.5))
    cats = list(st.samples_per_category)
    ax.bar(cats, [st.samples_per_category[c] for c in cats], color="#3b75af")
    for i, c in enumerate(cats):
        ax.text(i, st.samples_per_category[c], f"N={st.samples_per_category[c]}", ha="center", va="bottom", fontsize=8)
    ax.set_title(f"Targets per category ({st.kind.upper()} samples)")
    ax.set_ylabel("samples")
    save(fig, "categories.png")

    fig, ax = plt.subplots(figsize=(6, 3.5))
    if st.steps_per_trajectory:
        ax.hist(st.steps_per_trajectory, bins=min(30, max(1, len(set(st.steps_per_trajectory)))), color="#519e3e")
    ax.set_title("Decision steps per trajectory")
    ax.set_xlabel("steps")
    ax.set_ylabel("trajectories")
    save(fig, "steps_per_trajectory.png")

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ks = list(st.candidates_per_step)
    ax.bar([str(k) for k in ks], [st.candidates_per_step[k] for k in ks], color="#ef8636")
    ax.set_title("Candidates per decision step (incl. turn-around)")
    ax.set_xlabel("candidates")
    ax.set_ylabel("samples")
    save(fig, "candidates_per_step.png")

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.hist(st.certainty, bins=20, range=(0.0, 1.0), color="#8d69b8")
    ax.axvline(st.thresholds.get("certainty_threshold", 0.1), color="k", ls="--", lw=1, label="backtracking threshold")
    ax.set_title(f"Decision certainty g_t (ambiguous share {st.ambiguous_share:.1%})")
    ax.set_xlabel("g_t")
    ax.set_ylabel("samples")
    ax.legend()
    save(fig, "certainty.png")
    return files


def _share(part: int, whole: int) -> float:
    return part / whole if whole else 0.0


def markdown(st: DatasetStats) -> str:
    steps = _describe(st.steps_per_trajectory)
    cert = _describe(st.certainty)
    lines = [
        f"# Compass-Data statistics ({st.kind})",
        "",
        "| measure | value |",
        "|---|---|",
        f"| samples (decision points) | {st.samples} |",
        f"| episodes | {st.episodes} |",
        f"| trajectories (incl. backtracking branches) | {st.trajectories} |",
        f"| samples on branches | {st.branch_share:.1%} |",
        f"| steps per trajectory (mean / median / max) | {steps.get('mean', 0):.1f} / {steps.get('median', 0):.0f} / {steps.get('max', 0):.0f} |",
        f"| certainty g_t (mean / median) | {cert.get('mean', 0):.3f} / {cert.get('median', 0):.3f} |",
        f"| ambiguous points (g_t < {st.thresholds['certainty_threshold']} or ties within {st.thresholds['distance_tolerance']} m) | {st.ambiguous_points} ({st.ambiguous_share:.1%}) |",
        f"| single-choice samples (only the turn-around offered) | {st.single_choice} ({_share(st.single_choice, st.samples):.1%}) |",
        f"| stop samples: stop / continue (dropped negatives) | {st.stop_positives} / {st.stop_samples - st.stop_positives} ({st.counts.get('stop_dropped_negatives', 0)}) |",
        f"| data rollouts' SR / SPL (oracle stop; not a benchmark SR) | {st.counts.get('rollout_sr', 0):.3f} / {st.counts.get('rollout_spl', 0):.3f} |",
        "",
        "| category | samples | episodes |",
        "|---|---|---|",
    ]
    lines += [f"| {c} | {n} | {st.episodes_per_category.get(c, 0)} |" for c, n in st.samples_per_category.items()]
    lines += ["", "| candidates per step | samples |", "|---|---|"]
    lines += [f"| {k} | {n} |" for k, n in st.candidates_per_step.items()]
    lines += ["", "| filter | rejected |", "|---|---|"]
    lines += [f"| {k} | {n} |" for k, n in sorted(st.filters.items())] or ["| (none) | 0 |"]
    return "\n".join(lines) + "\n"


def write_stats(data_dir: str | Path, out: str | Path, verify: bool = True) -> tuple[DatasetStats, list[str]]:
    """Compute the statistics and write ``stats.md``, ``stats.json`` and PNG plots. The
    shards are verified against the manifest unless ``verify`` is False; ``out`` is
    checked before any work."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise DatasetError(f"stats --out {str(out)!r} exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DatasetError(f"cannot create stats --out {str(out)!r}: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK):
        raise DatasetError(f"stats --out {str(out)!r} is not writable")
    st = compute_stats(data_dir, verify=verify)
    files = _plots(st, out)
    (out / "stats.md").write_text(markdown(st))
    (out / "stats.json").write_text(json.dumps(st.summary(), indent=1, default=str))
    return st, files + ["stats.md", "stats.json"]
