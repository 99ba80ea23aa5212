"""The model layer: loading a Qwen2.5-VL checkpoint (:mod:`.checkpoint`, with the
image-only processor of :mod:`.processor`), masked multiple-choice decoding
(:mod:`.decoding`) and local generation with one set of defaults (:mod:`.generation`).

Below ``policy/`` (the local policy) and ``train/`` (training, offline evaluation); it
imports only :mod:`compassnav.prompts` and :mod:`compassnav.config`. Importing this
package loads no torch or transformers: :mod:`.decoding` and :mod:`.processor` import
them at module level and are imported when a model is loaded or run.
"""

from compassnav.models.checkpoint import (
    QWEN25_VL,
    ModelDirError,
    check_model_dir,
    load_model,
    load_processor,
)
from compassnav.models.generation import (
    ChatRequest,
    GenerationConfig,
    chat_messages,
    generate_texts,
)

__all__ = [
    "QWEN25_VL",
    "ChatRequest",
    "GenerationConfig",
    "ModelDirError",
    "chat_messages",
    "check_model_dir",
    "generate_texts",
    "load_model",
    "load_processor",
]
