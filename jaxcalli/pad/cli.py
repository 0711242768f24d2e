"""``jaxcalli pad``: write with a pen, mouse or finger in the browser, see the plan and the ink, save.

    jaxcalli pad                          # http://127.0.0.1:8765/#token=..., opens the browser
    jaxcalli pad --out pad --port 9000 --no-browser
    jaxcalli pad --no-resegment --box 0.5 # the page starts with these options
    jaxcalli pad --host 192.168.1.20      # reachable from a tablet on the network (warns)

This module imports only argparse at load time (``jaxcalli --help`` stays quick). The server needs
the ``pad`` extra (Starlette and uvicorn); without it the command exits with code 2 and one line
naming the install command. Ctrl+C and SIGTERM stop the server cleanly (exit 130 and 143). See docs/pad.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..cli.arguments import port

__all__ = ["DEFAULT_OUT", "DEFAULT_PORT", "INSTALL_HINT", "add_pad_command", "run_pad"]

DEFAULT_PORT = 8765
DEFAULT_OUT = "out"  # as the other commands
INSTALL_HINT = "jaxcalli pad needs the pad extra (Starlette, uvicorn): pip install 'jaxcalli[pad]'"


def add_pad_command(sub, planning: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Register ``jaxcalli pad`` on the subparsers ``sub``; ``planning`` gives the planning options."""
    p = sub.add_parser(
        "pad",
        parents=[planning],
        help="a handwriting pad in the browser: write, plan, see the ink, save",
        description="Start a local web server with a handwriting pad: write a character with a pen, finger or "
        "mouse, plan it (the planning options below are the page's defaults), see the planned path "
        "and the simulated ink drawn over the writing, and save NAME.strokes.json (jaxcalli JSON, "
        "for `jaxcalli plan`) and NAME.trajectory.json in --out. The page's URL, printed at start, "
        "holds a per-run token; only that page can plan or save. See docs/pad.md.",
    )
    g = p.add_argument_group("server")
    g.add_argument("--out", metavar="DIR", default=DEFAULT_OUT, help=f"folder for the saved files (default: {DEFAULT_OUT})")
    g.add_argument(
        "--port",
        type=port,
        default=DEFAULT_PORT,
        metavar="P",
        help=f"port to listen on; 0 for any free port (default: {DEFAULT_PORT})",
    )
    g.add_argument(
        "--host",
        default="127.0.0.1",
        metavar="H",
        help="address to listen on (default: 127.0.0.1, this machine only; another address lets other "
        "machines reach the pad, with a warning)",
    )
    g.add_argument("--no-browser", action="store_true", help="do not open a browser; just print the URL")
    g.add_argument("-q", "--quiet", action="store_true", help="print only the URL and errors")
    g.add_argument("--debug", action="store_true", help="print tracebacks of internal errors on the console")
    p.set_defaults(func=run_pad)
    return p


def _check_installed() -> None:
    from ..errors import JaxcalliError

    try:
        import starlette  # noqa: F401
        import uvicorn  # noqa: F401
    except ImportError:
        raise JaxcalliError(INSTALL_HINT) from None


def run_pad(args) -> int:
    """Run ``jaxcalli pad`` until Ctrl+C or SIGTERM (a clean stop, then KeyboardInterrupt or
    :class:`~jaxcalli.errors.Terminated`: exit status 130 or 143); returns the exit code."""
    _check_installed()
    from ..cli.arguments import plan_options
    from ..errors import InputError
    from .server import LOOPBACK, PadServer
    from .service import PadService

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    service = PadService(out, plan_options(args))
    try:
        server = PadServer(service, args.host, args.port, debug=args.debug)
    except OSError as e:
        advice = " (pass --port 0 for any free port)" if args.port else ""
        raise InputError(f"cannot listen on {args.host}:{args.port}: {e.strerror or e}{advice}") from None
    if args.host not in LOOPBACK:
        print(
            f"jaxcalli pad: warning: listening on {args.host}: other machines can reach the pad; anyone with the "
            "URL (its token) can plan and write files in the output folder",
            file=sys.stderr,
            flush=True,
        )
    print(f"jaxcalli pad: {server.url}", flush=True)
    if not args.quiet:
        print(f"saving to {out.resolve()}; Ctrl+C to stop", flush=True)
    if not args.no_browser:
        import webbrowser

        webbrowser.open(server.url)  # the socket is listening already: the request waits for the server
    from ..cli.runtime import sigterm_as_interrupt

    stopped: KeyboardInterrupt | None = None
    try:
        with sigterm_as_interrupt():  # uvicorn stops gracefully on Ctrl+C or SIGTERM, then passes the signal on
            server.serve()
    except KeyboardInterrupt as e:  # Ctrl+C, or Terminated (SIGTERM)
        stopped = e
    if not args.quiet:
        print("jaxcalli pad: stopped", flush=True)
    if stopped is not None:
        raise stopped  # the exit status says so: 130 (Ctrl+C) or 143 (SIGTERM)
    return 0
