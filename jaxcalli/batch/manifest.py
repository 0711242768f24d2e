"""The manifest of a batch run: ``DIR/manifest.jsonl``, one JSON record a line, append-only.

Why JSON lines and not SQLite: one writer (the client; Dask workers only return results), so
no locking between writers is needed; a record is one ``write`` of one line on an ``O_APPEND``
file followed by ``fsync``, so a crash (even ``SIGKILL``) can at most leave the last line torn,
which :meth:`Manifest.open` recognises and drops; the file is plain text that ``grep``, ``jq``
and pandas read, and it stays correct on network file systems, where SQLite's locking is not
safe. The latest record of a key wins; each run starts by rewriting the file compacted (one
record per character), atomically.

Records (``kind``):

* ``"header"``: the first line, ``{"kind": "header", "format": "jaxcalli.batch-manifest", "version": 1}``;
* ``"run"``: one per run start (options, their hash, the spec, the jaxcalli version);
* ``"character"``: ``key``, ``label``, ``status`` (``"done"`` or ``"failed"``), ``options_hash``,
  ``attempt`` (failed attempts so far with these options, counting this one), ``files``,
  ``stats`` (the trajectory's scalar figures), ``reason`` and ``error`` (failures: the error's
  class and its one-line message), ``bucket`` (padded waypoint and span counts), ``seconds``
  (its share of the batch's wall time), ``worker`` (host:pid) and ``finished`` (UTC).

A ``done`` record is appended only after the character's files are in place (each written
atomically), so ``done`` always means the files exist and are complete.

One run at a time per folder: :meth:`Manifest.open` takes an exclusive ``flock`` on
``DIR/.jaxcalli-batch.lock`` (released by the system when the process dies).
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import re
import shutil
from pathlib import Path
from typing import Any

from .._atomic import atomic_write_text
from ..errors import InputError

__all__ = ["MANIFEST", "MAX_FAILED_ATTEMPTS", "Manifest", "options_hash"]

MANIFEST = "manifest.jsonl"
LOCK = ".jaxcalli-batch.lock"
SCRATCH = ".jaxcalli-batch-scratch"
"""The run's folder for temporary files, inside the output folder (the same file system, so a
rename finishes each write) but not among the outputs; emptied when a run starts and ends."""
FORMAT = "jaxcalli.batch-manifest"
VERSION = 1
MAX_FAILED_ATTEMPTS = 2
"""A character that failed this many times with the same options is not tried again (the
first rerun retries a failure once); ``retry_failed`` overrides."""

#: Temporary files of :mod:`jaxcalli._atomic` that a killed run may leave behind.
_STALE_TEMP = re.compile(r"^\..+\.(trajectory\.json|png|jsonl)\..+\.tmp$")
_KEEP_RUNS = 50


def options_hash(options: Any) -> str:
    """``sha256:`` and 16 hex digits of the canonical JSON of ``options.to_dict()``."""
    text = json.dumps(options.to_dict(), sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return "sha256:" + hashlib.sha256(text.encode("ascii")).hexdigest()[:16]


def utc_now() -> str:
    """The time now, ISO 8601 in UTC to the second."""
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


class Manifest:
    """The manifest of one output folder, open for appending (see the module doc).

    Use :meth:`open` (a context manager); :attr:`records` maps each key to its latest record.
    """

    def __init__(self, out: Path, records: dict[str, dict], runs: list[dict], lock_fd: int, fd: int):
        self.out = out
        self.path = out / MANIFEST
        self.records = records
        self.runs = runs
        self._lock_fd = lock_fd
        self._fd = fd

    @classmethod
    def open(cls, out: str | os.PathLike) -> Manifest:
        """Lock ``out``, read and compact its manifest, remove stale temporary files."""
        out = Path(out)
        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out}: exists and is not a folder")
        out.mkdir(parents=True, exist_ok=True)
        lock_fd = _lock(out)
        try:
            records, runs = read_manifest(out / MANIFEST)
            _remove_stale_temporaries(out)
            lines = [{"kind": "header", "format": FORMAT, "version": VERSION}, *runs[-_KEEP_RUNS:], *records.values()]
            atomic_write_text(out / MANIFEST, "".join(_line(r) for r in lines))
            fd = os.open(out / MANIFEST, os.O_WRONLY | os.O_APPEND)
        except BaseException:
            os.close(lock_fd)
            raise
        return cls(out, records, runs[-_KEEP_RUNS:], lock_fd, fd)

    def __enter__(self) -> Manifest:
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    @property
    def scratch(self) -> Path:
        """The folder for this run's temporary files (:data:`SCRATCH`)."""
        return self.out / SCRATCH

    def close(self) -> None:
        """Close the file, remove the scratch folder and the lock file (still holding the lock), release the lock."""
        if self._lock_fd >= 0:
            shutil.rmtree(self.scratch, ignore_errors=True)
            (self.out / LOCK).unlink(missing_ok=True)
        for fd in (self._fd, self._lock_fd):
            if fd >= 0:
                os.close(fd)
        self._fd = self._lock_fd = -1

    def append(self, record: dict) -> None:
        """Append one record (one line, one ``write``, then ``fsync``)."""
        data = _line(record).encode("utf-8")
        written = os.write(self._fd, data)
        if written != len(data):  # pragma: no cover - regular files write whole buffers
            raise OSError(f"{self.path}: short write ({written} of {len(data)} bytes)")
        os.fsync(self._fd)
        if record.get("kind") == "character":
            self.records[record["key"]] = record
        elif record.get("kind") == "run":
            self.runs.append(record)

    def state(self, key: str, opts_hash: str, files: list[str], retry_failed: bool = False) -> tuple[str, int]:
        """What to do with ``key``: ``("done", 0)``, ``("failed", attempts)`` (given up) or
        ``("todo", attempt)`` with the attempt number this run would make.

        Done means: planned with these options, and every file in ``files`` is there.
        """
        rec = self.records.get(key)
        if rec is None or rec.get("options_hash") != opts_hash:
            return "todo", 1
        if rec.get("status") == "done":
            if all((self.out / f).is_file() for f in files) and set(files) <= set(rec.get("files", ())):
                return "done", 0
            return "todo", 1
        attempts = int(rec.get("attempt", 1))
        if attempts >= MAX_FAILED_ATTEMPTS and not retry_failed:
            return "failed", attempts
        return "todo", attempts + 1


