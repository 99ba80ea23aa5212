"""Compass-Data directories as the ``datasets.Dataset`` TRL's trainers read.

SFT rows are conversational prompt-completion pairs (``prompt`` = system + user with one
image, ``completion`` = the assistant's answer) plus ``images``, so TRL computes the loss
on the completion only, whatever the model's chat template. RFT rows carry the prompt,
the image, and the reward's inputs as columns: ``distances`` (every candidate's geodesic
distance by id, None = unreachable) and ``optimal_id``. TRL hands those columns to the
reward function (``compassnav.reward.adapters.trl``) for every completion.

SFT trains the navigation answers and the Stop Agent's in one model (``stop: include``):
beside a navigation row per sample, a stop row per stop sample of the set
(:mod:`compassnav.data.stop_samples`: the Appendix stop prompt on the raw view, the
completion ``<answer>1</answer>`` = stop / ``<answer>0</answer>`` = continue, the format
:class:`~compassnav.policy.stop.ModelStop` parses). :class:`SFTMix` counts what went in.

Bad input is refused here, before a model is loaded, with a message naming the problem.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from compassnav.data.manifest import iter_stop_samples
from compassnav.data.schema import RFTSample, SFTSample
from compassnav.data.stop_samples import STOP_ANSWER, StopSample
from compassnav.data.writer import iter_samples, read_manifest
from compassnav.reward.answer import parse_answer


class TrainDataError(ValueError):
    """A dataset cannot train what was asked (no distances, no answers, empty...)."""


def _samples(data_dir: Path, max_samples: int | None) -> list[RFTSample]:
    data_dir = Path(data_dir)
    try:
        read_manifest(data_dir)
    except (OSError, ValueError) as exc:
        raise TrainDataError(f"{str(data_dir)!r} is not a Compass-Data directory: {exc}") from exc
    out: list[RFTSample] = []
    for s in iter_samples(data_dir):
        out.append(s)
        if max_samples is not None and len(out) >= max_samples:
            break
    if not out:
        raise TrainDataError(f"{str(data_dir)!r} holds no samples")
    return out


StopRows = Literal["include", "exclude"]


def prompt_messages(s: RFTSample | StopSample) -> list[dict[str, Any]]:
    """System + user turn with the observation image first (the authors' layout)."""
    return [
        {"role": "system", "content": [{"type": "text", "text": s.system_prompt}]},
        {"role": "user", "content": [{"type": "image"}, {"type": "text", "text": s.user_prompt}]},
    ]


def pil_image(data: bytes):
    """An encoded sample image (PNG or JPEG bytes) as an RGB PIL image, fully decoded."""
    from PIL import Image

    img = Image.open(io.BytesIO(data))
    img.load()
    return img.convert("RGB")


def sft_target(s: RFTSample, target: str) -> str:
    """The assistant text SFT learns: the teacher's full response, or ``<answer>k</answer>``.

    ``action-only`` takes the teacher's chosen id when there is a teacher, else the
    oracle's optimal id (an RFT set). ``full`` needs a teacher response.
    """
    if target == "full":
        if not isinstance(s, SFTSample) or not s.response:
            raise TrainDataError(
                f"sample {s.sample_id!r} has no teacher response (<think>...</think><answer>k</answer>): "
                "this looks like an RFT set; train with --set target=action-only or use an SFT set"
            )
        if parse_answer(s.response).choice is None:
            raise TrainDataError(f"sample {s.sample_id!r}: the teacher response has no readable <answer>k</answer>")
        return s.response
    if target != "action-only":
        raise TrainDataError(f"unknown SFT target {target!r}; expected full or action-only")
    choice = s.optimal_id
    if isinstance(s, SFTSample) and s.response:
        parsed = parse_answer(s.response).choice
        if parsed is None:
            raise TrainDataError(f"sample {s.sample_id!r}: the teacher response has no readable <answer>k</answer>")
        choice = parsed
    return f"<answer>{choice}</answer>"


def distances_or_fail(s: RFTSample) -> list[float | None]:
    dist = s.distances
    if not any(d is not None and math.isfinite(d) for d in dist):
        raise TrainDataError(
            f"sample {s.sample_id!r} has no candidate distances (all unreachable or missing): "
            "RFT needs every candidate's geodesic distance for the gap-aware reward"
        )
    return dist


def sft_rows(data_dir: Path, target: str = "full", max_samples: int | None = None) -> list[dict[str, Any]]:
    rows = []
    for s in _samples(data_dir, max_samples):
        text = sft_target(s, target)
        rows.append({"prompt": prompt_messages(s), "completion": _completion(text), "images": [s.image]})
    return rows


def _completion(text: str) -> list[dict[str, Any]]:
    return [{"role": "assistant", "content": [{"type": "text", "text": text}]}]


def stop_rows(data_dir: Path, max_samples: int | None = None) -> tuple[list[dict[str, Any]], int]:
    """The Stop Agent's prompt-completion rows of ``data_dir`` (none where it has no stop
    samples) and how many are positives (stop)."""
    rows, positives = [], 0
    for s in iter_stop_samples(Path(data_dir)):
        if max_samples is not None and len(rows) >= max_samples:
            break
        rows.append({"prompt": prompt_messages(s), "completion": _completion(s.answer), "images": [s.image]})
        positives += int(s.label == STOP_ANSWER)
    return rows, positives


@dataclass
class SFTMix:
    """The SFT rows (navigation first, then stop) and the counts the run's summary keeps."""

    rows: list[dict[str, Any]]
    navigation: int
    stop: int
    stop_positives: int
    stop_rows: str  # include | exclude

    def counts(self) -> dict[str, Any]:
        return {"navigation_rows": self.navigation, "stop_rows": self.stop, "stop_positives": self.stop_positives,
                "stop_negatives": self.stop - self.stop_positives, "stop": self.stop_rows}


def sft_mix(data_dir: Path, target: str = "full", max_samples: int | None = None,
            stop: StopRows = "include") -> SFTMix:
    """Navigation rows (:func:`sft_rows`) and, with ``stop="include"``, the stop rows;
    ``max_samples`` caps each kind. The trainer shuffles the mix."""
    if stop not in ("include", "exclude"):
        raise TrainDataError(f"unknown stop setting {stop!r}; expected include or exclude")
    nav = sft_rows(data_dir, target, max_samples)
    stops, positives = stop_rows(data_dir, max_samples) if stop == "include" else ([], 0)
    return SFTMix(nav + stops, len(nav), len(stops), positives, stop)


def rft_rows(data_dir: Path, max_samples: int | None = None) -> list[dict[str, Any]]:
    rows = []
    for s in _samples(data_dir, max_samples):
        rows.append(
            {
                "prompt": prompt_messages(s),
                "images": [s.image],
                "distances": distances_or_fail(s),
                "optimal_id": int(s.optimal_id),
                "num_candidates": len(s.candidates),
                "sample_id": s.sample_id,
            }
        )
    return rows


def to_dataset(rows: list[dict[str, Any]]):
    """Rows -> ``datasets.Dataset`` with decoded PIL images in ``images``."""
    import datasets

    return datasets.Dataset.from_list([dict(r, images=[pil_image(b) for b in r["images"]]) for r in rows])


def sft_dataset(data_dir: Path, target: str = "full", max_samples: int | None = None, stop: StopRows = "include"):
    return to_dataset(sft_mix(data_dir, target, max_samples, stop).rows)


def rft_dataset(data_dir: Path, max_samples: int | None = None):
    return to_dataset(rft_rows(data_dir, max_samples))
