"""The disk cache of chat answers: a rerun or a resumed run repeats no paid request.

Append-only JSONL, fsynced per record, keyed by :func:`request_key` (the endpoint URL and
the whole request body, model included), so answers of one server are never served for
another. What may be cached is the caller's call: the teacher keeps only answers that
parse to a valid choice, the ``openai`` policy every answer unless told not to.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any


class EndpointSetupError(ValueError):
    """The endpoint options cannot work (bad URL, empty model, unusable cache): refused
    before any request is made."""


def request_key(endpoint: str, body: dict[str, Any]) -> str:
    """Cache key: the endpoint URL and the whole request (model included)."""
    return hashlib.sha256(json.dumps({"url": endpoint, "request": body}, sort_keys=True).encode()).hexdigest()


class ResponseCache:
    """Append-only JSONL ``{"key": ..., "text": ...}``; the last line per key wins.

    A torn last line (killed mid-write) is cut off on load, so the next record starts
    on a line of its own instead of being glued to the fragment and lost. ``option``
    names the setting the path came from in error messages."""

    def __init__(self, path: str | Path, option: str = "--cache") -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise EndpointSetupError(f"{option} {str(self.path)!r} is a directory; name a file (JSONL)")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "ab"):  # writable now, not after the first paid request
                pass
        except OSError as exc:
            raise EndpointSetupError(f"{option} {str(self.path)!r} cannot be written: {exc.strerror or exc}") from None
        self._data: dict[str, str] = {}
        if self.path.stat().st_size:
            self._load()

    @staticmethod
    def _record(line: bytes) -> tuple[str, str] | None:
        try:
            rec = json.loads(line)
            return str(rec["key"]), str(rec["text"])
        except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError):
            return None

    def _load(self) -> None:
        raw = self.path.read_bytes()
        # split on b"\n" only: texts may hold U+2028 and friends, which splitlines() breaks on
        *lines, tail = raw.split(b"\n")
        for line in lines:
            rec = self._record(line)
            if rec is not None:
                self._data[rec[0]] = rec[1]
        if not tail:
            return
        rec = self._record(tail)
        with open(self.path, "r+b") as fh:
            if rec is None:  # torn record: drop it
                fh.truncate(len(raw) - len(tail))
            else:  # complete record whose newline was lost: keep it, end the line
                self._data[rec[0]] = rec[1]
                fh.seek(0, os.SEEK_END)
                fh.write(b"\n")
            fh.flush()
            os.fsync(fh.fileno())

    def get(self, key: str) -> str | None:
        return self._data.get(key)

    def put(self, key: str, text: str) -> None:
        self._data[key] = text
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps({"key": key, "text": text}, ensure_ascii=False) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def __len__(self) -> int:
        return len(self._data)
