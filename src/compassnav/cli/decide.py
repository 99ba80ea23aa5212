"""`compassnav decide`: the oracle-greedy agent's decisions, as images and JSON."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from compassnav.cli.common import ConfigOption, OverrideOption, fail, load_sim_config, user_errors


def _round(v: float | None, nd: int = 4) -> float | None:
    return None if v is None else round(float(v), nd)


def _pixel(cid: int, pixels: dict, turn_around: tuple[int, int], offset: int) -> list[int] | None:
    """``[u, v]`` of candidate ``cid``'s numbered disc in the saved image (the view moved by
    ``offset`` px in an IIN composite); None: not drawn."""
    uv = turn_around if cid == 0 else (pixels[cid].label if cid in pixels else None)
    return None if uv is None else [int(uv[0]) + offset, int(uv[1]) + offset]


@user_errors
def decide(
    split: str = typer.Option("val", help="scene split: train, val or test"),
    episode: str = typer.Option("0", help="episode index of the split, numbered as eval run numbers them "
                                "(u: episode u % k of scene u // k, k its default episodes_per_scene), or an episode id "
                                "(SCENE:TASK:SEED:INDEX, as eval run's episodes.jsonl names it; it carries its own task and seed)"),
    steps: int = typer.Option(20, min=1, help="decisions to run (stops earlier on success or at 500 primitive steps)"),
    out: Path = typer.Option("out/decide", help="folder for the per-step overlay images"),  # noqa: B008
    json_out: bool = typer.Option(False, "--json", help="print one JSON object per step"),
    seed: int = typer.Option(0, min=0, help="episode sampling seed"),
    task: str = typer.Option("objectnav", help="objectnav or iin (iin writes the view | goal-image composite)"),
    episodes_file: Path | None = typer.Option(  # noqa: B008
        None, "--episodes-file", help="habitat-style json.gz episodes (ObjectNav, or habitat-lab's InstanceImageNav): "
        "--episode is then an index in the file (eval run's numbering; digits are always an index) or one of its "
        "non-numeric episode ids; --task and --seed are unused"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """Run the oracle-greedy agent (always the candidate nearest to the goal) and dump
    each decision: overlay image with the chosen arrow highlighted, and JSON. A step
    where the agent escaped a dead end (a move that is none of the arrows) has
    ``chosen_id`` -1 and its ``escape`` (r, theta) in the JSON; its image carries an
    "ESCAPE" caption and, when in view, a green arrow. The agent moves with the simulator's
    settings (``-s agent.turn_deg=15`` turns in 15-degree steps, in the prediction too)."""
    import numpy as np
    from PIL import Image

    from compassnav.decision.goal_view import episode_goal_photo
    from compassnav.decision.overlay import (
        compose_iin,
        draw_candidates,
        draw_escape,
        escape_caption,
        iin_border,
        project_candidates,
        turn_around_anchor,
    )
    from compassnav.rollout import OracleAgentConfig, oracle_greedy
    from compassnav.sim.episodes import resolve_episode
    from compassnav.sim.factory import make_simulator
    from compassnav.sim.geodesic import DistanceFieldCache

    if task not in ("objectnav", "iin"):
        fail(f"unknown task {task!r}; expected objectnav or iin")
    sim_config = load_sim_config(config, override)
    sim = make_simulator(sim_config)
    cache = DistanceFieldCache()
    try:
        if episodes_file is not None:
            from compassnav.sim.episode_files import file_episode

            ep = file_episode(sim, sim_config, episodes_file, episode)  # a bad file or index: one line
        else:
            ep = resolve_episode(sim, split, episode, task, seed, sim_config.episodes, cache)  # bad index: one line
        goal_img = None
        if ep.task == "iin" and ep.goal_image_pose is not None:
            goal_img = episode_goal_photo(sim, ep, sim_config.episodes).rgb
        out.mkdir(parents=True, exist_ok=True)
        n = 0
        turn_around = turn_around_anchor(sim.camera.width, sim.camera.image_height)
        offset = iin_border(sim.camera.image_height) if goal_img is not None else 0
        for rec in oracle_greedy(sim, ep, OracleAgentConfig(), cache, max_decisions=steps):
            view, choice = rec.view, rec.choice
            img = draw_candidates(view.observation.rgb, view.candidates, sim.camera, choice.candidate_id)
            pixels = project_candidates(view.candidates, sim.camera)
            escape = choice.action if choice.escape else None
            if escape is not None:
                draw_escape(img, escape, rec.pose, sim.camera)
            if goal_img is not None:
                img = compose_iin(img, goal_img)
            path = out / f"step_{view.step:03d}.png"
            Image.fromarray(np.ascontiguousarray(img)).save(path)
            n += 1
            if json_out:
                obj = {
                    "step": view.step,
                    "episode_id": ep.episode_id,
                    "scene_id": ep.scene_id,
                    "goal": ep.goal_category,
                    "pose": [round(v, 4) for v in rec.pose.to_list()],
                    "candidates": [
                        {
                            "id": c.id,
                            "r": round(c.r, 4),
                            "theta": round(c.theta, 4),
                            "landing": [round(c.landing[0], 4), round(c.landing[1], 4)],
                            "explored": c.explored,
                            "distance": _round(d),
                            "reached_distance": _round(e),
                            "pixel": _pixel(c.id, pixels, turn_around, offset),
                        }
                        for c, d, e in zip(view.candidates, view.distances, choice.reached or [], strict=True)
                    ],
                    "optimal_id": view.optimal_id,
                    "chosen_id": choice.candidate_id,
                    "escape": None if escape is None else {
                        "r": round(escape.r, 4), "theta": round(escape.theta, 4),
                        "caption": escape_caption(escape.r, escape.theta),
                    },
                    "primitives": [p.name for p in rec.execution.primitives],
                    "collisions": rec.execution.collisions,
                    "image": str(path),
                    "image_size": [int(img.shape[1]), int(img.shape[0])],
                }
                typer.echo(json.dumps(obj))
        if not json_out:
            typer.echo(f"wrote {n} decision images of episode {ep.episode_id} to {out}")
    finally:
        sim.close()
