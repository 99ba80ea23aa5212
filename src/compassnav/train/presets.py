"""Sizes of the offline Qwen2.5-VL models built from a config (no download): presets.

``tiny`` is the pipeline check the tests use (hidden 64, 2 layers, 16 image tokens);
``small`` is sized for learning on a 2-core CPU (hidden 256, 4 layers, vision depth 4,
up to 144 image tokens: a 448x252 view is 16x9 merged patches); ``mid`` keeps ``small``'s
vision tower with a 2-layer hidden-128 LM and at most 60 image tokens (50 at 448x252). Pure pydantic (no torch),
so the CLI validates a preset before the training stack loads.

Initialisation: transformers' Qwen2.5-VL default ``initializer_range`` is 0.02 for every
size, which is about ``1 / sqrt(hidden)`` for the 7B model (hidden 3584: 0.017) but 6x
too small for hidden 64. With it the tiny model's attention is uniform at start, an
image token reaches the answer position 1e-4 weaker than the text does, and one batch of
a task only the image can answer did not overfit in 100 steps (answer-token loss 0.49;
held-out accuracy stayed at chance). ``initializer_range: null`` (the default here)
scales it as ``hidden ** -0.5`` per tower, the 7B model's own ratio.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from compassnav.config import StrictModel

QWEN_MROPE_SECTION = (16, 24, 24)
"""Qwen2.5-VL-7B's multimodal rope split (t, h, w) of its 64 rotary pairs (head_dim 128)."""
MERGED_PATCH = 28  # a 2x2 merge of 14-pixel patches: one image token per 28x28 pixels


class ModelSize(StrictModel):
    """The shape of a Qwen2.5-VL built from scratch, and the image resolution it sees."""

    hidden_size: int = Field(64, ge=16)
    intermediate_size: int = Field(128, ge=16)
    num_hidden_layers: int = Field(2, ge=1)
    num_attention_heads: int = Field(4, ge=1)
    num_key_value_heads: int = Field(2, ge=1)
    vision_depth: int = Field(2, ge=1)
    vision_hidden_size: int = Field(32, ge=8)
    vision_intermediate_size: int = Field(64, ge=8)
    vision_heads: int = Field(2, ge=1)
    window_size: int = Field(56, ge=28, description="vision window attention size in pixels (multiple of 28)")
    max_image_tokens: int = Field(16, ge=1, description="image tokens after the 2x2 merge, at most")
    min_image_tokens: int = Field(4, ge=1)
    initializer_range: float | None = Field(
        None, gt=0.0, description="weight init std; null: hidden_size ** -0.5 for each tower")
    vocab_size: int = Field(1024, ge=300, description="size of the locally trained BPE vocabulary")
    rope_theta: float = Field(1_000_000.0, gt=1.0, description="the language model's rope base (Qwen2.5-VL: 1e6)")

    @model_validator(mode="after")
    def _shapes_fit(self) -> ModelSize:
        if self.hidden_size % self.num_attention_heads or self.num_attention_heads % self.num_key_value_heads:
            raise ValueError("hidden_size must split into num_attention_heads, a multiple of num_key_value_heads")
        if (self.hidden_size // self.num_attention_heads) % 8:
            raise ValueError("head dim (hidden_size / num_attention_heads) must be a multiple of 8 (the mrope split)")
        if self.vision_hidden_size % self.vision_heads:
            raise ValueError("vision_hidden_size must split into vision_heads")
        if self.window_size % MERGED_PATCH:
            raise ValueError(f"window_size must be a multiple of {MERGED_PATCH} pixels")
        if self.min_image_tokens > self.max_image_tokens:
            raise ValueError("min_image_tokens must not exceed max_image_tokens")
        return self

    @property
    def mrope_section(self) -> list[int]:
        """Qwen's (t, h, w) split scaled to this head dim: [2, 3, 3] at 16, [8, 12, 12] at 64."""
        pairs = self.hidden_size // self.num_attention_heads // 2
        return [s * pairs // 64 for s in QWEN_MROPE_SECTION]

    @property
    def max_pixels(self) -> int:
        return MERGED_PATCH * MERGED_PATCH * self.max_image_tokens

    @property
    def min_pixels(self) -> int:
        return MERGED_PATCH * MERGED_PATCH * self.min_image_tokens

    def text_init(self) -> float:
        return self.initializer_range or self.hidden_size ** -0.5

    def vision_init(self) -> float:
        return self.initializer_range or self.vision_hidden_size ** -0.5


PRESETS: dict[str, ModelSize] = {
    "tiny": ModelSize(),
    "small": ModelSize(
        hidden_size=256, intermediate_size=704, num_hidden_layers=4, num_attention_heads=4,
        num_key_value_heads=2, vision_depth=4, vision_hidden_size=128, vision_intermediate_size=256,
        vision_heads=2, window_size=112, max_image_tokens=144, min_image_tokens=16,
    ),
    "mid": ModelSize(
        hidden_size=128, intermediate_size=352, num_hidden_layers=2, num_attention_heads=4,
        num_key_value_heads=2, vision_depth=4, vision_hidden_size=128, vision_intermediate_size=256,
        vision_heads=2, window_size=112, max_image_tokens=60, min_image_tokens=16,
    ),
}
"""``tiny`` for tests and the demo; ``small`` for learning on a CPU (448x252 = 144 tokens);
``mid``: ``small``'s vision tower, a 2-layer hidden-128 LM and 50 image tokens at 448x252
(resized to 280x140): fewer tokens to choose from and 3-4x faster steps, the size that
learned the control task (benchmarks/learn_control.py)."""


def preset(name: str) -> ModelSize:
    if name not in PRESETS:
        raise ValueError(f"unknown model preset {name!r}; expected one of {', '.join(PRESETS)}")
    return PRESETS[name]
