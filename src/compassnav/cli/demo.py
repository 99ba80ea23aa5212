"""`compassnav demo`: the main job on the embedded default, end to end, in a few minutes.

It previews a house, draws a few oracle-greedy decisions (the arrows the policy chooses
among, the chosen one highlighted), generates a small Compass-Data-RFT set for ObjectNav and for
Instance-Image-Goal navigation (dense candidate distances, backtracking branches),
exports it to the authors' public schema and to EasyR1, writes its statistics and the
reward analysis, evaluates the oracle, random and forward policies on val episodes (with
the HTML report), trains the tiny offline model SFT then RFT on the ObjectNav set (train
houses) and compares base / SFT / RFT offline on a held-out ObjectNav set generated from
val houses (the table names it: "held-out: N decisions from 2 val scenes"), and prints
where everything is. Rerunning resumes
finished work. Frames are the authors' view (profile ``compassnav``) at 1920x1080 divided
by ``DEMO_RES_FACTOR``, to keep the demo within a few minutes on a laptop CPU. Houses are
furnished from the Sweet Home 3D catalog where it is installed (``DEMO_FURNITURE``, issue
19), else from the procedural primitives; the demo says which (``-s
sim.house.furniture=primitives`` picks the primitives).
"""

from __future__ import annotations

from pathlib import Path

import typer

from compassnav.cli.common import ConfigOption, OverrideOption, user_errors

DEMO_OBJECTNAV_EPISODES = 16
DEMO_IIN_EPISODES = 4
DEMO_HELDOUT_EPISODES = 8
DEMO_HELDOUT_SCENES = 2
"""The held-out set the training is scored on: 8 ObjectNav episodes in 2 val houses (~25
decisions, ~10 s on two cores); no house of it is a training house."""
DEMO_WORKERS = 2
DEMO_PREVIEW_SCENE = 3  # val scene shown in the preview panel
DEMO_DECISIONS = 8  # oracle-greedy decisions drawn to show the decision space
SIM_SECTION = "sim."  # GenDataConfig overrides of the simulator, which decide takes bare
DEMO_EXPORTS = ("compassnav-public", "easyr1")
DEMO_RES_FACTOR = 4
"""The demo's frames: the authors' 1920x1080 view divided by this (480x270); ``-s
sim.camera.res_factor=1`` gives the full resolution."""
STEPS = 9
DEMO_FURNITURE = "auto"
"""``sim.house.furniture`` of the demo (preview, decisions, data, evaluation): the catalog
where installed (Debian ``sweethome3d-furniture``), else the primitives. The library default
stays ``primitives``."""


def _generate(task: str, episodes: int, out: Path, workers: int, config: Path | None, overrides: list[str],
              split: str = "train") -> dict:
    from compassnav.config import load_config
    from compassnav.data.config import GenDataConfig
    from compassnav.data.generate import generate_dataset

    cfg = load_config(GenDataConfig, config, [f"sim.camera.res_factor={DEMO_RES_FACTOR}", *overrides,
                                              f"task={task}", f"split={split}"])
    resume = (out / "manifest.json").exists()
    return generate_dataset(cfg, episodes=episodes, seed=0, out=out, workers=workers, resume=resume)


def _quick_study(out: Path, workers: int, console) -> Path:
    """The learning study's quick preset (``compassnav study run --preset quick``); a failed
    job fails the demo."""
    from compassnav.study import preset_config, run_study, write_report

    console.print(f"[bold]9/{STEPS}[/] the learning study, quick preset: every table of the paper's training "
                  "ablations in minutes (docs/study.md has the full study)")
    cfg = preset_config("quick")
    outcome = run_study(cfg, out, workers=workers, echo=lambda line: None, helper_output=False)
    if not outcome.ok:
        raise RuntimeError(f"the quick study has failed jobs: {', '.join(outcome.failed) or outcome.blocked[0]} "
                           f"(logs under {out / 'logs'})")
    return write_report(out, cfg)


