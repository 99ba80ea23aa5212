"""A tiny offline Qwen2.5-VL: the real architecture at toy size, for CPU runs and tests.

``Qwen2_5_VLForConditionalGeneration`` from a config (the ``tiny`` preset: hidden 64,
2 layers, 4 heads / 2 KV heads, mrope_section [2, 3, 3]; vision depth 2, hidden 32,
out_hidden_size 64; other sizes from :mod:`compassnav.train.presets`) with
a byte-level BPE tokenizer trained here with ``tokenizers`` on the project's prompt
templates (Qwen2's pre-tokenizer regex, so digits are one token each; Qwen's special
tokens and ids-by-name; the Qwen2-VL chat template with ``{% generation %}`` markers).
Nothing is downloaded. The processor saved with it is
:class:`compassnav.models.processor.ImageOnlyQwenVLProcessor`.
"""

from __future__ import annotations

import json
from pathlib import Path

from transformers import (
    PreTrainedTokenizerFast,
    Qwen2_5_VLConfig,
    Qwen2_5_VLForConditionalGeneration,
)
from transformers.models.qwen2_vl.image_processing_pil_qwen2_vl import Qwen2VLImageProcessorPil

from compassnav.models.processor import ImageOnlyQwenVLProcessor
from compassnav.train.presets import PRESETS, ModelSize, preset

QWEN_SPLIT = (
    r"(?i:'s|'t|'re|'ve|'m|'ll|'d)|[^\r\n\p{L}\p{N}]?\p{L}+|\p{N}| ?[^\s\p{L}\p{N}]+[\r\n]*"
    r"|\s*[\r\n]+|\s+(?!\S)|\s+"
)
"""Qwen2's pre-tokenizer split: ``\\p{N}`` alone, so every digit is its own token."""

SPECIAL_TOKENS = [
    "<|endoftext|>", "<|im_start|>", "<|im_end|>", "<|object_ref_start|>", "<|object_ref_end|>",
    "<|box_start|>", "<|box_end|>", "<|quad_start|>", "<|quad_end|>", "<|vision_start|>",
    "<|vision_end|>", "<|vision_pad|>", "<|image_pad|>", "<|video_pad|>",
]
TINY_VOCAB = PRESETS["tiny"].vocab_size
TINY_MAX_PIXELS = PRESETS["tiny"].max_pixels  # at most 16 image tokens after the 2x2 merge
TINY_MIN_PIXELS = PRESETS["tiny"].min_pixels

CHAT_TEMPLATE = (
    "{% set image_count = namespace(value=0) %}"
    "{% for message in messages %}"
    "{% if loop.first and message['role'] != 'system' %}<|im_start|>system\nYou are a helpful assistant.<|im_end|>\n{% endif %}"
    "<|im_start|>{{ message['role'] }}\n"
    "{% if message['role'] == 'assistant' %}{% generation %}"
    "{% if message['content'] is string %}{{ message['content'] }}"
    "{% else %}{% for content in message['content'] %}{% if 'text' in content %}{{ content['text'] }}{% endif %}{% endfor %}{% endif %}"
    "<|im_end|>{% endgeneration %}\n"
    "{% else %}"
    "{% if message['content'] is string %}{{ message['content'] }}"
    "{% else %}{% for content in message['content'] %}"
    "{% if content['type'] == 'image' or 'image' in content or 'image_url' in content %}"
    "{% set image_count.value = image_count.value + 1 %}{% if add_vision_id %}Picture {{ image_count.value }}: {% endif %}"
    "<|vision_start|><|image_pad|><|vision_end|>"
    "{% elif 'text' in content %}{{ content['text'] }}{% endif %}"
    "{% endfor %}{% endif %}<|im_end|>\n"
    "{% endif %}{% endfor %}"
    "{% if add_generation_prompt %}<|im_start|>assistant\n{% endif %}"
)
"""Qwen2-VL's chat template; the assistant turn sits in ``{% generation %}`` so
``return_assistant_tokens_mask`` (TRL's ``assistant_only_loss``) works."""


def _corpus() -> list[str]:
    """Text the tokenizer learns from: every prompt template and the answer formats."""
    from compassnav.prompts import NAV_TASKS, render_prompt

    texts = []
    for task in NAV_TASKS:
        for goal in ("chair", "bed", "toilet", "sofa", "plant", "tv"):
            for n in (3, 5, 8, 12):
                p = render_prompt(task, goal, n)
                texts += [p.system, p.user]
    for k in range(20):
        texts.append(f"<think>action {k} leads toward the goal.</think><answer>{k}</answer>")
        texts.append(f"<answer>{k}</answer>")
    return texts * 4


