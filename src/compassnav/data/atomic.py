"""Atomic file writes: what a shard or a manifest is on disk is either the old or the new
bytes, never a torn mix, even when the process dies or the disk fills mid-write."""

from __future__ import annotations

import errno
import os
from pathlib import Path


class DiskFullError(OSError):
    """The disk filled while writing; what is on disk is still a resumable run."""


def fsync_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temp in the same dir, fsync, replace); on
    failure the temp file is removed, so a full disk leaves the previous state intact."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if exc.errno == errno.ENOSPC:
            raise DiskFullError(errno.ENOSPC, f"disk full while writing {str(path)!r}; free space and rerun "
                                "with --resume (every completed shard is kept)") from exc
        raise
    try:
        dfd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)
