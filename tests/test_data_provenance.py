"""Reproducibility you can check: the manifest records what produced the bytes (renderer,
driver, library versions, font), resume refuses a different producer, timing stays out of
the compared part, and pinned digests catch an unintended change in the data."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from compassnav.data import GENERATOR_VERSION
from compassnav.data.provenance import PACKAGES, environment, house_digest, overlay_font
from compassnav.data.writer import (
    RUN_KEYS,
    DatasetWriter,
    OutputDirError,
    manifest_digest,
    read_manifest,
)
from compassnav.sim.procedural.renderer import make_renderer, probe_render_info, render_info
from test_data_fixtures import make_unit

SMALL = ["sim.camera.res_factor=12", "split=val", "units_per_shard=2"]
PINNED_EPISODES = 2  # the fixed run: SMALL, 2 episodes, seed 0 -> one shard
PINNED_SEED = 0
PINNED_SCENE = ("val", 0)

PINNED: dict[str, dict] = {
    # generator version -> the house digest of PINNED_SCENE (default SimConfig) and, per
    # renderer, the sha256 of the fixed run's first shard. Re-pin by copying the values
    # a failing test prints.
    "compassnav-gendata/0.6": {  # catalog houses: a front door and windows in the outer walls, the models'
        # closed pieces culled (the pinned default houses are primitives: their house digest is 0.5's)
        "house": "458e0ffbe87da5b0ab5bd55b73829cf72af07eb86770c4c8058e09ea8451cab5",
        "shard": {
            "gl": "438bf5ddca9a19f90facff652731e7eef109905b64b0d10918ce7fede2ee3039",
            "ray": "d931303834e26467e9ce4a5047c49597a6818a868ffdca071159a384ecaf3f64",
        },
    },
    "compassnav-gendata/0.5": {  # primitives block the projection of their geometry (not their boxes), pieces
        # block sight where their geometry is, view points from the geometry's box on a world lattice
        "house": "458e0ffbe87da5b0ab5bd55b73829cf72af07eb86770c4c8058e09ea8451cab5",
        "shard": {
            "gl": "3856111e810430ee689610030ea322a06669233cb5a771b60c28c22d1b47a6b6",
            "ray": "ab4ec89921c0722dc89cde35bedf7e672a71140c3f82a24c38c1472d2faa3317",
        },
    },
    "compassnav-gendata/0.4": {  # gl draws material by material (rare 1-level colour roundings differ from 0.3)
        # and culls back faces (1e-6 of the pixels differ, where primitives interpenetrate)
        "house": "3c38fc2a69fc2699f20b99ac6c2ff26b1535984c56b74581c32aaddf8513b0d9",
        "shard": {
            "gl": "895359e1983b2a8084b3af4686f398235907156c4edeee24740294e51bccda82",
            "ray": "74dfcfc2478de25881e35df5bc12b1925a5021c138eca979490f80b28b83fe8b",
        },
    },
    "compassnav-gendata/0.3": {  # the authors' view by default, exact labels, each state once, default arrows
        "house": "3c38fc2a69fc2699f20b99ac6c2ff26b1535984c56b74581c32aaddf8513b0d9",
        "shard": {
            "gl": "a9f6540b508520019bbbebbee2dc57297f59c0624da95ad1a6e0a330e3ee3b78",
            "ray": "eb7d3127bce82dac906711af272ec22df4563084601d280b077d2ff91012493a",
        },
    },
    "compassnav-gendata/0.2": {
        "house": "28097cf437a67161b4411e64f750ea459c00cbadee7eb6d66538435c24b67cca",
        "shard": {
            "gl": "37df6a794d378e4be9d6ab98f1c6b0174fd4738d5013254d5af9820339361ff0",
            "ray": "02aa1d1c95349ec4141afe62a6be51d6e9cd4e666f800844b25f57600b9db236",
        },
    },
}


def _generate(out: Path) -> dict:
    from compassnav.config import load_config
    from compassnav.data.config import GenDataConfig
    from compassnav.data.generate import generate_dataset

    cfg = load_config(GenDataConfig, None, SMALL)
    render = probe_render_info(cfg.sim.renderer)  # what the CLI should pass (the lead: sim.render_info())
    return generate_dataset(cfg, episodes=PINNED_EPISODES, seed=PINNED_SEED, out=out, render=render)


@pytest.fixture(scope="module")
def fixed_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("pinned") / "rft"
    return out, _generate(out)


def _pins() -> dict:
    if GENERATOR_VERSION not in PINNED:
        pytest.fail(f"no pinned digests for generator version {GENERATOR_VERSION!r}: add PINNED[{GENERATOR_VERSION!r}] "
                    "(the other digest tests print the values)")
    return PINNED[GENERATOR_VERSION]


# ---------------------------------------------------------------- what is recorded
def test_renderers_report_their_name_and_driver() -> None:
    from compassnav.sim.mesh import SceneMesh
    from compassnav.sim.types import Camera, CameraIntrinsics

    camera = Camera(CameraIntrinsics(16, 12, 1.2), 1.0)
    for backend in ("auto", "ray"):
        r = make_renderer(SceneMesh.empty(), camera, backend)
        try:
            info = render_info(r)
        finally:
            r.close()
        assert info["name"] in ("gl", "ray") and info["driver"]
        assert info == probe_render_info(backend)  # the probe makes make_renderer's choice
    assert probe_render_info("ray")["name"] == "ray" and "embree" in probe_render_info("ray")["driver"]


def test_environment_is_strict_json_with_versions_and_the_font() -> None:
    env = environment({"name": "ray", "driver": "embree 4"})
    assert json.loads(json.dumps(env, allow_nan=False)) == env
    assert env["render"] == {"name": "ray", "driver": "embree 4"}
    assert set(env["packages"]) == set(PACKAGES) and env["packages"]["numpy"]
    font = overlay_font()
    assert env["overlay_font"] == font and font["file"]
    if font["sha256"] is not None:
        assert len(font["sha256"]) == 64 and font["file"].endswith(".ttf")


def test_manifest_records_the_renderer_used_and_keeps_timing_apart(fixed_run: tuple[Path, dict], tmp_path: Path) -> None:
    out, manifest = fixed_run
    assert read_manifest(out) == manifest
    render = manifest["environment"]["render"]
    assert render["name"] in ("gl", "ray") and render["driver"]  # never "auto"
    assert manifest["environment"]["asset_source"] == {"kind": "primitives"}  # sim.house.furniture's default
    run = manifest["last_run"]
    assert {"hostname", "started_utc", "finished_utc", "seconds", "workers", "units_run"} <= set(run)
    assert run["seconds"] >= 0 and run["units_run"] == PINNED_EPISODES
    again = _generate(tmp_path / "again")  # same data, another session: only the run block differs
    assert again["shards"] == manifest["shards"]
    assert manifest_digest(again) == manifest_digest(manifest)
    assert manifest_digest({**manifest, "seed": 1}) != manifest_digest(manifest)
    assert {k: v for k, v in again.items() if k not in RUN_KEYS} == {k: v for k, v in manifest.items() if k not in RUN_KEYS}


# ---------------------------------------------------------------- what resume compares
def _partial(out: Path, **kw) -> None:
    w = DatasetWriter(out, num_units=4, seed=0, config={"a": 1}, units_per_shard=2, **kw)
    w.add(make_unit(0))
    w.add(make_unit(1))  # one shard written, run "interrupted"


def _edit_manifest(out: Path, **changes) -> None:
    path = out / "manifest.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), **changes}))


def test_resume_refuses_another_generator_version(tmp_path: Path) -> None:
    _partial(tmp_path)
    _edit_manifest(tmp_path, generator_version="compassnav-gendata/0.1")
    with pytest.raises(OutputDirError) as err:
        DatasetWriter(tmp_path, num_units=4, seed=0, config={"a": 1}, units_per_shard=2, resume=True)
    msg = str(err.value)
    assert "compassnav-gendata/0.1" in msg and GENERATOR_VERSION in msg and "\n" not in msg


def test_resume_compares_the_environment_and_ignores_the_run_block(tmp_path: Path) -> None:
    gl = environment({"name": "gl", "driver": "llvmpipe"})
    _partial(tmp_path, environment=gl)
    _edit_manifest(tmp_path, last_run={"hostname": "elsewhere", "seconds": 1e6})
    w = DatasetWriter(tmp_path, num_units=4, seed=0, config={"a": 1}, units_per_shard=2, resume=True, environment=gl)
    assert w.pending_units() == [2, 3]
    with pytest.raises(OutputDirError, match=r"environment\.render\.name differs .*\"gl\" vs \"ray\""):
        DatasetWriter(tmp_path, num_units=4, seed=0, config={"a": 1}, units_per_shard=2, resume=True,
                      environment=environment({"name": "ray", "driver": "embree"}))


# ---------------------------------------------------------------- pinned digests
def test_pinned_house_digest() -> None:
    from compassnav.sim.config import SimConfig
    from compassnav.sim.procedural.scenes import scene_id
    from compassnav.sim.procedural.simulator import build_house

    sid = scene_id(*PINNED_SCENE)
    house = build_house(sid, SimConfig())
    actual = house_digest(house.navgrid, house.mesh)
    pinned = _pins()["house"]
    assert actual == pinned, (
        f"house {sid} changed under generator version {GENERATOR_VERSION!r}: if intended, bump GENERATOR_VERSION "
        f'and pin "house": "{actual}"'
    )


def test_pinned_shard_digest(fixed_run: tuple[Path, dict]) -> None:
    _, manifest = fixed_run
    env = manifest["environment"]
    name = env["render"]["name"]
    actual = manifest["shards"][0]["sha256"]
    pinned = _pins()["shard"].get(name)
    assert actual == pinned, (
        f"the fixed run's shard ({PINNED_EPISODES} episodes, seed {PINNED_SEED}, {' '.join(SMALL)}) changed under "
        f"generator version {GENERATOR_VERSION!r} with renderer {name!r}: if intended, bump GENERATOR_VERSION and pin "
        f'"{name}": "{actual}"  (made with {env["render"]["driver"]}; packages {json.dumps(env["packages"])})'
    )