def read_manifest(path: Path) -> tuple[dict[str, dict], list[dict]]:
    """``(latest character record per key, run records)`` of a manifest file (empty if none).

    A torn last line (a run killed while writing it) is ignored; any other line that is not a
    JSON record raises :class:`InputError` naming the line.
    """
    if not path.is_file():
        return {}, []
    data = path.read_bytes()
    lines = data.split(b"\n")
    records: dict[str, dict] = {}
    runs: list[dict] = []
    for number, raw in enumerate(lines, 1):
        if not raw.strip():
            continue
        try:
            rec = json.loads(raw.decode("utf-8"))
            if not isinstance(rec, dict):
                raise ValueError("not an object")
        except (ValueError, UnicodeDecodeError):
            if number == len(lines):  # no newline after it: the write was cut short
                continue
            raise InputError(f"{path}:{number}: not a manifest record (JSON object); fix or delete that line") from None
        if rec.get("kind") == "character" and isinstance(rec.get("key"), str):
            records[rec["key"]] = rec
        elif rec.get("kind") == "run":
            runs.append(rec)
        elif rec.get("kind") == "header" and rec.get("format") != FORMAT:
            raise InputError(f"{path}: not a jaxcalli batch manifest (format {rec.get('format')!r})")
    return records, runs


def _line(record: dict) -> str:
    return json.dumps(record, ensure_ascii=False, allow_nan=False, separators=(",", ":")) + "\n"


def _lock(out: Path) -> int:
    fd = os.open(out / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        return fd
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        other = os.read(fd, 64).decode("ascii", "replace").strip() or "unknown"
        os.close(fd)
        raise InputError(
            f"--out {out}: another jaxcalli batch is running there (pid {other}); wait for it to finish or use another folder"
        ) from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode("ascii"))
    return fd


def _remove_stale_temporaries(out: Path) -> None:
    """Temporary files a killed run left: in the scratch folder (today's runs) or beside the outputs (older ones)."""
    for f in out.iterdir():
        if _STALE_TEMP.match(f.name) and f.is_file():
            f.unlink(missing_ok=True)
    shutil.rmtree(out / SCRATCH, ignore_errors=True)
