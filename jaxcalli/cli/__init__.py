"""The ``jaxcalli`` command.

    jaxcalli write 光                    # built-in character -> out/光.trajectory.json, out/光.png
    jaxcalli write 一马当先 --out plans   # one plan per character (马: the simplified form is bundled)
    jaxcalli plan drawing.svg pad.json --out plans
    jaxcalli write 光 --fly              # also fly it: out/光.ink.png, out/光.flight.json, figures
    jaxcalli fly out/光.trajectory.json

Exit codes: 0 success, 2 bad input or a plan that fails its checks (one line on stderr naming
the file and the problem), 1 an unexpected internal error (one line; ``--debug`` shows the
traceback). Outputs are written to a temporary folder inside ``--out`` and moved into place only
when every requested plan succeeded, so ``--out`` never holds half-written files.

The command only parses arguments, builds a :class:`~jaxcalli.PlanOptions`, calls the library
pipeline (:func:`jaxcalli.plan_characters`) and writes files; it holds no planning logic.

Adding a subcommand: write ``_add_NAME(sub, parents)`` that builds its parser and sets
``func=`` a function of :mod:`jaxcalli.cli.commands` (or of the family's own ``cli`` module), and
list it in :data:`_SUBCOMMANDS`. Options shared by the planning commands live in
:mod:`jaxcalli.cli.arguments`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .._version import __version__
from . import commands
from .arguments import common_parent, flight_parent, plan_options, planning_parent

# Heavy modules (jax, matplotlib, the planner) are imported inside the functions that need them,
# after x64 is enabled (cli.runtime.start_jax), so `jaxcalli --help` and a file refused on reading
# stay quick and never import JAX (jaxcalli.options is JAX-free).

__all__ = ["build_parser", "main", "plan_options"]


class _Parser(argparse.ArgumentParser):
    """argparse that exits with code 2 and one line (argparse's own convention) on bad usage."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _add_write(sub, parents):
    p = sub.add_parser(
        "write",
        parents=parents,
        help="plan built-in characters (KanjiVG), e.g. jaxcalli write 光",
        description="Plan a trajectory for each character of TEXT, from the built-in stroke data "
        "(KanjiVG: about 6,700 characters, kanji, kana, Latin letters, digits; and the simplified 马, "
        "bundled from Make Me a Hanzi). Other characters can be given as handwriting files with "
        "`jaxcalli plan FILE`.",
    )
    p.add_argument("text", metavar="TEXT", help="the characters to write (spaces are skipped)")
    p.add_argument(
        "--shared-board", action="store_true", help="write all characters side by side in one trajectory instead of one each"
    )
    p.add_argument(
        "--fly",
        action="store_true",
        help="also fly the plans in the simulator (all UAVs at once) and write "
        "NAME.flight.json, NAME.ink.png (the board after writing) and the flight figures",
    )
    p.set_defaults(func=commands.run_write, reads_first=True)


def _add_plan(sub, parents):
    p = sub.add_parser(
        "plan",
        parents=parents,
        help="plan handwriting files (SVG, JSON, InkML, Make Me a Hanzi)",
        description="Plan a trajectory for each handwriting FILE. Formats: SVG (every path is a "
        'stroke, in document order), jaxcalli JSON ({"strokes": [{"points": '
        '[[x, y], ...], "t": [...], "pressure": [...]}]}), InkML (<trace> elements) '
        "and Make Me a Hanzi / hanzi-writer JSON (the medians). The format comes from "
        "the extension or, failing that, from the content.",
    )
    p.add_argument("files", metavar="FILE", nargs="+", help="handwriting files")
    p.add_argument(
        "--format",
        choices=("svg", "json", "inkml", "mmah"),
        default=None,
        help="read every FILE in this format instead of detecting it",
    )
    p.add_argument(
        "--svg-all-shapes",
        action="store_true",
        help="SVG: take the outline of every shape, also those not painted (no stroke, "
        "hidden, in <defs>); by default only what the SVG draws is read",
    )
    p.set_defaults(func=commands.run_plan, reads_first=True)


def _add_fly(sub, parents):
    p = sub.add_parser(
        "fly",
        parents=[parents[0], flight_parent()],
        help="fly trajectory files in the simulator and render the ink",
        description="Fly each TRAJECTORY file (jaxcalli.trajectory JSON, as written by `jaxcalli "
        "write` or `plan`) with the simulated quadrotor and brush, all UAVs in one call, "
        "and write NAME.flight.json (tracking errors, ink IoU, stray and missing ink, "
        "bearing faults), NAME.ink.png and the figures.",
    )
    p.add_argument("files", metavar="TRAJECTORY", nargs="+", help="trajectory files")
    p.set_defaults(func=commands.run_fly, reads_first=True)


def _add_export(sub, parents):
    from ..export.cli import add_export_command

    add_export_command(sub, parents[0])


def _add_pad(sub, parents):
    from ..pad.cli import add_pad_command

    add_pad_command(sub, parents[1])


def _add_batch(sub, parents):
    from ..batch.cli import add_batch_command

    add_batch_command(sub, parents[1])


#: Subcommands: name -> function adding its parser. `write` and `plan` get the common, planning,
#: flight and export options; `fly` the common and flight options; `export` the common ones and its own.
_SUBCOMMANDS = {
    "write": _add_write,
    "plan": _add_plan,
    "fly": _add_fly,
    "export": _add_export,
    "pad": _add_pad,
    "batch": _add_batch,
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``jaxcalli``."""
    parser = _Parser(
        prog="jaxcalli",
        description="Turn handwriting into jerk-optimal, flyable B-spline trajectories for a "
        "calligraphy drone: strokes -> turning points -> pen-up path -> minimum-jerk "
        "plan, written as NAME.trajectory.json plus a NAME.png picture.",
        epilog="examples:\n  jaxcalli write 光\n  jaxcalli write 永 --box 0.5 --out plans\n"
        "  jaxcalli plan drawing.svg tablet.json ma.json\n"
        "  jaxcalli write 光 --fly        (also simulate the flight and render the ink)\n"
        "  jaxcalli fly out/光.trajectory.json\n\n"
        "units: metres and seconds unless an option says otherwise. Exit code 0 on success, "
        "2 on bad input (one line naming the file and the problem).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    from ..export.cli import export_parent

    parents = [common_parent(), planning_parent(), flight_parent(), export_parent(planning=True)]
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for add in _SUBCOMMANDS.values():
        add(sub, parents)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jaxcalli`` command; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help (0) or a usage error (2), already printed
        return int(e.code or 0)
    from ..errors import JaxcalliError
    from .runtime import start_jax

    try:
        if not getattr(args, "reads_first", False):
            start_jax()  # otherwise the command reads its inputs, then starts JAX (fast refusals)
        return args.func(args)
    except JaxcalliError as e:
        print(f"jaxcalli: error: {_one_line(str(e))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:  # Ctrl-C: 130; SIGTERM, where a command handles it (batch): 143
        terminated = type(e).__name__ == "Terminated"
        print(f"jaxcalli: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
        return 143 if terminated else 130
    except Exception as e:  # never a traceback unless asked
        if args.debug:
            raise
        print(
            f"jaxcalli: internal error: {type(e).__name__}: {_one_line(str(e))} (rerun with --debug for details)", file=sys.stderr
        )
        return 1


def _one_line(text: str) -> str:
    return " ".join(text.split())