@user_errors
def demo(
    out: Path = typer.Option(Path("out/demo"), "--out", help="directory for everything the demo writes"),
    episodes: int = typer.Option(DEMO_OBJECTNAV_EPISODES, "--episodes", min=1, help="ObjectNav episodes to generate"),
    workers: int = typer.Option(DEMO_WORKERS, "--workers", min=1, help="worker processes"),
    study: bool = typer.Option(True, "--study/--no-study", help="end with the learning study's quick preset"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """Preview a house, show oracle-greedy decisions, generate Compass-Data (ObjectNav + IIN),
    export it, analyse it, evaluate, train, and run the learning study's quick preset."""
    from rich.console import Console
    from rich.table import Table

    from compassnav.cli.decide import decide
    from compassnav.cli.reward import analyze
    from compassnav.config import load_config
    from compassnav.data.exports import export
    from compassnav.data.stats import write_stats
    from compassnav.eval.demo import run_eval_demo
    from compassnav.sim.assets.source import asset_source_record, describe_source
    from compassnav.sim.config import SimConfig
    from compassnav.sim.procedural.preview import render_preview
    from compassnav.train.demo import format_table, run_training_demo

    console = Console()
    out.mkdir(parents=True, exist_ok=True)
    override = [f"{SIM_SECTION}house.furniture={DEMO_FURNITURE}", *override]  # the user's --set wins
    sim_overrides = [o.removeprefix(SIM_SECTION) for o in override if o.startswith(SIM_SECTION)]
    sim_cfg = load_config(SimConfig, None, sim_overrides)
    furnished = f"{describe_source(asset_source_record(sim_cfg.house.furniture, sim_cfg.house.model_triangles))} (furniture={sim_cfg.house.furniture})"
    console.print(f"houses furnished from {furnished}")
    console.print(f"[bold]1/{STEPS}[/] simulator preview of a val house")
    preview = render_preview("val", DEMO_PREVIEW_SCENE, out / "preview.png",
                             config=SimConfig(house=sim_cfg.house))
    console.print(f"[bold]2/{STEPS}[/] the decision space: oracle-greedy decisions on a val episode")
    sim_overrides = [f"camera.res_factor={DEMO_RES_FACTOR}", *sim_overrides]
    decide(split="val", episode=0, steps=DEMO_DECISIONS, out=out / "decide", json_out=False, seed=0,
           task="objectnav", episodes_file=None, config=None, override=sim_overrides)
    console.print(f"[bold]3/{STEPS}[/] Compass-Data-RFT, ObjectNav (train houses)")
    objnav = _generate("objectnav", episodes, out / "rft-objectnav", workers, config, override)
    console.print(f"[bold]4/{STEPS}[/] Compass-Data-RFT, Instance-Image-Goal (train houses); "
                  "a held-out ObjectNav set (val houses) to score the training on")
    iin = _generate("iin", max(1, episodes // 2), out / "rft-iin", workers, config, override)
    per_scene = f"episodes_per_scene={-(-DEMO_HELDOUT_EPISODES // DEMO_HELDOUT_SCENES)}"
    heldout = _generate("objectnav", DEMO_HELDOUT_EPISODES, out / "heldout-objectnav", workers, config,
                        [*override, per_scene], split="val")
    console.print(f"[bold]5/{STEPS}[/] exports and dataset statistics")
    for fmt in DEMO_EXPORTS:
        export(out / "rft-objectnav", fmt, out / "export" / fmt, overwrite=True)
    write_stats(out / "rft-objectnav", out / "stats")
    console.print(f"[bold]6/{STEPS}[/] gap-aware reward analysis (paper Figures 4 and 6)")
    analyze(out=out / "reward", config=None, override=[])
    console.print(f"[bold]7/{STEPS}[/] evaluation: oracle, random and forward policies on val (oracle stop)")
    evaluation = run_eval_demo(out / "eval", overrides=[f"sim.house.furniture={sim_cfg.house.furniture}"])
    console.print(f"[bold]8/{STEPS}[/] training: tiny model SFT (action-only) then GRPO, compared offline "
                  "on the held-out set (val houses)")
    training = run_training_demo(out / "rft-objectnav", out / "train", heldout=out / "heldout-objectnav")

    study_report = _quick_study(out / "study", workers, console) if study else None

    table = Table(title="compassnav demo")
    table.add_column("what")
    table.add_column("result")
    table.add_row("house preview", str(preview))
    table.add_row("decisions (arrows + chosen action)", str(out / "decide"))
    for name, manifest, path in (("ObjectNav RFT", objnav, "rft-objectnav"), ("IIN RFT", iin, "rft-iin"),
                                 ("ObjectNav held-out (val houses)", heldout, "heldout-objectnav")):
        counts = manifest["counts"]
        table.add_row(
            name,
            f"{counts['samples']} samples, {counts['trajectories']} trajectories "
            f"({counts['branches_run']} backtracking branches), oracle-rollout SR {counts['rollout_sr']:.0%} -> {out / path}",
        )
    table.add_row("exports", ", ".join(str(out / "export" / f) for f in DEMO_EXPORTS))
    table.add_row("statistics", str(out / "stats"))
    table.add_row("reward analysis", str(out / "reward"))
    for policy, r in evaluation.items():
        table.add_row(f"eval: {policy} + oracle stop",
                      f"SR {r['sr']:.0%}, SPL {r['spl']:.2f} over {r['episodes']} val episodes -> {r['report']}")
    table.add_row(f"training (tiny model, offline decisions, {training['scored']['set']})", format_table(training))
    if study_report is not None:
        table.add_row("learning study (quick preset: every table, figures of a few steps)", str(study_report))
    table.add_row("houses", f"furnished from {furnished}")
    table.add_row("frames", f"profile compassnav, 1920x1080 / res_factor {DEMO_RES_FACTOR}")
    console.print(table)
