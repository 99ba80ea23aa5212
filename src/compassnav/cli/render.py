"""`compassnav sim render`: one raw RGB-D frame and its pose, in the server's wire format.

What a robot sends to ``POST /v1/sessions/{id}/step``: ``rgb.jpg`` (JPEG), ``depth_mm.png``
(16-bit PNG of millimetres, 0 = no return) and ``meta.json`` (``{"pose": [x, y, yaw]}``),
plus ``session.json``, the body of ``POST /v1/sessions`` for the same camera and goal (the
README's curl example reads these files). The frame is rendered at an episode's start, or
at ``--pose`` in that episode's house.
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import typer

from compassnav.cli.common import ConfigOption, OverrideOption, fail, load_sim_config, user_errors

RGB_FILE = "rgb.jpg"
DEPTH_FILE = "depth_mm.png"
META_FILE = "meta.json"
SESSION_FILE = "session.json"
POSE_FIELDS = 3


def parse_pose(text: str) -> tuple[float, float, float]:
    """``"x,y,yaw"`` (metres, radians) -> a finite triple, or a one-line error."""
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != POSE_FIELDS or not all(math.isfinite(v) for v in values):
        fail(f"--pose {text!r}: expected X,Y,YAW (three finite numbers: metres, metres, radians)")
    return values  # type: ignore[return-value]


@user_errors
def render(
    split: str = typer.Option("val", help="scene split: train, val or test"),
    episode: str = typer.Option("0", help="episode index of the split or episode id, as `compassnav decide --episode`"),
    task: str = typer.Option("objectnav", help="objectnav or iin (iin: session.json carries the goal image)"),
    seed: int = typer.Option(0, min=0, help="episode sampling seed"),
    pose: str | None = typer.Option(None, help="X,Y,YAW in the episode's house instead of its start"),
    out: Path = typer.Option(Path("frame"), help="folder for rgb.jpg, depth_mm.png, meta.json, session.json"),  # noqa: B008
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """Render one frame as a robot would send it to `compassnav serve`."""
    from compassnav.serve.images import encode_depth, encode_rgb
    from compassnav.sim.episodes import resolve_episode
    from compassnav.sim.factory import make_simulator
    from compassnav.sim.types import Pose

    if task not in ("objectnav", "iin"):
        fail(f"unknown task {task!r}; expected objectnav or iin")
    at = parse_pose(pose) if pose is not None else None
    sim_config = load_sim_config(config, override)
    sim = make_simulator(sim_config)
    try:
        ep = resolve_episode(sim, split, episode, task, seed, sim_config.episodes)
        sim.reset_to(ep.scene_id, ep.start)
        where = Pose(*at) if at is not None else ep.start
        obs = sim.render_at(where)
        session = {"task": ep.task, "goal": ep.goal_category, "camera": {
            "width": sim.camera.width, "height": sim.camera.image_height,
            "hfov_deg": math.degrees(sim.camera.intrinsics.hfov), "height_m": sim.camera.height,
            "pitch": sim.camera.pitch}}
        if ep.task == "iin" and ep.goal_image_pose is not None:
            from compassnav.decision.goal_view import goal_photo

            photo = goal_photo(sim.render_at(ep.goal_image_pose), sim.camera, sim_config.episodes.goal_image_hfov_deg)
            session["goal_image"] = base64.b64encode(encode_rgb(photo.rgb, "JPEG")).decode("ascii")
    finally:
        sim.close()
    out.mkdir(parents=True, exist_ok=True)
    (out / RGB_FILE).write_bytes(encode_rgb(obs.rgb, "JPEG"))
    (out / DEPTH_FILE).write_bytes(encode_depth(obs.depth))
    (out / META_FILE).write_text(json.dumps({"pose": [round(v, 6) for v in where.to_list()]}) + "\n")
    (out / SESSION_FILE).write_text(json.dumps(session) + "\n")
    typer.echo(f"wrote {RGB_FILE}, {DEPTH_FILE}, {META_FILE}, {SESSION_FILE} of episode {ep.episode_id} to {out}")
