"""What a batch run plans: a text, a list file, or every plain KanjiVG character.

:func:`parse_spec` turns the ``SPEC`` of ``jaxcalli batch`` into :class:`Item` s, each one
character with a unique key (its output name, safe as a file name):

* a text such as ``"一马当先"``: one item per built-in character (spaces skipped, repeats once);
* a list file (``.txt`` or any file that is not handwriting): one entry a line, either one
  built-in character or a handwriting file (relative paths are relative to the list file);
  blank lines and lines starting with ``#`` are skipped;
* a handwriting file (``.svg``, ``.json``, ``.inkml``): its characters;
* :data:`KANJIVG_ALL`: every plain KanjiVG character (:func:`builtin_characters`).

Built-in characters are looked up when they are planned (in the worker); handwriting files are
read here, on the client, so that workers on other machines need no access to them. A file that
cannot be read becomes an item with its error, recorded as failed without stopping the run.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

from .._files import safe_name, unique_names
from ..errors import InputError, JaxcalliError
from ..strokes import Character

__all__ = ["KANJIVG_ALL", "Item", "builtin_characters", "parse_spec"]

KANJIVG_ALL = "kanjivg:all"
"""The spec of every plain KanjiVG character (``jaxcalli batch --kanjivg all``)."""

HANDWRITING_SUFFIXES = (".svg", ".json", ".inkml")


class Item(NamedTuple):
    """One character to plan.

    Attributes:
        key: the output name (``KEY.trajectory.json``) and the manifest key; unique in a run.
        label: where it came from, for messages (``'光'`` or a file).
        source: a one-character string (built-in) or a :class:`~jaxcalli.strokes.Character`;
            ``None`` when it could not be read (then ``error`` says why).
        error: ``(reason, message)`` of a source that could not be read, else ``None``.
    """

    key: str
    label: str
    source: str | Character | None
    error: tuple[str, str] | None = None


class _Raw(NamedTuple):
    name: str
    label: str
    source: str | Character | None
    error: tuple[str, str] | None = None


def builtin_characters() -> list[str]:
    """Every plain KanjiVG character (about 6,700; no variant files), in code-point order.

    Empty when the ``kanjivg`` package is not installed.
    """
    from ..sources import kanjivg_files

    return [chr(int(code, 16)) for code in sorted(kanjivg_files())]


def parse_spec(spec: str | os.PathLike | Sequence, *, box: float = 1.0) -> list[Item]:
    """The items of ``spec`` (see the module doc); ``box`` is the layout box for reading files, m.

    ``spec`` may also be a sequence of sources: one-character strings, handwriting file paths or
    :class:`~jaxcalli.strokes.Character` s (named by their ``name``).

    Raises:
        InputError: the spec is empty, or a list file cannot be read.
    """
    if isinstance(spec, str) and spec == KANJIVG_ALL:
        chars = builtin_characters()
        if not chars:
            raise InputError("--kanjivg all: the kanjivg package is not installed (pip install kanjivg)")
        raw = [_Raw(c, f"'{c}'", c) for c in chars]
    elif isinstance(spec, (str, os.PathLike)) and _is_file(spec):
        path = Path(spec)
        raw = _read_file(path, box) if path.suffix.lower() in HANDWRITING_SUFFIXES else _read_list(path, box)
    elif isinstance(spec, str):
        raw = [_Raw(c, f"'{c}'", c) for c in "".join(spec.split())]
    elif isinstance(spec, Sequence):
        raw = [r for s in spec for r in _one_source(s, box, where=str(s))]
    else:
        raise InputError(f"SPEC must be a text, a file or a list of sources, got {type(spec).__name__}")
    items = _unique(raw)
    if not items:
        raise InputError(f"SPEC {str(spec)!r} names no character: give a text, a list file or --kanjivg all")
    return items


def _is_file(spec) -> bool:
    try:
        return Path(spec).is_file()
    except (OSError, ValueError):  # a text too long or odd to be a path
        return False


def _unique(raw: list[_Raw]) -> list[Item]:
    """Built-in characters named twice are planned once; other repeated names are numbered."""
    seen: set[str] = set()
    kept = []
    for r in raw:
        if isinstance(r.source, str):
            if r.source in seen:
                continue
            seen.add(r.source)
        kept.append(r)
    keys = unique_names([safe_name(r.name) for r in kept])
    return [Item(k, r.label, r.source, r.error) for k, r in zip(keys, kept)]


def _read_list(path: Path, box: float) -> list[_Raw]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: cannot read the list of characters ({e})") from None
    out = []
    for number, line in enumerate(text.splitlines(), 1):
        entry = line.strip()
        if not entry or entry.startswith("#"):
            continue
        if len(entry) == 1:
            out.append(_Raw(entry, f"'{entry}'", entry))
            continue
        file = Path(entry) if Path(entry).is_absolute() else path.parent / entry
        out += _one_source(file, box, where=f"{path}:{number}")
    return out


def _one_source(source, box: float, where: str) -> list[_Raw]:
    if isinstance(source, Character):
        return [_Raw(source.name or "character", f"'{source.name}'" if source.name else "character", source)]
    if isinstance(source, str) and len(source) == 1:
        return [_Raw(source, f"'{source}'", source)]
    if isinstance(source, (str, os.PathLike)):
        return _read_file(Path(source), box, where)
    raise InputError(
        f"{where}: a source must be one character, a handwriting file or a jaxcalli.Character, got {type(source).__name__}"
    )


def _read_file(path: Path, box: float, where: str | None = None) -> list[_Raw]:
    """The characters of one handwriting file, or one item holding why it cannot be read."""
    from ..sources import load

    try:
        chars = load(path, box=box)
    except JaxcalliError as e:
        label = str(path) if where is None or where == str(path) else f"{where}: {path}"
        return [_Raw(path.stem, label, None, (type(e).__name__, str(e)))]
    if len(chars) == 1:
        return [_Raw(path.stem, str(path), chars[0])]
    return [_Raw(f"{path.stem}-{ch.name}", str(path), ch) for ch in chars]
