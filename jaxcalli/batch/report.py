"""What a batch folder holds, from its manifest: planned and failed characters (each failure with its
own message), the planning seconds, the plans' worst ink error and KKT residual, as a Markdown table.

    report = jaxcalli.batch.folder_report("kanjivg")
    print(report_markdown(report))

It reads only ``DIR/manifest.jsonl`` (the latest record per character, :func:`read_manifest`), so it
describes every run that wrote into the folder, resumed ones included; :func:`worst` is the same
figure over one run's records (the end-of-run summary of ``jaxcalli batch``).
"""

from __future__ import annotations

import math
import os
from collections import Counter
from pathlib import Path
from typing import NamedTuple

from ..errors import InputError
from .manifest import MANIFEST, read_manifest

__all__ = ["FolderReport", "folder_report", "report_markdown", "worst"]


class FolderReport(NamedTuple):
    """The outcome of the batch runs in one folder.

    Attributes:
        out: the folder.
        characters: characters with a record.
        planned: characters whose latest record is ``done``.
        failed: ``(key, label, reason, error)`` of each character whose latest record is ``failed``.
        seconds: the summed planning seconds of the planned characters (each its share of its
            batch's wall time: the wall time of the planning, without sizing), s.
        worst_ink: ``(ink error m, label)`` of the planned character whose pen-down path is farthest
            from its strokes (``stats.ink_error_m``); None without planned characters.
        worst_kkt: ``(KKT residual, label)`` of the re-timing that stopped farthest from optimal
            (``stats.resegment.kkt_residual``); None without re-segmented characters.
        runs: how many runs wrote into the folder (run records kept in the manifest).
    """

    out: str
    characters: int
    planned: int
    failed: list[tuple[str, str, str, str]]
    seconds: float
    worst_ink: tuple[float, str] | None
    worst_kkt: tuple[float, str] | None
    runs: int


def _figure(record: dict, *path: str) -> float | None:
    value: object = record.get("stats")
    for name in path:
        value = value.get(name) if isinstance(value, dict) else None
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None


def worst(records: list[dict], *path: str, than: tuple[float, str] | None = None) -> tuple[float, str] | None:
    """``(largest figure, its label)`` of ``stats[path...]`` over the ``done`` ``records`` and ``than``
    (a worst so far); None if none has it."""
    best = than
    for rec in records:
        if rec.get("status") != "done":
            continue
        value = _figure(rec, *path)
        if value is not None and (best is None or value > best[0]):
            best = (value, str(rec.get("label", rec.get("key"))))
    return best


def folder_report(out: str | os.PathLike) -> FolderReport:
    """The :class:`FolderReport` of the batch folder ``out``; an :class:`InputError` if it has no manifest."""
    path = Path(out) / MANIFEST
    if not path.is_file():
        raise InputError(f"{out}: no {MANIFEST} (not a jaxcalli batch folder); give the --out folder of a batch run")
    records, runs = read_manifest(path)
    chars = list(records.values())
    done = [r for r in chars if r.get("status") == "done"]
    failed = [
        (r["key"], str(r.get("label", r["key"])), str(r.get("reason", "")), str(r.get("error", "")))
        for r in chars
        if r.get("status") == "failed"
    ]
    seconds = sum(float(r.get("seconds") or 0.0) for r in done)
    starts = sum(1 for r in runs if r.get("event") == "start")
    return FolderReport(
        str(out),
        len(chars),
        len(done),
        failed,
        seconds,
        worst(done, "ink_error_m"),
        worst(done, "resegment", "kkt_residual"),
        starts,
    )


def report_markdown(report: FolderReport, max_failures: int = 50) -> str:
    """``report`` as Markdown: a summary table, then the failures (at most ``max_failures``, each with its message)."""

    def figure(w: tuple[float, str] | None, scale: float, fmt: str, unit: str) -> str:
        return "none" if w is None else f"{w[0] * scale:{fmt}}{unit} ({w[1]})"

    reasons = Counter(reason for _, _, reason, _ in report.failed)
    rate = f"{report.seconds / report.planned:.3f}" if report.planned else "n/a"
    lines = [
        "| characters | planned | failed | planning s | s/character | largest ink error | largest KKT residual | runs |",
        "|---|---|---|---|---|---|---|---|",
        f"| {report.characters} | {report.planned} | {len(report.failed)} | {report.seconds:.1f} | {rate} | "
        f"{figure(report.worst_ink, 1e3, '.2f', ' mm')} | {figure(report.worst_kkt, 1.0, '.2e', '')} | {report.runs} |",
    ]
    if report.failed:
        lines += ["", "Failures by reason: " + ", ".join(f"{n} x {r}" for r, n in reasons.most_common()) + ".", ""]
        lines += ["| character | reason | message |", "|---|---|---|"]
        for _, label, reason, error in report.failed[:max_failures]:
            lines.append(f"| {label} | {reason} | {error.replace('|', '/')} |")
        if len(report.failed) > max_failures:
            lines.append(f"| ... | | {len(report.failed) - max_failures} more in {report.out}/{MANIFEST} |")
    return "\n".join(lines) + "\n"
