"""An exclusive lock on a run's output directory (generate, distill, resume, export).

Why: two runs writing one directory interleave shards and manifests, and both exit 0
while the manifest describes one run and a shard holds the other's data. The lock is an
``flock`` on a small file *beside* the directory (``.<name>.compassnav-lock``): beside,
so it survives ``export --overwrite`` replacing the directory and never counts as a file
of the dataset. ``flock`` is released by the kernel when the holder dies, so a lock file
left by a killed run is never stale: the next run takes it. The file is never deleted
(deleting it would let two runs lock two different inodes); it holds a one-line
description of the current holder, which a refused run names.
"""

from __future__ import annotations

import fcntl
import json
import os
import shlex
import socket
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path

LOCK_SUFFIX = ".compassnav-lock"
HOLDER_MAX_BYTES = 4096
"""Most bytes of the holder description read back (it is written by us, one line)."""
LOCK_FILE_MODE = 0o644


class DirectoryLocked(RuntimeError):
    """Another run holds the lock on the directory."""


def lock_path(target: str | Path) -> Path:
    """The lock file of ``target``; symlinks are resolved, so two spellings of one
    directory share one lock."""
    real = Path(target).resolve()
    return real.parent / f".{real.name}{LOCK_SUFFIX}"


def _holder() -> dict[str, object]:
    return {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "command": shlex.join(["compassnav", *sys.argv[1:]]) if sys.argv else "compassnav",
        "since": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


def _describe(raw: bytes) -> str:
    try:
        h = json.loads(raw)
        return f"pid {h['pid']} on {h['host']} ({h['command']}, since {h['since']})"
    except (ValueError, KeyError, TypeError):
        return "another process"


@contextmanager
def exclusive(target: str | Path, what: str = "run") -> Iterator[Path]:
    """Hold the lock of ``target`` for the ``with`` block; :class:`DirectoryLocked`
    (naming the holder) when another run holds it."""
    path = lock_path(target)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, LOCK_FILE_MODE)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _describe(os.pread(fd, HOLDER_MAX_BYTES, 0))
            raise DirectoryLocked(
                f"{str(target)!r} is in use by {holder}; wait for that {what} to end (or stop it) and retry"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(_holder()) + "\n").encode(), 0)
        try:
            yield path
        finally:
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)
