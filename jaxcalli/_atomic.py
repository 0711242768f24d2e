"""Atomic file writes: a temporary file in the target's folder, then ``os.replace``.

A reader never sees a half-written file, and a failed write leaves nothing behind. The result
gets the usual permissions (``0o666`` less the umask; ``mkstemp`` alone would make it 0600).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["atomic_write_bytes", "atomic_write_text", "umask"]


def umask() -> int:
    """The process umask (read without changing it for longer than two calls)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes, scratch: str | os.PathLike | None = None) -> Path:
    """Write ``data`` to ``path`` atomically (creating its folder); returns the path.

    ``scratch``: a folder on the same file system for the temporary file (default: ``path``'s own),
    so that even a process killed mid-write (SIGKILL: no clean-up runs) leaves nothing in
    ``path``'s folder; whoever owns ``scratch`` empties it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    where = path.parent if scratch is None else Path(scratch)
    where.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=where)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.chmod(tmp, 0o666 & ~umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str, scratch: str | os.PathLike | None = None) -> Path:
    """Write ``text`` as UTF-8 to ``path`` atomically (``scratch`` as :func:`atomic_write_bytes`); returns the path."""
    return atomic_write_bytes(path, text.encode("utf-8"), scratch)
