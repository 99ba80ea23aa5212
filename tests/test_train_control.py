"""The control task (answer only in the image) and the pipeline checks it stands on.

The overfit test is the regression test of the tiny model's initialisation: with
transformers' default ``initializer_range`` 0.02 at hidden 64, the same 20 steps left the
answer-token loss at 1.3 (0.70 after 40); with ``hidden ** -0.5`` it reaches ~0.01.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import peft  # noqa: F401  (installed by make test: the [dev,train] extras)
import pytest
import trl  # noqa: F401  (installed by make test: the [dev,train] extras)
from PIL import Image
from typer.testing import CliRunner

from compassnav.train.control import ControlData, control_sample, disc_places
from compassnav.train.control_run import ControlConfig, control_sets, overfit_one_batch
from compassnav.train.presets import PRESETS, ModelSize

SMALL_IMAGES = ControlData(width=112, height=84)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    from compassnav.train.tiny import build_tiny_model

    return build_tiny_model(tmp_path_factory.mktemp("tiny") / "model", seed=0)


def _rgb(sample) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(sample.image)).convert("RGB"))


@pytest.mark.parametrize("layout", ["fixed", "shuffled"])
def test_only_the_image_holds_the_answer(layout: str) -> None:
    cfg = ControlData(layout=layout)
    samples = [control_sample(i, 3, cfg) for i in range(24)]
    assert len({(s.system_prompt, s.user_prompt) for s in samples}) == 1  # one prompt for all
    assert {s.optimal_id for s in samples} == set(range(1, cfg.positions + 1))
    places = disc_places(cfg)
    up = int(0.8 * cfg.disc_radius * cfg.height)  # inside the disc, above its digit
    for s in samples[:10]:
        rgb = _rgb(s).astype(int)
        green = [(x, y) for x, y in places if rgb[y - up, x, 1] > 150 and rgb[y - up, x, 0] < 60]
        assert len(green) == 1, s.sample_id  # exactly one disc is green, at a disc's place
        assert min(d for d in s.distances if d is not None) == s.distances[s.optimal_id]
    if layout == "fixed":  # disc k at place k: the green place is the answer
        for s in samples[:10]:
            x, y = places[s.optimal_id - 1]
            assert _rgb(s)[y - up, x, 1] > 150
    assert not np.array_equal(_rgb(control_sample(0, 3, cfg)), _rgb(control_sample(0, 4, cfg)))


def test_control_sets_are_reused_only_when_they_match(tmp_path: Path) -> None:
    cfg = ControlConfig(train_samples=2, heldout_samples=1, data=SMALL_IMAGES)
    train, heldout = control_sets(cfg, tmp_path)
    stamp = (train / "manifest.json").stat().st_mtime_ns
    assert control_sets(cfg, tmp_path) == (train, heldout)  # same config: reused, not rewritten
    assert (train / "manifest.json").stat().st_mtime_ns == stamp
    other = cfg.model_copy(update={"data": SMALL_IMAGES.model_copy(update={"layout": "shuffled"})})
    with pytest.raises(ValueError, match="another control set.*config"):
        control_sets(other, tmp_path)


def test_batch_image_tokens_match_the_patches_and_the_loss_is_on_the_answer(tmp_path: Path, tiny: Path) -> None:
    from trl.trainer.sft_trainer import DataCollatorForVisionLanguageModeling

    from compassnav.models.checkpoint import load_model
    from compassnav.train.datasets import sft_dataset

    cfg = ControlConfig(train_samples=4, heldout_samples=1, data=ControlData())
    train, _ = control_sets(cfg, tmp_path)
    model, processor = load_model(tiny)
    ds = sft_dataset(train, "action-only")
    batch = DataCollatorForVisionLanguageModeling(processor, completion_only_loss=True)([dict(r) for r in ds])
    grid = batch["image_grid_thw"]
    assert grid.tolist() == [[1, 6, 10]] * 4  # 448x252 resized under the tiny cap of 16 tokens: 140x84
    per_row = (batch["input_ids"] == model.config.image_token_id).sum(1)
    assert per_row.tolist() == (grid.prod(1) // 4).tolist() == [15] * 4
    assert batch["pixel_values"].shape[0] == int(grid.prod(1).sum())
    assert float(batch["pixel_values"].std()) > 0.3  # a real normalised image, not a blank
    tok = processor.tokenizer
    for row, lab in enumerate(batch["labels"]):
        want = f"<answer>{ds[row]['completion'][0]['content'][0]['text'][8]}</answer><|im_end|>"
        assert tok.decode(lab[lab != -100]) == want


def test_one_control_batch_overfits_to_zero_answer_loss_and_then_reads_the_image(tmp_path: Path, tiny: Path) -> None:
    from compassnav.models.checkpoint import load_model
    from compassnav.train.datasets import rft_rows
    from compassnav.train.probes import image_sensitivity

    cfg = ControlConfig(train_samples=4, heldout_samples=1, overfit_samples=4, overfit_steps=20,
                        overfit_learning_rate=1e-2, data=SMALL_IMAGES)
    train, _ = control_sets(cfg, tmp_path)
    rows = rft_rows(train)
    before = image_sensitivity(*load_model(tiny), rows)
    result = overfit_one_batch(cfg, train, tiny, tmp_path / "overfit")
    assert result.steps == 20 and result.answer_loss_before > 5.0
    assert result.answer_loss_after < 0.1 and result.accuracy_after == 1.0, result
    after = image_sensitivity(*load_model(tmp_path / "overfit" / "merged"), rows)
    assert before.max_abs_change < 0.05  # an untrained model barely looks
    assert after.max_abs_change > 0.5 and after.argmax_changed >= 0.5, after


def test_presets_scale_the_init_and_the_image_tokens() -> None:
    from transformers.models.qwen2_vl.image_processing_pil_qwen2_vl import Qwen2VLImageProcessorPil

    tiny, small = PRESETS["tiny"], PRESETS["small"]
    assert (tiny.text_init(), tiny.mrope_section, small.mrope_section) == (0.125, [2, 3, 3], [8, 12, 12])
    assert ModelSize(initializer_range=0.02).text_init() == 0.02
    proc = Qwen2VLImageProcessorPil(min_pixels=small.min_pixels, max_pixels=small.max_pixels)
    out = proc(images=[Image.new("RGB", (448, 252))], return_tensors="pt")
    assert out["image_grid_thw"].tolist() == [[1, 18, 32]]  # 16 x 9 = 144 tokens after the merge
    with pytest.raises(ValueError, match="head dim"):
        ModelSize(hidden_size=36, num_attention_heads=3, num_key_value_heads=1)


def test_cli_refuses_an_unknown_preset(tmp_path: Path) -> None:
    from compassnav.cli.main import app

    res = CliRunner().invoke(app, ["train", "tiny-model", "--out", str(tmp_path / "m"), "--preset", "huge"])
    assert res.exit_code == 2 and "unknown --preset 'huge'" in res.output
    res = CliRunner().invoke(app, ["train", "control", "--model", str(tmp_path), "--out", str(tmp_path / "o"),
                                   "--set", "data.positions=12"])
    assert res.exit_code == 2 and "data.positions" in res.output


@pytest.mark.slow
def test_train_control_cli_runs_both_checks_and_writes_the_result(tmp_path: Path, tiny: Path) -> None:
    import json

    from compassnav.cli.main import app

    out = tmp_path / "control"
    res = CliRunner().invoke(app, ["train", "control", "--model", str(tiny), "--out", str(out),
                                   "--set", "train_samples=8", "--set", "heldout_samples=4", "--set", "probe_samples=2",
                                   "--set", "sft.max_steps=3", "--set", "overfit_samples=2", "--set", "overfit_steps=2",
                                   "--set", "data.width=112", "--set", "data.height=84"])
    assert res.exit_code == 0, res.output
    saved = json.loads((out / "control.json").read_text())
    result = saved["result"]
    assert result["chance"] == 0.2 and result["steps"] == 3 and result["overfit"]["steps"] == 2
    assert 0.0 <= result["heldout_accuracy"] <= 1.0 and result["train_samples_per_s"] > 0
    assert saved["config"]["sft"]["lora"]["enabled"] is False and saved["config"]["sft"]["target"] == "action-only"
    assert json.loads(res.output[res.output.index('{\n  "chance"'):])["steps"] == 3


def _discs_at_places(sample, cfg: ControlData) -> list[str | None]:
    """'green', 'white' or None (no disc) at each place, read from the pixels above the digit."""
    rgb = _rgb(sample).astype(int)
    up = int(0.8 * cfg.disc_radius * cfg.height)
    out = []
    for x, y in disc_places(cfg):
        r, g, b = rgb[y - up, x]
        out.append("green" if g > 150 and r < 60 else "white" if min(r, g, b) > 220 else None)
    return out


def test_curriculum_draws_between_min_and_max_discs_with_the_green_one_among_them() -> None:
    cfg = ControlData(layout="shuffled", min_discs=1, max_discs=3, background="grey", noise=0.0)
    counts = set()
    for i in range(30):
        discs = _discs_at_places(control_sample(i, 5, cfg), cfg)
        assert discs.count("green") == 1
        counts.add(len([d for d in discs if d]))
    assert counts == {1, 2, 3}
    # the default draws every disc, as before the curriculum fields existed
    assert all(d for d in _discs_at_places(control_sample(0, 5, ControlData(layout="shuffled")), ControlData()))


def test_ordered_layout_numbers_the_drawn_discs_left_to_right() -> None:
    from compassnav.train.control import _ordered

    cfg = ControlData(layout="ordered")
    rng = np.random.default_rng(0)
    sizes = set()
    for _ in range(40):
        ids_at, green = _ordered(rng, cfg)
        drawn = [k for k in ids_at if k is not None]
        assert drawn == list(range(1, len(drawn) + 1)) and 1 <= green <= len(drawn)
        sizes.add(len(drawn))
    assert sizes == {2, 3, 4, 5}
    for i in range(10):  # the green pixels sit at the green id's place
        s = control_sample(i, 3, cfg)
        discs = _discs_at_places(s, cfg)
        drawn = [p for p, d in enumerate(discs) if d]
        assert discs[drawn[s.optimal_id - 1]] == "green", (s.sample_id, discs)
