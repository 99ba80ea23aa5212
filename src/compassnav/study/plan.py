"""The study as a list of jobs: what is built, trained and evaluated, and in which order.

A job is one small unit whose result is one small JSON file (``results/<name>.json``), so a
killed study resumes by running only the jobs without a result, and a study directory's
``results/`` can be committed and resumed elsewhere. Jobs name the jobs they need
(:attr:`Job.deps`); the runner starts a job once its dependencies have results.

Row names are those of the report's tables: ``base``, ``sft``, ``rft-scratch``, ``rft-sft``
(the gap-aware reward, the paper's RFT), ``rft-sft-binary``, ``rft-sft-minmax``,
``rft-sft-B0.5`` (a bonus B), ``rft-sft-T0.2`` (a temperature T), and the heuristics.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from compassnav.study.config import PAPER_RFT_REWARD, StudyConfig

JobKind = Literal["data", "model", "train", "offline", "online"]
TRAIN_DATA, HELDOUT_DATA = "data/train", "data/heldout"


@dataclass(frozen=True)
class RewardChoice:
    """The RFT reward of a row: the kind and, for the gap-aware reward, B and T overrides."""

    kind: str = PAPER_RFT_REWARD
    beta_max: float | None = None
    tau: float | None = None

    def overrides(self) -> list[str]:
        out = [f"reward.kind={self.kind}"]
        if self.beta_max is not None:
            out.append(f"reward.beta_max={self.beta_max}")
        if self.tau is not None:
            out.append(f"reward.tau={self.tau}")
        return out


@dataclass(frozen=True)
class Job:
    """One unit of the study. ``row`` and ``seed`` place its result in the tables."""

    name: str
    kind: JobKind
    deps: tuple[str, ...] = ()
    row: str | None = None
    seed: int | None = None
    stage: Literal["sft", "rft"] | None = None
    """train: which trainer."""
    model_job: str | None = None
    """train: the job whose checkpoint it starts from; offline/online: the model evaluated."""
    reward: RewardChoice = field(default_factory=RewardChoice)
    heuristic: str | None = None
    """offline/online: a policy spec that needs no model (random, forward, oracle...)."""
    stop: str | None = None
    """online: ``learned`` or ``oracle``."""
    stop_job: str | None = None
    """online with the learned stop: the SFT job whose model is the Stop Agent."""


def model_job(seed: int) -> str:
    return f"model/base-s{seed}"


def train_job(row: str, seed: int) -> str:
    return f"train/{row}-s{seed}"


def reward_rows(cfg: StudyConfig) -> list[tuple[str, RewardChoice]]:
    """The ``rft-sft`` rows: one per reward kind, then the B and T rows (gap-aware)."""
    rows = [("rft-sft" if kind == PAPER_RFT_REWARD else f"rft-sft-{kind}", RewardChoice(kind))
            for kind in cfg.rewards]
    rows += [(f"rft-sft-B{b:g}", RewardChoice(PAPER_RFT_REWARD, beta_max=b)) for b in cfg.bonus]
    rows += [(f"rft-sft-T{t:g}", RewardChoice(PAPER_RFT_REWARD, tau=t)) for t in cfg.temperatures]
    return rows


def trained_rows(cfg: StudyConfig) -> list[str]:
    """Every model row in table order: base, sft, rft-scratch, then the rft-sft rows."""
    out = [r for r in ("base", "sft", "rft-scratch") if r in cfg.rows]
    if "rft-sft" in cfg.rows:
        out += [name for name, _ in reward_rows(cfg)]
    return out


def _model_of(row: str, seed: int) -> str:
    return model_job(seed) if row == "base" else train_job(row, seed)


def build_plan(cfg: StudyConfig) -> list[Job]:
    """All jobs of ``cfg``, each after its dependencies."""
    jobs = [Job(TRAIN_DATA, "data"), Job(HELDOUT_DATA, "data")]
    first_reward = RewardChoice(cfg.rewards[0])
    learned_stop = "sft" in cfg.rows
    for seed in cfg.seeds:
        jobs.append(Job(model_job(seed), "model", seed=seed))
        base = model_job(seed)
        if "sft" in cfg.rows:
            jobs.append(Job(train_job("sft", seed), "train", (TRAIN_DATA, HELDOUT_DATA, base), "sft", seed,
                            stage="sft", model_job=base))
        if "rft-scratch" in cfg.rows:
            jobs.append(Job(train_job("rft-scratch", seed), "train", (TRAIN_DATA, HELDOUT_DATA, base), "rft-scratch",
                            seed, stage="rft", model_job=base, reward=first_reward))
        if "rft-sft" in cfg.rows:
            sft = train_job("sft", seed)
            for row, reward in reward_rows(cfg):
                jobs.append(Job(train_job(row, seed), "train", (TRAIN_DATA, HELDOUT_DATA, sft), row, seed,
                                stage="rft", model_job=sft, reward=reward))
    for row in trained_rows(cfg):
        for seed in cfg.seeds:
            model = _model_of(row, seed)
            jobs.append(Job(f"offline/{row}-s{seed}", "offline", (HELDOUT_DATA, model), row, seed, model_job=model))
    for h in cfg.offline_heuristics:
        for seed in (cfg.seeds if h == "random" else cfg.seeds[:1]):  # only random depends on a seed
            jobs.append(Job(f"offline/{h}-s{seed}", "offline", (HELDOUT_DATA,), h, seed, heuristic=h))
    for stop in cfg.online.stops:
        if stop == "learned" and not learned_stop:
            continue
        for row in trained_rows(cfg):
            for seed in cfg.seeds:
                jobs.append(_online(row, seed, stop, model=_model_of(row, seed)))
        for h in cfg.online.heuristics:
            for seed in cfg.seeds:  # each seed's episodes (and, with the learned stop, its Stop Agent)
                jobs.append(_online(h, seed, stop, heuristic=h))
    return jobs


def _online(row: str, seed: int, stop: str, *, model: str | None = None, heuristic: str | None = None) -> Job:
    stop_job = train_job("sft", seed) if stop == "learned" else None
    deps = tuple(d for d in (model, stop_job) if d is not None)
    return Job(f"online/{row}-s{seed}-{stop}", "online", deps, row, seed, model_job=model, heuristic=heuristic,
               stop=stop, stop_job=stop_job)
