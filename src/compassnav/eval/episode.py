"""One evaluation episode, end to end: pick it, run the agent on the shared runner, score it,
write its logs and pictures, and return its result line.

:class:`EpisodeEvaluator` owns a simulator (one per worker process: houses and distance
fields stay cached) and the policy and Stop Agent. Episode ``u`` is a pure function of the
config (``u``-th episode of ``episodes_file``, or episode ``u % k`` sampled in scene
``scene_offset + u // k`` of the split), and so is its result: 1 or N workers, Ray or a
resumed run give the same lines.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from compassnav.decision.goal_view import episode_goal_photo
from compassnav.eval.artifacts import MAP_FILE, VIDEO_FILE, write_gif, write_map
from compassnav.eval.chooser import EvalChooser
from compassnav.eval.config import EvalConfig
from compassnav.eval.logs import STEPS_FILE, StepLog
from compassnav.eval.measures import EvalTally, eval_measures, outcome_label
from compassnav.policy.history import History
from compassnav.policy.spec import POLICY_KINDS, STOP_KINDS, make_policy, make_stop, parse_spec
from compassnav.rollout.oracle_agent import greedy_policy
from compassnav.rollout.runner import EpisodeRunner
from compassnav.sim.assets.credits import scene_models
from compassnav.sim.types import Episode

EPISODES_DIR = "episodes"
CACHE_DIR = "cache"
TIMING_KEYS = ("seconds", "calls")
"""Result keys that describe how a run went, not what it measured (differ between reruns)."""


def episode_dir(index: int) -> str:
    return f"{EPISODES_DIR}/{index:05d}"


class EpisodeEvaluator:
    def __init__(self, cfg: EvalConfig, out: Path) -> None:
        from compassnav.sim.factory import make_simulator  # noqa: PLC0415
        from compassnav.sim.geodesic import DistanceFieldCache  # noqa: PLC0415

        self.cfg, self.out = cfg, Path(out)
        self.sim = make_simulator(cfg.sim)
        self.fields = DistanceFieldCache()
        self.runner = EpisodeRunner(self.sim, cfg.rollout, self.fields)
        self._scene: tuple[str, list[Episode]] | None = None
        self._file: list[Episode] | None = None

    def close(self) -> None:
        self.sim.close()

    # -- which episode ---------------------------------------------------------------------
    def episode(self, index: int) -> Episode:
        cfg = self.cfg
        if cfg.episodes_file:
            if self._file is None:
                from compassnav.sim.episode_files import episodes_for_backend, load_episodes  # noqa: PLC0415

                self._file = episodes_for_backend(load_episodes(cfg.episodes_file), cfg.sim)
                split_scenes = set(self.sim.scenes(cfg.split))
                stray = sorted({e.scene_id for e in self._file} - split_scenes)
                if stray:
                    raise ValueError(f"{cfg.episodes_file}: scene {stray[0]} is not in split {cfg.split!r} "
                                     f"({len(stray)} such scenes): is this another split's episode file?")
            if index >= len(self._file):
                raise ValueError(f"{cfg.episodes_file} has {len(self._file)} episodes; index {index} asked for")
            from compassnav.sim.episode_files import adopt_episode  # noqa: PLC0415

            return adopt_episode(self.sim, self._file[index])
        from compassnav.sim.episodes import episode_address, scene_episodes  # noqa: PLC0415

        # the one addressing of every command (sim.episodes.split_episode), a scene's sample kept
        k = cfg.episodes_per_scene
        scenes = self.sim.scenes(cfg.split)
        pos, j = episode_address(index, k, cfg.scene_offset)
        if pos >= len(scenes):
            raise ValueError(f"episode {index} needs scene {pos} of split {cfg.split!r}, which has {len(scenes)}")
        sid = scenes[pos]
        if self._scene is None or self._scene[0] != sid:
            self._scene = (sid, scene_episodes(self.sim, sid, cfg.task, k, cfg.seed, cfg.sim.episodes, self.fields))
        return self._scene[1][j]

    # -- one run -----------------------------------------------------------------------------
    def run(self, index: int) -> dict[str, Any]:
        cfg, out = self.cfg, self.out
        t0 = time.perf_counter()
        ep = self.episode(index)
        folder = out / episode_dir(index)
        cache = out / CACHE_DIR
        cache.mkdir(parents=True, exist_ok=True)
        policy = make_policy(parse_spec(cfg.policy, POLICY_KINDS), seed=cfg.seed, openai_cfg=cfg.openai,
                             local_cfg=cfg.local, cache_path=cache / f"{index:05d}.policy.jsonl")
        stop = make_stop(parse_spec(cfg.stop, STOP_KINDS), openai_cfg=cfg.openai, local_cfg=cfg.local,
                         cache_path=cache / f"{index:05d}.stop.jsonl", min_goal_pixels=cfg.min_goal_pixels)
        goal_rgb = None
        self.sim.load_scene(ep.scene_id)
        if ep.task == "iin":
            goal_rgb = episode_goal_photo(self.sim, ep, cfg.sim.episodes).rgb
        tally = EvalTally()
        log = StepLog(folder, cfg.artifacts)
        oracle = self.runner.oracle(ep)
        greedy = greedy_policy(self.runner, oracle, cfg.greedy) if policy.name == "oracle" else None
        chooser = EvalChooser(self.sim, ep, oracle, policy, stop, cfg.rules, History(cfg.history), tally, log,
                              goal_rgb, greedy, cfg.rollout.apm,
                              cfg.habitat_success_distance if cfg.scoring == "habitat" else None)
        measures, lenient = eval_measures(tally, cfg.rules.lenient, cfg.scoring, cfg.habitat_success_distance)
        try:
            rollout = self.runner.rollout(ep, chooser, oracle, max_decisions=cfg.rules.max_decisions,
                                          auto_stop=False, measures=measures)
            if lenient is not None:
                lenient.bind(rollout)
            collisions = sum(step.execution.collisions for step in rollout)
        finally:
            chooser.close()
            calls = {"policy": _stats(policy), "stop": _stats(stop)}
            policy.close()
            stop.close()
        m = rollout.measures.values()
        success = bool(m["success"])
        label = outcome_label(rollout.outcome, success)
        log.write()
        files = {"steps": f"{episode_dir(index)}/{STEPS_FILE}"}
        if cfg.artifacts.video and write_gif(log.video, folder / VIDEO_FILE, cfg.artifacts.video_fps):
            files["video"] = f"{episode_dir(index)}/{VIDEO_FILE}"
        if cfg.artifacts.trajectory_map:
            write_map(folder / MAP_FILE, self.sim.navgrid, ep, self.sim.objects, log.records,
                      rollout.pose.to_list(), label)
            files["map"] = f"{episode_dir(index)}/{MAP_FILE}"
        return {
            "index": index, "episode_id": ep.episode_id, "scene_id": ep.scene_id, "task": ep.task,
            "category": ep.goal_category, "geodesic_distance": round(float(ep.geodesic_distance), 4),
            "success": success, "spl": m["spl"], "soft_spl": m["soft_spl"],
            "distance_to_goal": m["distance_to_goal"], "path_length": m["path_length"],
            "decisions": int(m["decisions"]), "primitive_steps": int(m["primitive_steps"]), "steps": int(m["steps"]),
            "invalid": tally.invalid, "invalid_rate": m["invalid_rate"], "stop_calls": int(m["stop_calls"]),
            "stop_yes": tally.stop_yes, "stop_unparsed": tally.stop_unparsed,
            "default_arrow_steps": tally.default_arrow_steps, "collisions": collisions,
            "end": rollout.outcome.value if rollout.outcome else None, "outcome": label,
            "final_pose": [round(v, 4) for v in rollout.pose.to_list()],
            "files": files, "seconds": round(time.perf_counter() - t0, 3), "calls": calls,
            "models": list(scene_models(self.sim, ep.scene_id)),  # the catalog models it showed (credits)
        }


def _stats(agent: Any) -> dict[str, int]:
    gen = getattr(agent, "generator", None)
    return gen.stats() if gen is not None else {}