def build_tokenizer(vocab_size: int = TINY_VOCAB) -> PreTrainedTokenizerFast:
    """A byte-level BPE tokenizer with Qwen2's split regex and special tokens."""
    from tokenizers import Regex, Tokenizer, decoders, models, pre_tokenizers, trainers

    tok = Tokenizer(models.BPE())
    tok.pre_tokenizer = pre_tokenizers.Sequence(
        [
            pre_tokenizers.Split(Regex(QWEN_SPLIT), behavior="isolated"),
            pre_tokenizers.ByteLevel(add_prefix_space=False, use_regex=False),
        ]
    )
    tok.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=vocab_size,
        special_tokens=SPECIAL_TOKENS,
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
        show_progress=False,
    )
    tok.train_from_iterator(_corpus(), trainer=trainer)
    fast = PreTrainedTokenizerFast(
        tokenizer_object=tok,
        eos_token="<|im_end|>",
        pad_token="<|endoftext|>",
        unk_token=None,
        model_max_length=32768,
        padding_side="left",
        clean_up_tokenization_spaces=False,
    )
    fast.chat_template = CHAT_TEMPLATE
    return fast


def tiny_config(tokenizer: PreTrainedTokenizerFast, size: ModelSize | None = None) -> Qwen2_5_VLConfig:
    """The config of a model of ``size`` (default: the ``tiny`` preset) for ``tokenizer``."""
    size = size or PRESETS["tiny"]
    ids = {t: tokenizer.convert_tokens_to_ids(t) for t in SPECIAL_TOKENS}
    return Qwen2_5_VLConfig(
        text_config=dict(
            vocab_size=len(tokenizer),
            hidden_size=size.hidden_size,
            intermediate_size=size.intermediate_size,
            num_hidden_layers=size.num_hidden_layers,
            num_attention_heads=size.num_attention_heads,
            num_key_value_heads=size.num_key_value_heads,
            max_position_embeddings=8192,
            rope_parameters={"rope_type": "default", "rope_theta": size.rope_theta, "mrope_section": size.mrope_section},
            bos_token_id=ids["<|endoftext|>"],
            eos_token_id=ids["<|im_end|>"],
            pad_token_id=ids["<|endoftext|>"],
            tie_word_embeddings=False,
            initializer_range=size.text_init(),
        ),
        vision_config=dict(
            depth=size.vision_depth, hidden_size=size.vision_hidden_size,
            intermediate_size=size.vision_intermediate_size, num_heads=size.vision_heads,
            out_hidden_size=size.hidden_size, patch_size=14, spatial_merge_size=2, temporal_patch_size=2,
            window_size=size.window_size, fullatt_block_indexes=[size.vision_depth - 1],
            initializer_range=size.vision_init(),
        ),
        image_token_id=ids["<|image_pad|>"],
        video_token_id=ids["<|video_pad|>"],
        vision_start_token_id=ids["<|vision_start|>"],
        vision_end_token_id=ids["<|vision_end|>"],
        tie_word_embeddings=False,
    )


def build_tiny_model(out: Path, seed: int = 0, size: ModelSize | str = "tiny") -> Path:
    """Write a Qwen2.5-VL checkpoint of ``size`` (a preset name or a :class:`ModelSize`;
    model, tokenizer, image processor) to ``out``.

    Deterministic for a ``seed``; reload it with :func:`compassnav.models.checkpoint.load_model`
    or plain ``from_pretrained``.
    """
    import torch

    name = size if isinstance(size, str) else "custom"
    size = preset(size) if isinstance(size, str) else size
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tokenizer = build_tokenizer(size.vocab_size)
    torch.manual_seed(seed)
    model = Qwen2_5_VLForConditionalGeneration(tiny_config(tokenizer, size))
    model.generation_config.eos_token_id = tokenizer.eos_token_id
    model.generation_config.pad_token_id = tokenizer.pad_token_id
    model.save_pretrained(out)
    image_processor = Qwen2VLImageProcessorPil(min_pixels=size.min_pixels, max_pixels=size.max_pixels)
    processor = ImageOnlyQwenVLProcessor(image_processor, tokenizer, chat_template=CHAT_TEMPLATE)
    processor.save_pretrained(out)
    (out / "compassnav_tiny.json").write_text(json.dumps(
        {"seed": seed, "preset": name, "size": size.model_dump(mode="json"), "params": model.num_parameters()}))
    return out
