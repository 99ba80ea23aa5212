"""Scene ids and splits for the procedural houses.

Like HM3D's train / val scenes, the splits come from disjoint seed ranges, so no val
house is ever a train house. A scene id reads ``procedural/<split>/<index>``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import overload

SPLIT_RANGES: dict[str, tuple[int, int]] = {
    # split: (first house seed, number of houses)
    "train": (0, 100_000),
    "val": (1_000_000, 1_000),
    "test": (2_000_000, 1_000),
}


def split_size(split: str) -> int:
    check_split(split)
    return SPLIT_RANGES[split][1]


def check_split(split: str) -> None:
    if split not in SPLIT_RANGES:
        raise ValueError(f"unknown split {split!r}; expected one of {sorted(SPLIT_RANGES)}")


def house_seed(split: str, index: int) -> int:
    """Global house seed of scene ``index`` in ``split`` (raises on out-of-range)."""
    check_split(split)
    first, count = SPLIT_RANGES[split]
    if not 0 <= int(index) < count:
        raise ValueError(f"scene index {index} out of range for split {split!r} (0..{count - 1})")
    return first + int(index)


def scene_id(split: str, index: int) -> str:
    house_seed(split, index)
    return f"procedural/{split}/{int(index):05d}"


def parse_scene_id(sid: str) -> tuple[str, int]:
    """``procedural/val/00003`` -> ("val", 3); raises ValueError on anything else."""
    parts = sid.split("/")
    if len(parts) != 3 or parts[0] != "procedural" or not parts[2].isdigit():
        raise ValueError(f"not a procedural scene id: {sid!r} (expected procedural/<split>/<index>)")
    split, index = parts[1], int(parts[2])
    house_seed(split, index)
    return split, index


class SceneIndexError(IndexError, ValueError):
    """A scene index outside its split (an IndexError for sequences, a ValueError for users)."""


class SplitScenes(Sequence[str]):
    """The scene ids of one split, ``procedural/<split>/00000`` onwards, without listing the
    100,000 training houses up front."""

    def __init__(self, split: str) -> None:
        check_split(split)
        self.split = split

    def __len__(self) -> int:
        return split_size(self.split)

    @overload
    def __getitem__(self, index: int) -> str: ...

    @overload
    def __getitem__(self, index: slice) -> list[str]: ...

    def __getitem__(self, index: int | slice) -> str | list[str]:
        if isinstance(index, slice):
            return [scene_id(self.split, i) for i in range(*index.indices(len(self)))]
        n = len(self)
        if not -n <= index < n:
            raise SceneIndexError(f"scene index {index} out of range for split {self.split!r} (0..{n - 1})")
        return scene_id(self.split, index % n)
