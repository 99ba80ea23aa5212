"""What each kind of study job does, with the project's own commands' functions: data
generation (``data generate``), the offline model (``train tiny-model``), SFT / GRPO
(``train sft`` / ``train rft``), the offline decision evaluation (``eval decisions``'s
per-decision scoring) and the closed-loop evaluation (``eval run``).

Every job is deterministic given its config and seed (one torch thread, seeded trainers
and episodes), so a job killed half-way is simply started again from nothing and ends
with the result an uninterrupted run gives. Each returns its result (a small JSON object)
and leaves its artifact (dataset, checkpoint, run directory) under ``OUT/work``.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

from compassnav.study.config import StudyConfig
from compassnav.study.plan import HELDOUT_DATA, TRAIN_DATA, Job
from compassnav.study.store import StudyDir

STOP_SPEC = {"oracle": "oracle"}
"""Online stop kinds that need no model; ``learned`` is ``local:<the seed's SFT model>``."""


def artifact(sd: StudyDir, name: str) -> Path | None:
    """Where a job leaves what later jobs load (None: nothing)."""
    kind, _, rest = name.partition("/")
    if kind == "data":
        return sd.work("data", rest)
    if kind == "model":
        return sd.work("models", rest)
    if kind == "train":
        return sd.work("runs", rest)
    return None


def checkpoint(sd: StudyDir, name: str) -> Path:
    """The model a ``model`` or ``train`` job produced (a train job's merged weights)."""
    path = artifact(sd, name)
    assert path is not None, name
    return path / "merged" if name.startswith("train/") else path


def artifact_ready(sd: StudyDir, name: str) -> bool:
    """Whether a finished job's artifact is still there (another machine's ``results/``
    arrive without ``work/``: then the job is run again to rebuild it)."""
    path = artifact(sd, name)
    if path is None:
        return True
    if name.startswith("data/"):
        return (path / "manifest.json").is_file()
    return (checkpoint(sd, name) / "config.json").is_file()


def run_job(job: Job, cfg: StudyConfig, sd: StudyDir) -> dict[str, Any]:
    from compassnav.train.runs import use_cpu_threads

    use_cpu_threads(1)  # small models run fastest on one thread, and results do not depend on it
    t0 = time.perf_counter()
    runner = {"data": _data, "model": _model, "train": _train, "offline": _offline, "online": _online}[job.kind]
    result = runner(job, cfg, sd)
    return {"job": job.name, "kind": job.kind, "row": job.row, "seed": job.seed,
            "wall_s": round(time.perf_counter() - t0, 2), **result}


# -- data and model --------------------------------------------------------------------------
def _data(job: Job, cfg: StudyConfig, sd: StudyDir) -> dict[str, Any]:
    from compassnav.config import load_config
    from compassnav.data.config import GenDataConfig
    from compassnav.data.generate import generate_dataset
    from compassnav.train.heldout import data_identity

    d = cfg.data
    out = artifact(sd, job.name)
    assert out is not None
    if job.name == TRAIN_DATA:
        split, episodes, seed, per_scene = "train", d.train_episodes, d.train_seed, None
    else:
        split, episodes, seed, per_scene = "val", d.heldout_episodes, d.heldout_seed, d.heldout_episodes_per_scene
    overrides = ["task=objectnav", f"split={split}", f"sim.camera.res_factor={d.res_factor}"]
    if per_scene is not None:
        overrides.append(f"episodes_per_scene={per_scene}")
    gen = load_config(GenDataConfig, None, overrides)
    manifest = generate_dataset(gen, episodes=episodes, seed=seed, out=out, workers=d.workers,
                                resume=(out / "manifest.json").is_file())
    ident = data_identity(out, with_stop=True)
    return {"split": split, "episodes": episodes, "seed": seed, "counts": manifest["counts"],
            "scenes": len(ident.scene_ids), "decisions": ident.samples}


def _model(job: Job, cfg: StudyConfig, sd: StudyDir) -> dict[str, Any]:
    from compassnav.train.tiny import build_tiny_model

    out = artifact(sd, job.name)
    assert out is not None and job.seed is not None
    if out.is_symlink():
        out.unlink()
    shutil.rmtree(out, ignore_errors=True)
    source = None if cfg.model.checkpoint is None else Path(cfg.model.checkpoint)
    if source is not None:  # a pretrained model: every seed starts from it, linked, not copied (GBs)
        from compassnav.models.checkpoint import check_model_dir

        check_model_dir(source)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.symlink_to(source.resolve(), target_is_directory=True)
        return {"checkpoint": str(source), "parameters": _parameters(out)}
    build_tiny_model(out, job.seed, cfg.model.preset)
    return {"preset": cfg.model.preset, "parameters": _parameters(out)}


