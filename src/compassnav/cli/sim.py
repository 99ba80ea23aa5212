"""`compassnav sim ...`: look at the embedded simulator and write episode sets."""

from __future__ import annotations

from pathlib import Path

import typer

from compassnav.cli.common import ConfigOption, OverrideOption, fail, load_sim_config, user_errors
from compassnav.cli.render import render as render_frame
from compassnav.cli.sim_export import export_scene

app = typer.Typer(no_args_is_help=True, add_completion=False)


@app.command("preview")
@user_errors
def preview(
    split: str = typer.Option("val", help="scene split: train, val or test"),
    seed: int = typer.Option(0, help="scene index within the split"),
    out: Path = typer.Option(Path("preview.png"), help="PNG panel to write"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """One panel: RGB, depth, instance colours and a top-down map of the house."""
    from compassnav.sim.procedural.preview import render_preview

    sim_config = load_sim_config(config, override)  # any backend with houses: procedural or glb
    if sim_config.backend not in ("procedural", "glb"):
        fail(f"backend {sim_config.backend!r}: sim preview draws procedural or glb scenes")
    path = render_preview(split, seed, preview_path(out, split, seed), sim_config)
    typer.echo(f"wrote {path}")


def preview_path(out: Path, split: str, seed: int) -> Path:
    """Where the panel really goes: into ``out`` when it is a directory, with ``.png``
    added when ``out`` has no suffix (matplotlib would add it silently and the message
    would name a file that does not exist)."""
    if out.is_dir():
        return out / f"preview-{split}-{seed}.png"
    return out if out.suffix else out.with_suffix(".png")


@app.command("episodes")
@user_errors
def episodes(
    task: str = typer.Option("objectnav", help="objectnav or iin"),
    split: str = typer.Option("val", help="scene split: train, val or test"),
    count: int = typer.Option(50, min=1, help="number of episodes"),
    seed: int = typer.Option(0, min=0, help="sampling seed"),
    out: Path = typer.Option(Path("episodes.json.gz"), help="habitat-style json.gz to write"),
    per_scene: int | None = typer.Option(None, min=1, help="episodes per scene (default: eval run's "
                                         "episodes_per_scene, so the set is what eval run runs)"),
    scenes: int | None = typer.Option(None, min=1, help="instead of --per-scene: spread the episodes over this "
                                      "many scenes (as many per scene as it takes)"),
    scene_offset: int = typer.Option(0, min=0, help="first scene of the split"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """Sample episodes 0 .. count-1 of the split, numbered as every command numbers them
    (episode u: episode u % k of scene offset + u // k), and write them in habitat's
    ObjectNav json.gz layout. Prints the episode ids and the eval run settings that run
    the same episodes without the file. Any backend (--set sim.backend=glb --set
    sim.scene_dir=DIR samples the scene folders' episodes)."""
    from compassnav.sim.procedural.episode_sets import build_episode_set, per_scene_for

    sim_config = load_sim_config(config, override)
    k = per_scene_for(count, scenes, per_scene)
    if sim_config.backend == "procedural":  # the houses' fast path: no mesh is built
        path, eps = build_episode_set(task, split, count, seed, out, sim_config, per_scene=k, scene_offset=scene_offset)
    else:
        from compassnav.sim.episode_files import save_episodes
        from compassnav.sim.episode_sets import simulator_episode_set
        from compassnav.sim.factory import make_simulator

        sim = make_simulator(sim_config)
        try:
            eps, objects = simulator_episode_set(sim, task, split, count, seed, sim_config.episodes, per_scene=k,
                                                 scene_offset=scene_offset)  # fmt: skip
        finally:
            sim.close()
        path = save_episodes(out, eps, objects)
    typer.echo(f"wrote {len(eps)} {task} episodes to {path}: episodes 0-{len(eps) - 1} of split {split} with "
               f"episodes_per_scene={k} scene_offset={scene_offset} seed={seed}, "
               f"ids {eps[0].episode_id} .. {eps[-1].episode_id}")


app.command("render")(render_frame)
app.command("export-scene")(export_scene)


@user_errors
def list_glb_scenes(
    scene_dir: Path = typer.Option(..., "--scene-dir", help="folder of <split>/<scene folder>/ in HM3D v0.2's layout"),
    quick: bool = typer.Option(False, help="check the files only (no mesh reading, no navigability)"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """List the scenes a glb scene dir holds (sim.backend=glb): what was read (triangles,
    objects, navigable area, goals) and, for each scene that could not be, why."""
    from compassnav.sim.glb.survey import survey

    reports = survey(scene_dir, load_sim_config(config, override), analyse=not quick)
    for r in reports:
        typer.echo(f"{'ok  ' if r.ok else 'FAIL'} {r.scene_id}: {r.detail}")
    bad = sum(not r.ok for r in reports)
    typer.echo(f"{len(reports)} scene(s) found, {len(reports) - bad} readable, {bad} not")


app.command("scenes")(list_glb_scenes)
