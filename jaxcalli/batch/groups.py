"""Characters grouped into batches by size bucket, so that each compiled program is reused.

:func:`jaxcalli.plan_batch` pads a batch to the buckets of its largest waypoint count ``N`` and
span count ``m`` (:func:`jaxcalli.buckets.padded_sizes`) and its size to a power of two; a new
combination compiles a new program. :func:`make_batches` therefore puts only characters of
one ``padded_sizes(N, m)`` in a batch, splits each bucket into batches of nearly equal size
(at most ``batch_size``), and, for ``vmap``, where the sizes would round to different powers of
two, pads the smaller batches with copies of a character (planned and dropped), so that every
batch of a bucket runs the same program. The first batch of every bucket comes first, large
buckets before small ones, then the other batches in the same order: the longest tasks start
early, and the workers of a run start on different buckets, so that each bucket's program is
compiled by one worker and loaded from the shared compilation cache by the others
(:class:`~jaxcalli.batch.executors.LocalProcesses`) rather than compiled by all of them at once.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import NamedTuple

from .._numbers import power_of_two
from ..buckets import padded_sizes

__all__ = ["Batch", "make_batches"]


class Batch(NamedTuple):
    """One task: ``entries`` of one size ``bucket`` (padded ``N``, ``m``), and ``padding`` copies to add."""

    bucket: tuple[int, int]
    entries: list
    padding: int = 0


def make_batches(sized: Sequence[tuple[object, int, int]], batch_size: int, *, batched: bool = True) -> list[Batch]:
    """Batches of ``(entry, N, m)`` (see the module doc); ``batched=False`` adds no padding copies:
    the tasks plan one character at a time (executors other than ``"vmap"``, ``timing=None``, or
    an explicit solver, which plans each character on its own spline)."""
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    groups: dict[tuple[int, int], list] = defaultdict(list)
    for entry, n, m in sorted(sized, key=lambda s: (s[1], s[2])):  # equal shapes side by side
        groups[padded_sizes(n, m)].append(entry)
    firsts: list[Batch] = []
    rest: list[Batch] = []
    for key in sorted(groups, key=lambda k: (-k[0], -k[1])):
        entries = groups[key]
        k = -(-len(entries) // batch_size)
        q, r = divmod(len(entries), k)
        sizes = [q + 1] * r + [q] * (k - r)
        target = power_of_two(sizes[0])
        start = 0
        for size in sizes:
            pad = target // 2 + 1 - size if batched and power_of_two(size) < target else 0
            (rest if start else firsts).append(Batch(key, entries[start : start + size], pad))
            start += size
    return firsts + rest