def _parameters(model_dir: Path) -> int:
    from safetensors import safe_open

    total = 0
    for f in sorted(model_dir.glob("*.safetensors")):
        with safe_open(str(f), "pt") as fh:
            total += sum(_numel(fh.get_slice(key).get_shape()) for key in fh.keys())  # noqa: SIM118
    return total


def _numel(shape: list[int]) -> int:
    n = 1
    for s in shape:
        n *= int(s)
    return n


# -- training --------------------------------------------------------------------------------
def _train(job: Job, cfg: StudyConfig, sd: StudyDir) -> dict[str, Any]:
    from compassnav.config import load_config
    from compassnav.train.config import RFTConfig, SFTConfig
    from compassnav.train.metrics import read_metrics
    from compassnav.train.rft import run_rft
    from compassnav.train.runs import checkpoints
    from compassnav.train.sft import run_sft

    assert job.model_job is not None and job.seed is not None
    run = artifact(sd, job.name)
    assert run is not None
    shutil.rmtree(run, ignore_errors=True)  # no result yet: start over (deterministic, seeded)
    start = checkpoint(sd, job.model_job)
    data = artifact(sd, TRAIN_DATA)
    common = [f"seed={job.seed}", "progress_bar=false", "save_total_limit=null"]
    if job.stage == "sft":
        s = cfg.sft
        every = max(1, s.max_steps // cfg.curves.points)
        sft_cfg = load_config(SFTConfig, None, [
            *common, f"lora.enabled={str(s.lora).lower()}", "target=action-only", f"stop={s.stop}", f"learning_rate={s.learning_rate}",
            f"max_steps={s.max_steps}", f"per_device_train_batch_size={s.batch_size}",
            "gradient_accumulation_steps=1", f"warmup_ratio={s.warmup_ratio}", f"save_steps={every}"])
        summary = run_sft(sft_cfg, data, start, run)
    else:
        r = cfg.rft
        every = max(1, r.max_steps // cfg.curves.points)
        rft_cfg = load_config(RFTConfig, None, [
            *common, f"lora.enabled={str(r.lora).lower()}", *job.reward.overrides(), f"max_steps={r.max_steps}", f"learning_rate={r.learning_rate}",
            f"global_batch_size={r.prompts_per_step}", f"num_generations={r.num_generations}",
            f"per_device_train_batch_size={r.prompts_per_step * r.num_generations}", f"beta={r.beta}",
            f"temperature={r.temperature}", f"max_completion_length={r.max_completion_length}",
            f"save_steps={every}"])
        summary = run_rft(rft_cfg, data, start, run)
    curve = [[0, _top1(start, cfg, sd)]]
    curve += [[int(c.name.rsplit("-", 1)[1]), _top1(c, cfg, sd)] for c in checkpoints(run)]
    shutil.rmtree(run / "checkpoints", ignore_errors=True)  # optimizer states: the curve is scored
    metrics = read_metrics(run)
    return {"stage": job.stage, "start": job.model_job, "reward": job.reward.kind if job.stage == "rft" else None,
            "train_runtime_s": summary.get("train_runtime_s"), "global_step": summary.get("global_step"),
            "rows": summary.get("rows"), "heldout_top1": curve,
            **{key: _series(metrics, key) for key in ("loss", "reward", "kl", "reward_std")}}


def _series(metrics: list[dict[str, Any]], key: str) -> list[list[float]]:
    return [[int(m["step"]), float(m[key])] for m in metrics if isinstance(m.get(key), int | float) and "step" in m]


def _top1(model_dir: Path, cfg: StudyConfig, sd: StudyDir) -> float:
    rows = score_model(model_dir, artifact(sd, HELDOUT_DATA), cfg.answer_tokens, cfg.curves.samples)  # type: ignore[arg-type]
    return sum(r["top1"] for r in rows) / len(rows)


# -- offline decisions -----------------------------------------------------------------------
def score_model(model_dir: Path, data: Path, answer_tokens: int, limit: int | None = None) -> list[dict[str, Any]]:
    """One scored row per held-out decision (``eval decisions``' fields), the model's greedy,
    unmasked answers decoded in batches: an id that is not offered counts as invalid."""
    from itertools import islice

    from compassnav.data.manifest import iter_samples
    from compassnav.eval.decisions import score_sample
    from compassnav.models.checkpoint import load_model
    from compassnav.models.generation import ChatRequest, GenerationConfig, generate_texts
    from compassnav.reward.config import RewardConfig
    from compassnav.reward.scoring import score_batch
    from compassnav.train.datasets import pil_image, prompt_messages

    samples = list(islice(iter_samples(data), limit))
    model, processor = load_model(Path(model_dir))
    model.eval()
    requests = [ChatRequest(prompt_messages(s), [pil_image(s.image)], list(range(len(s.candidates)))) for s in samples]
    texts = generate_texts(model, processor, requests, GenerationConfig(max_new_tokens=answer_tokens, masked=False))
    reward = RewardConfig()
    choices = [b.choice for b in score_batch(texts, [s.distances for s in samples], reward)]
    return [{**score_sample(s, c if c is not None and 0 <= c < len(s.candidates) else None, reward), "response": t}
            for s, c, t in zip(samples, choices, texts, strict=True)]


def _offline(job: Job, cfg: StudyConfig, sd: StudyDir) -> dict[str, Any]:
    from compassnav.data.manifest import iter_samples
    from compassnav.eval.decisions import score_policy, summarize, summarize_by
    from compassnav.policy.spec import POLICY_KINDS, make_policy, parse_spec

    data = artifact(sd, HELDOUT_DATA)
    assert data is not None
    if job.heuristic is not None:
        policy = make_policy(parse_spec(job.heuristic, POLICY_KINDS), seed=job.seed or 0, openai_cfg=None,
                             local_cfg=None, cache_path=sd.work("offline", f"{job.heuristic}-cache.jsonl"))
        try:
            rows = score_policy(policy, iter_samples(data))
        finally:
            policy.close()
    else:
        assert job.model_job is not None
        rows = score_model(checkpoint(sd, job.model_job), data, cfg.answer_tokens)
    keep = ("top1", "reward", "regret_m", "invalid", "bucket", "choice", "optimal_id")
    return {"overall": summarize(rows), "per_certainty": summarize_by(rows, "bucket"),
            "decisions": {k: [r[k] for r in rows] for k in keep}}


# -- closed loop -----------------------------------------------------------------------------
ARTIFACTS_OFF = ["artifacts.frames=false", "artifacts.explored_map=false", "artifacts.video=false",
                 "artifacts.trajectory_map=false"]
"""The study keeps episodes' metrics, not their pictures (``eval report`` needs frames)."""


def _online(job: Job, cfg: StudyConfig, sd: StudyDir) -> dict[str, Any]:
    from compassnav.config import load_config
    from compassnav.eval.config import EvalConfig
    from compassnav.eval.run import run_eval

    policy = job.heuristic or f"local:{checkpoint(sd, job.model_job)}"  # type: ignore[arg-type]
    stop = STOP_SPEC.get(job.stop or "") or f"local:{checkpoint(sd, job.stop_job)}"  # type: ignore[arg-type]
    eval_cfg = load_config(EvalConfig, None, [
        "task=objectnav", "split=val", f"policy={policy}", f"stop={stop}", f"seed={cfg.online.seed + cfg.seeds.index(job.seed)}",
        f"sim.camera.res_factor={cfg.data.res_factor}", f"local.max_new_tokens={cfg.answer_tokens}",
        "local.masked=false", f"rules.max_decisions={cfg.online.max_decisions}", *ARTIFACTS_OFF])
    out = sd.work("online", job.name.removeprefix("online/"))
    shutil.rmtree(out, ignore_errors=True)  # no result yet: evaluate from the first episode
    results = run_eval(eval_cfg, cfg.online.episodes, out, workers=1, progress=False)
    episodes = [json.loads(line) for line in (out / "episodes.jsonl").read_text(encoding="utf-8").splitlines()]
    episodes.sort(key=lambda e: e["index"])
    keep = ("success", "spl", "soft_spl", "outcome", "decisions")
    return {"policy": job.heuristic or job.row, "stop": job.stop, "overall": results["overall"],
            "outcomes": results["outcomes"], "episodes": {k: [e.get(k) for e in episodes] for k in keep}}
