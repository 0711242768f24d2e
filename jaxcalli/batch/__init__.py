"""Batched generation at scale: whole character sets into a folder, resumable, local or on Dask.

    import jaxcalli.batch
    summary = jaxcalli.batch.run("一马当先", "plans", jc.PlanOptions())            # this process
    summary = jaxcalli.batch.run(jaxcalli.batch.KANJIVG_ALL, "kanjivg", opts, workers=2)
    summary = jaxcalli.batch.run("chars.txt", "plans", opts, client=dask_client)  # on a Dask cluster

The command is ``jaxcalli batch`` (:mod:`jaxcalli.batch.cli`); docs/batch.md explains the
manifest, resuming, and running on Dask. (Several characters in one ``vmap``-ed call is
:func:`jaxcalli.plan_batch`, which this runner uses through :func:`jaxcalli.plan_characters`.)
"""

from .manifest import MANIFEST, Manifest, options_hash, read_manifest
from .progress import BatchSummary
from .report import FolderReport, folder_report, report_markdown
from .run import run
from .spec import KANJIVG_ALL, Item, builtin_characters, parse_spec

__all__ = [
    "KANJIVG_ALL",
    "MANIFEST",
    "BatchSummary",
    "FolderReport",
    "Item",
    "Manifest",
    "builtin_characters",
    "folder_report",
    "options_hash",
    "parse_spec",
    "read_manifest",
    "report_markdown",
    "run",
]
