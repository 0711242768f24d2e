"""Crazyflie / Crazyswarm2 polynomial trajectories: the CSV, upload counts and the compressed size.

The CSV is the format of uav_trajectories and Crazyswarm2's ``crazyflie_py/uav_trajectory.py``:
a header line ``duration,x^0,...,x^7,y^0,...,y^7,z^0,...,z^7,yaw^0,...,yaw^7``, then one row a
piece: its duration (s) and 8 coefficients per axis in ascending powers of the time since the
piece started (a cubic piece padded with zeros), yaw 0. Crazyswarm2 reads it with
``numpy.loadtxt(f, delimiter=",", skiprows=1, usecols=range(33), ndmin=2)`` and evaluates each
axis by Horner's rule. Numbers are written with 17 significant digits, so the text reads back
to the very same float64 values.

The firmware (``pptraj.h``, ``docs/functional-areas/trajectory_formats.md``) holds 4096 bytes of
trajectory memory: 31 raw pieces (132 bytes each: 33 float32). Its compressed format
(``pptraj_compressed.c``) stores an 8-byte start point (int16 mm, yaw in 1/10 degree), then per
piece a 3-byte header (2 bits per axis: constant, linear, cubic or degree-7 Bezier; uint16
duration in ms) and the int16-mm Bezier control points without the first, and ends with a
zero-duration header. :func:`encode_compressed` writes it (break times rounded to the ms, so no
drift accumulates); its length is the size printed.
"""

from __future__ import annotations

import io
import math
import struct
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from .pieces import Pieces

__all__ = [
    "HEADER",
    "MEMORY_BYTES",
    "PIECES_PER_UPLOAD",
    "CrazyflieStats",
    "crazyflie_csv",
    "crazyflie_stats",
    "encode_compressed",
    "read_csv_pieces",
]

SIZE = 8  # coefficients per axis (PP_SIZE: degree 7)
HEADER = "duration," + ",".join(f"{axis}^{k}" for axis in ("x", "y", "z", "yaw") for k in range(SIZE))
MEMORY_BYTES = 4096
RAW_PIECE_BYTES = 132
PIECES_PER_UPLOAD = MEMORY_BYTES // RAW_PIECE_BYTES  # 31
_DEGREE_OF_TYPE = {0: 0, 1: 1, 2: 3, 3: 7}  # storage type -> polynomial degree of its stored control points (pptraj_compressed.c)


class CrazyflieStats(NamedTuple):
    """What the firmware makes of the pieces.

    Attributes:
        pieces: number of pieces.
        uploads: 4 KB uploads of raw pieces (31 each).
        compressed_bytes: size in the compressed format, or None if it cannot hold them.
        compressed_note: why not (empty otherwise).
    """

    pieces: int
    uploads: int
    compressed_bytes: int | None
    compressed_note: str


def _padded(pieces: Pieces) -> np.ndarray:
    """``(P, 3, 8)`` coefficients, zero padded to degree 7."""
    if pieces.degree > SIZE - 1:
        raise InputError(f"the Crazyflie takes polynomials of degree <= {SIZE - 1}, got {pieces.degree}")
    out = np.zeros((pieces.count, 3, SIZE))
    out[:, :, : pieces.degree + 1] = pieces.coefficients
    return out


def crazyflie_csv(pieces: Pieces) -> str:
    """The CSV text (world frame, yaw 0) of ``pieces``."""
    c = _padded(pieces)
    rows = np.concatenate([pieces.durations[:, None], c.reshape(pieces.count, 3 * SIZE), np.zeros((pieces.count, SIZE))], axis=1)
    body = "\n".join(",".join(_number(v) for v in row) for row in rows)
    return HEADER + "\n" + body + "\n"


def _number(value: float) -> str:
    return "0" if value == 0 else f"{value:.17g}"


def read_csv_pieces(text: str) -> Pieces:
    """Parse the CSV as Crazyswarm2 does (``loadtxt``, ``skiprows=1``, ``usecols=range(33)``): degree-7 pieces."""
    try:
        data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, usecols=range(4 * SIZE + 1), ndmin=2)
    except ValueError as exc:
        raise InputError(f"Crazyflie CSV does not parse: {exc}") from None
    return Pieces(data[:, 0].copy(), data[:, 1 : 1 + 3 * SIZE].reshape(-1, 3, SIZE).copy())


def _bezier(coefficients: np.ndarray, duration: float, degree: int) -> np.ndarray:
    """Bezier control points ``(degree + 1,)`` of one axis' polynomial on ``[0, duration]``."""
    a = np.array([coefficients[k] * duration**k for k in range(degree + 1)])  # in s = tau / duration
    return np.array([sum(math.comb(i, k) / math.comb(degree, k) * a[k] for k in range(i + 1)) for i in range(degree + 1)])


def _storage_type(coefficients: np.ndarray, duration: float) -> int:
    """The smallest of constant, linear, cubic, degree 7 that holds the axis to 1e-9 m."""
    scaled = np.abs(coefficients * duration ** np.arange(coefficients.shape[0]))
    for kind, degree in _DEGREE_OF_TYPE.items():
        if np.all(scaled[degree + 1 :] <= 1e-9):
            return kind
    return 3


def encode_compressed(pieces: Pieces) -> bytes:
    """The firmware's compressed trajectory (yaw constant 0); :class:`InputError` if it cannot hold them."""
    c = _padded(pieces)
    ends_ms = np.rint(pieces.starts * 1000.0).astype(np.int64)
    durations_ms = np.diff(ends_ms)
    if np.any(durations_ms < 1) or np.any(durations_ms > 0xFFFF):
        raise InputError("a piece is shorter than 1 ms or longer than 65.535 s")
    start = np.rint(c[0, :, 0] * 1000.0)
    out = bytearray(_int16s(list(start) + [0.0]))
    for i in range(pieces.count):
        header, body = 0, []
        for axis in range(3):
            kind = _storage_type(c[i, axis], pieces.durations[i])
            header |= kind << (2 * axis)
            if kind:
                body += list(_bezier(c[i, axis], pieces.durations[i], _DEGREE_OF_TYPE[kind])[1:] * 1000.0)
        out += struct.pack("<BH", header, int(durations_ms[i])) + _int16s(np.rint(body))
    out += struct.pack("<BH", 0, 0)
    return bytes(out)


def _int16s(values) -> bytes:
    values = [int(v) for v in values]
    if any(v < -0x8000 or v > 0x7FFF for v in values):
        raise InputError("a coordinate is beyond the +-32.767 m of int16 millimetres")
    return struct.pack(f"<{len(values)}h", *values)


def crazyflie_stats(pieces: Pieces) -> CrazyflieStats:
    """Piece count, 4 KB uploads of raw pieces and the compressed size."""
    try:
        size, note = len(encode_compressed(pieces)), ""
    except InputError as exc:
        size, note = None, str(exc)
    return CrazyflieStats(pieces.count, math.ceil(pieces.count / PIECES_PER_UPLOAD), size, note)
