"""``jaxcalli batch``: plan a whole character set into a folder, resumably (docs/batch.md).

    jaxcalli batch 一马当先 --out plans
    jaxcalli batch chars.txt --out plans --png --workers 2
    jaxcalli batch --kanjivg all --out kanjivg --dask local
    jaxcalli batch --kanjivg all --out kanjivg --scheduler tcp://10.0.0.5:8786
    jaxcalli batch --report --out kanjivg

Only argparse is imported at load time (``jaxcalli --help`` stays quick).
"""

from __future__ import annotations

import argparse

from ..cli.arguments import count

__all__ = ["add_batch_command", "run_batch"]


def add_batch_command(sub, planning: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Register ``jaxcalli batch`` on the subparsers ``sub``; ``planning`` gives the planning options."""
    p = sub.add_parser(
        "batch",
        parents=[planning],
        help="plan a whole character set into a folder, resumably (local processes or Dask)",
        description="Plan every character of SPEC into --out DIR: DIR/KEY.trajectory.json (and DIR/KEY.png with "
        "--png) per character, written as each batch finishes, and DIR/manifest.jsonl with each "
        "character's status, options hash, figures and error. Rerunning the same command skips what "
        "is done and retries what failed (once); a character that fails is recorded and the run goes "
        "on; Ctrl-C stops cleanly. SPEC is a text (一马当先), a file with one character or "
        "handwriting file a line, or a handwriting file; or give --kanjivg all.",
    )
    p.add_argument(
        "spec",
        metavar="SPEC",
        nargs="?",
        default=None,
        help="a text, a list file (one character or handwriting file a line) or a handwriting file",
    )
    p.add_argument(
        "--kanjivg", choices=("all",), default=None, help="plan every plain KanjiVG character (about 6,700) instead of SPEC"
    )
    g = p.add_argument_group("output")
    g.add_argument("--out", metavar="DIR", required=True, help="output folder (created; resumed when it has a manifest)")
    g.add_argument("--png", action="store_true", help="also write each character's picture, KEY.png")
    g.add_argument(
        "--report",
        action="store_true",
        help="plan nothing: print the --out folder's report (planned, failures with their messages, seconds, "
        "the worst ink error and KKT residual) as Markdown",
    )
    g.add_argument("--retry-failed", action="store_true", help="try again characters that failed twice before with these options")
    g.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    g.add_argument("--debug", action="store_true", help="show a traceback on internal errors")
    g = p.add_argument_group("where it runs (default: this process, on JAX's local devices)")
    g.add_argument(
        "--workers",
        type=count,
        default=None,
        metavar="N",
        help="plan in N local processes (with --dask local: N Dask worker processes, default 2)",
    )
    g.add_argument("--dask", choices=("local",), default=None, help="run on a Dask LocalCluster (pip install 'jaxcalli[dask]')")
    g.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        default=None,
        help="run on the Dask cluster of this scheduler (start it with `dask scheduler`, its workers "
        "with `dask worker tcp://HOST:PORT --nthreads 1`)",
    )
    g.add_argument(
        "--batch-size",
        type=count,
        default=8,
        metavar="B",
        help="characters per task; each task holds one size bucket (default: 8)",
    )
    p.set_defaults(func=run_batch)
    return p


def run_batch(args) -> int:
    """Run ``jaxcalli batch``; exit code 0 also when some characters failed (they are in the manifest)."""
    from ..cli.arguments import plan_options, with_flags
    from ..errors import InputError
    from ..pipeline import check_options
    from .run import run
    from .spec import KANJIVG_ALL

    if args.report:
        from .report import folder_report, report_markdown

        print(report_markdown(folder_report(args.out)), end="")
        return 0
    if (args.spec is None) == (args.kanjivg is None):
        raise InputError("give either SPEC (a text or a list file) or --kanjivg all, not both or neither")
    if args.dask is not None and args.scheduler is not None:
        raise InputError("give either --dask local or --scheduler ADDRESS, not both")
    if args.scheduler is not None and args.workers is not None:
        raise InputError("--workers is for local runs; a Dask cluster's size is set where its workers start")
    spec = KANJIVG_ALL if args.kanjivg == "all" else args.spec
    options = plan_options(args)
    try:
        check_options(options)  # before a cluster starts; the library's message names fields, this the flags
    except InputError as e:
        with_flags(e)
        raise
    common = dict(png=args.png, batch_size=args.batch_size, retry_failed=args.retry_failed, quiet=args.quiet)
    if args.dask is None and args.scheduler is None:
        run(spec, args.out, options, workers=args.workers, **common)
        return 0
    from .distributed import connect, local_cluster

    with local_cluster(args.workers or 2) if args.dask == "local" else connect(args.scheduler) as client:
        run(spec, args.out, options, client=client, **common)
    return 0
