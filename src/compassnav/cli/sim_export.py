"""`compassnav sim export-scene`: procedural houses out as a habitat-sim scene dataset."""

from __future__ import annotations

from pathlib import Path

import typer

from compassnav.cli.common import ConfigOption, OverrideOption, fail, load_sim_config, user_errors

FURNITURE = ("auto", "catalog", "primitives")


@user_errors
def export_scene(
    split: str = typer.Option("val", help="scene split: train, val or test"),
    scenes: int = typer.Option(1, min=1, help="number of scenes to export"),
    out: Path = typer.Option(..., help="folder to write the scene dataset into (absent or empty)"),
    episodes: int = typer.Option(10, min=0, help="ObjectNav episodes per scene"),
    seed: int = typer.Option(0, min=0, help="episode sampling seed"),
    scene_offset: int = typer.Option(0, min=0, help="first scene of the split"),
    furniture: str = typer.Option("auto", help="auto (catalog models where installed), catalog or primitives"),
    name: str | None = typer.Option(None, help="dataset name: its folder under habitat's data/scene_datasets "
                                    "(default: --out's folder name)"),
    overwrite: bool = typer.Option(False, help="replace a previous export in --out"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """Write procedural houses as a habitat scene dataset in HM3D v0.2's layout: per scene a
    y-up GLB (vertex colours, catalog textures), a semantic GLB and its semantic.txt; a
    scene_dataset_config.json; habitat-lab ObjectNav episodes (split file + content/)."""
    from compassnav.sim.habitat_export import export_scenes
    from compassnav.sim.procedural.scenes import check_split

    if furniture not in FURNITURE:
        fail(f"--furniture {furniture!r}: expected one of {list(FURNITURE)}")
    check_split(split)
    sim_config = load_sim_config(config, [f"house.furniture={furniture}", *override])
    if sim_config.backend != "procedural":
        fail(f"backend {sim_config.backend!r}: export-scene exports the embedded procedural houses only")

    def tell(scene) -> None:
        size = sum(scene.bytes.values()) / 1e6
        typer.echo(f"{scene.scene_id} -> {scene.folder}: {scene.triangles} triangles, {scene.instances} instances, "
                   f"{scene.episodes} episodes, {size:.1f} MB, {scene.seconds:.1f} s")

    report = export_scenes(out, split, scenes, sim_config, episodes_per_scene=episodes, seed=seed,
                           scene_offset=scene_offset, overwrite=overwrite, name=name, progress=tell)
    typer.echo(f"wrote {len(report.scenes)} scenes ({report.total_bytes / 1e6:.1f} MB, {report.seconds:.1f} s) "
               f"to {out}: dataset {report.name!r}")
