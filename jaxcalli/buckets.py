"""Size buckets of padded batches: the waypoint and span counts a batch is padded to, and its
padded size, so that one compiled program serves every character of the same buckets
(:func:`jaxcalli.plan_batch`, the batch runner's grouping in :mod:`jaxcalli.batch.groups`)."""

from __future__ import annotations

from collections.abc import Sequence

from ._numbers import power_of_two

__all__ = ["BUCKETS", "batch_bucket", "bucket", "padded_sizes"]

BUCKETS = (16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512, 768, 1024, 1536, 2048, 3072, 4096)
"""Padded sizes for waypoint and span counts; beyond the last, multiples of 1024."""


def bucket(size: int, buckets: Sequence[int] = BUCKETS) -> int:
    """The smallest bucket ``>= size``."""
    for b in buckets:
        if b >= size:
            return int(b)
    step = 1024
    return int(-(-size // step) * step)


def padded_sizes(waypoints: int, spans: int, buckets: Sequence[int] = BUCKETS) -> tuple[int, int]:
    """The padded ``(N_b, m_b)`` of a batch whose largest counts are ``waypoints`` and ``spans``
    (``buckets=()``: unpadded): ``N_b = bucket(N)`` (steps of at most 1.5x), ``m_b = bucket(max(m,
    2 (N_b - 1)))``, at least the default spans of the bucket's largest character
    (:func:`~jaxcalli.default_spans`), so that the characters of a waypoint bucket share one span
    bucket: from ``bucket(m)`` alone, the one ``N`` past a bucket's lower edge (``2 (N - 1)`` spans)
    had a span bucket of its own, and 10 of the KanjiVG set's 21 buckets held 1 to 19 characters,
    each compiling its own programs."""
    if not buckets:
        return int(waypoints), int(spans)
    n_pad = bucket(waypoints, buckets)
    return n_pad, bucket(max(spans, 2 * (n_pad - 1)), buckets)


def batch_bucket(size: int, devices: int) -> int:
    """Batch size: ``devices`` times the smallest power of two that holds ``size``."""
    return power_of_two(-(-size // devices)) * devices
