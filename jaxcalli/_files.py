"""Output files: safe names, and runs whose files appear together or not at all.

:class:`OutputSet` stages every file of a run in a private folder and publishes the set at the end:

* when the output folder does not exist yet, the whole run is built as a sibling folder and
  renamed into place with one ``rename``: a reader sees no folder, then the complete set;
* otherwise the files are moved in one by one (each ``os.replace`` is atomic), trajectory files
  last, so a reader that waits for ``NAME.trajectory.json`` finds the rest of its set already
  there; if a move fails, the files already moved are rolled back to what was there before, so
  a failed run leaves the folder as it found it. Files named in ``remove`` (stale outputs of an
  earlier run, e.g. its flight files) are removed in the same commit, with the same rollback.

Atomic single files (a temporary file, then ``os.replace``) are in :mod:`jaxcalli._atomic`.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import unicodedata
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from ._atomic import umask
from .errors import InputError

__all__ = ["OutputSet", "safe_name", "unique_names"]


def safe_name(text: str, fallback: str = "character") -> str:
    """``text`` as a file-name stem: letters, digits, ``-``, ``_`` and inner dots kept (NFC), any
    other character written as its code point (``a b`` -> ``a_U+0020_b``), so that no name leaves
    its folder or hides (no leading dot)."""
    text = unicodedata.normalize("NFC", str(text))

    def kept(i: int, c: str) -> bool:
        return c.isalnum() or c in "-_" or (c == "." and 0 < i < len(text) - 1)

    out = "".join(c if kept(i, c) else f"_U+{ord(c):04X}_" for i, c in enumerate(text))
    out = out.replace("__", "_").strip("_") if out != text else out
    return out or fallback


def unique_names(names: Sequence[str]) -> list[str]:
    """``names`` with repeats numbered: ``["a", "a"] -> ["a", "a-2"]``."""
    seen: dict[str, int] = {}
    out = []
    for n in names:
        k = seen.get(n, 0) + 1
        seen[n] = k
        out.append(n if k == 1 else f"{n}-{k}")
    return out


def _publish_order(name: str) -> tuple[int, str]:
    return (1 if name.endswith(".trajectory.json") else 0, name)


class OutputSet:
    """A run's output files: write them under :attr:`tmp`, then :meth:`commit` (see the module doc).

    Use as a context manager; whatever was not committed is deleted on exit.
    """

    def __init__(self, out: str | os.PathLike):
        out = Path(out)
        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out}: exists and is not a folder")
        self.out = out
        self.fresh = not out.exists()
        if self.fresh:  # build the whole folder beside it, rename it into place at the end
            parent = out.parent if str(out.parent) else Path(".")
            parent.mkdir(parents=True, exist_ok=True)
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.jaxcalli-", dir=parent))
        else:
            self.tmp = Path(tempfile.mkdtemp(prefix=".jaxcalli-", dir=out))

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, *exc) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)

    def staged(self) -> list[str]:
        """Names of the files written so far."""
        return sorted(f.name for f in self.tmp.iterdir() if f.is_file())

    def commit(self, log: Callable[[str], None] = lambda _: None, remove: Iterable[str] = ()) -> list[Path]:
        """Publish the staged files (and delete ``remove`` from the folder); returns the paths."""
        names = sorted(self.staged(), key=_publish_order)
        for f in names:
            os.chmod(self.tmp / f, 0o666 & ~umask())  # temporary files are private; results are not
        if not (self.fresh and self._rename_into_place()):
            self._move_in(names, [r for r in remove if r not in names])
        paths = [self.out / f for f in names]
        for p in paths:
            log(f"wrote {p}")
        return paths

    def _rename_into_place(self) -> bool:
        os.chmod(self.tmp, 0o777 & ~umask())
        try:
            os.rename(self.tmp, self.out)  # fails if the folder appeared meanwhile and is not empty
        except OSError:
            self.out.mkdir(parents=True, exist_ok=True)
            return False
        self.tmp = self.out / ".jaxcalli-committed"  # nothing left to clean up
        return True

    def _move_in(self, names: list[str], remove: list[str]) -> None:
        backup = self.tmp / ".previous"
        backup.mkdir()
        done: list[str] = []
        try:
            for f in [*remove, *names]:
                target = self.out / f
                if target.is_file():
                    os.link(target, backup / f)
                if f in names:
                    os.replace(self.tmp / f, target)
                elif target.is_file():
                    target.unlink()
                done.append(f)
        except BaseException:
            for f in reversed(done):
                target = self.out / f
                if (backup / f).exists():
                    os.replace(backup / f, target)
                else:
                    target.unlink(missing_ok=True)
            raise
