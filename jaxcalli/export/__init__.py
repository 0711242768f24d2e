"""Exports that flight stacks read: Crazyflie polynomials, setpoint streams, Skybrush shows.

Pure numpy/scipy on a :class:`~jaxcalli.trajectory.Trajectory` (docs/export.md)::

    from jaxcalli.export import ExportOptions, build_exports, write_exports

    files = build_exports([traj], ["光"], ExportOptions(formats=("crazyflie", "setpoints", "skyc")))
    write_exports(files, "flight")  # 光.crazyflie.csv, 光.setpoints.csv, 光.skyc

Modules: :mod:`~.pieces` (piecewise polynomials in local time), :mod:`~.placement` (board
pose), :mod:`~.crazyflie` (CSV, uploads, compressed size), :mod:`~.refit` (``--max-pieces``),
:mod:`~.split` (``--split-strokes``), :mod:`~.setpoints`, :mod:`~.skyc`, :mod:`~.checks` (read
back before writing), :mod:`~.files` (all of it for a set of trajectories), :mod:`~.cli`.
Names are imported on first use, so that ``jaxcalli --help`` does not import numpy.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> module (relative to this package)
_EXPORTS = {
    "ExportOptions": "files",
    "FORMATS": "files",
    "build_exports": "files",
    "write_exports": "files",
    "Pieces": "pieces",
    "spline_pieces": "pieces",
    "evaluate_pieces": "pieces",
    "contact_intervals": "pieces",
    "Pose": "placement",
    "place_side_by_side": "placement",
    "crazyflie_csv": "crazyflie",
    "crazyflie_stats": "crazyflie",
    "encode_compressed": "crazyflie",
    "Refit": "refit",
    "ToleranceError": "refit",
    "stroke_windows": "split",
    "setpoint_table": "setpoints",
    "setpoints_csv": "setpoints",
    "show_json": "skyc",
    "skyc_bytes": "skyc",
    "ExportCheckError": "checks",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'jaxcalli.export' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value
