"""Hostile and absurd inputs (issue 15), shared by tests/test_hostile.py (in process) and
tests/test_hostile_budget.py (in a subprocess under a memory limit), and the check of the CLI's
rule: exit 0, or exit 2 with one line naming the file in words; never a Python exception name."""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

#: A Python exception or traceback in a message (our messages never name one).
EXCEPTION_NAME = re.compile(r"Traceback|\b[A-Za-z_]*(?:Error|Exception|Warning|Interrupt)\b")
SVG_NS = 'xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink"'
INKML = '<ink xmlns="http://www.w3.org/2003/InkML">{}</ink>'


def check_rule(rc: int, err: str, name: str | None = None) -> None:
    """The CLI's rule for a run that ended with ``rc`` and printed ``err`` on stderr."""
    assert rc in (0, 2), f"exit {rc}: {err}"
    assert not EXCEPTION_NAME.search(err), err
    if rc == 2:
        assert err.count("\n") == 1 and err.startswith("jaxcalli: error: "), err
        if name is not None:
            assert name in err, err


def trajectory_dict(points, duration: float, strokes=None) -> dict:
    """A minimal valid trajectory file: control points ``(n, 3)`` on clamped uniform knots."""
    points = np.asarray(points, dtype=float)
    spans = points.shape[0] - 3
    knots = duration / spans * np.concatenate([np.zeros(3), np.arange(spans + 1.0), np.full(3, float(spans))])
    return {
        "format": "jaxcalli.trajectory",
        "version": 1,
        "name": "t",
        "units": "m, s",
        "frame": "",
        "board_z": 0.0,
        "duration": duration,
        "spline": {"degree": 3, "knots": knots.tolist(), "control_points": points.tolist()},
        "problem": None,
        "pen": [],
        "strokes": strokes,
        "stats": {},
    }


def stroke_points(n: int = 12) -> np.ndarray:
    """Control points of a small plan: down onto the board, a 0.3 m stroke, up again."""
    x = np.linspace(0.2, 0.5, n)
    z = np.where((np.arange(n) > 1) & (np.arange(n) < n - 2), -0.003, 0.05)
    return np.stack([x, np.full(n, 0.5), z], axis=1)


def _deep_svg() -> str:
    return f"<svg {SVG_NS}>" + "<g>" * 100_000 + "</g>" * 100_000 + "</svg>"


def _use_ancestor() -> str:
    return (
        f'<svg {SVG_NS}><g id="layer"><path d="M0 0 L9 9" stroke="#000"/><g><use id="again" xlink:href="#layer"/></g></g></svg>'
    )


def _use_bomb() -> str:
    groups = "".join(f'<g id="g{i + 1}">' + f'<use href="#g{i}"/>' * 10 + "</g>" for i in range(8))
    return f'<svg {SVG_NS}><defs><path id="g0" d="M0 0 L1 1" stroke="#000"/>{groups}</defs><use href="#g8"/></svg>'


def _use_chain() -> str:
    chain = "".join(f'<g id="c{i + 1}"><use href="#c{i}"/></g>' for i in range(20))
    return f'<svg {SVG_NS}><defs><path id="c0" d="M0 0 L1 1" stroke="#000"/>{chain}</defs><use id="top" href="#c20"/></svg>'


def _laughs(root: str) -> str:
    ents = '<!ENTITY a "aaaaaaaaaa">' + "".join(f'<!ENTITY {chr(98 + i)} "' + f"&{chr(97 + i)};" * 10 + '">' for i in range(9))
    return f'<?xml version="1.0"?><!DOCTYPE r [{ents}]>' + root.format("&j;")


def _external(root: str, secret: Path) -> str:
    return f'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file://{secret}">]>' + root.format("&x;")


def _write_json(obj) -> str:
    return json.dumps(obj)


class Case(NamedTuple):
    """A hostile input: its file name, the command, the file's text and a fragment of the message."""

    name: str
    command: str  # "plan" or "fly"
    text: Callable[[Path], str]  # given the folder (for a secret file beside it)
    message: str


def far_trajectory() -> dict:
    pts = stroke_points()
    pts[6, 0] = 1e6  # one control point a million metres away
    return trajectory_dict(pts, 10.0)


def fast_trajectory() -> dict:
    pts = stroke_points()
    pts[6, 2] = 3.0  # a 3 m hop in a few hundred milliseconds
    return trajectory_dict(pts, 3.0)


def wide_board_trajectory() -> dict:
    """A slow, plausible flight whose input strokes span 5 m x 5 m: too big a raster."""
    pts = stroke_points()
    return trajectory_dict(pts, 60.0, strokes=[[[0.0, 0.0], [5.0, 5.0]]])


CASES = [
    Case("deep.json", "plan", lambda d: "[" * 100_000 + "]" * 100_000, "nested deeper than 64 levels"),
    Case("deep.mmah.json", "plan", lambda d: '{"medians": ' + "[" * 100_000 + "]" * 100_000 + "}", "nested deeper than 64"),
    Case("bigint.json", "plan", lambda d: '{"strokes": [{"points": [[0, 1' + "0" * 5000 + "]]}]}", "more than 4300 digits"),
    Case("deep.svg", "plan", lambda d: _deep_svg(), "nested deeper than 128 levels"),
    Case("ancestor.svg", "plan", lambda d: _use_ancestor(), '<use id="again"> refers to #layer, which contains it'),
    Case("self.svg", "plan", lambda d: f'<svg {SVG_NS}><use id="me" href="#me"/></svg>', '<use id="me"> refers to #me'),
    Case("bomb.svg", "plan", lambda d: _use_bomb(), "more than 100000 elements"),
    Case("chain.svg", "plan", lambda d: _use_chain(), "<use> references nested deeper than 16"),
    Case("laughs.svg", "plan", lambda d: _laughs(f"<svg {SVG_NS}><text>{{}}</text></svg>"), "entities expand too far"),
    Case(
        "external.svg",
        "plan",
        lambda d: _external(f'<svg {SVG_NS}><text>{{}}</text><path d="M0 0 L1 1" stroke="#000"/></svg>', d / "secret.txt"),
        "external entities are never read",
    ),
    Case(
        "deep.inkml",
        "plan",
        lambda d: INKML.format("<traceGroup>" * 100_000 + "</traceGroup>" * 100_000),
        "nested deeper than 128",
    ),
    Case("laughs.inkml", "plan", lambda d: _laughs(INKML.format("<trace>{}</trace>")), "entities expand too far"),
    Case(
        "external.inkml",
        "plan",
        lambda d: _external(INKML.format("<trace>0 0, {}</trace>"), d / "secret.txt"),
        "external entities are never read",
    ),
    Case("deep.trajectory.json", "fly", lambda d: "[" * 100_000 + "]" * 100_000, "nested deeper than 64 levels"),
    Case("far.trajectory.json", "fly", lambda d: _write_json(far_trajectory()), "spans 6.6"),
    Case("fast.trajectory.json", "fly", lambda d: _write_json(fast_trajectory()), "accelerates at up to"),
    Case("long.trajectory.json", "fly", lambda d: _write_json(trajectory_dict(stroke_points(), 1e6)), "lasts 1e+06 s"),
    Case("board.trajectory.json", "fly", lambda d: _write_json(wide_board_trajectory()), "the ink raster would be"),
]
SECRET = "the content of a file the input must never read"


def write_cases(folder: Path) -> dict[str, Path]:
    """Write every case (and the secret file the external entities point at) into ``folder``."""
    (folder / "secret.txt").write_text(SECRET, encoding="utf-8")
    out = {}
    for c in CASES:
        f = folder / c.name
        f.write_text(c.text(folder), encoding="utf-8")
        out[c.name] = f
    return out
