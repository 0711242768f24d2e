"""Every limit jaxcalli puts on its inputs, in one place, with the reason for its value.

Each is checked *before* the work it bounds (bytes before parsing, nesting before a recursive
parser, counts before per-point work, extent and duration before allocating a flight or a
raster), and breaking one is an :class:`~jaxcalli.errors.InputError` (a ``SourceError`` or
``TrajectoryFileError`` for files) whose one-line message gives the figure and the limit.
``docs/limits.md`` lists them for users; ``tests/test_limits.py`` keeps the two in step.

With these limits every command stays under the memory budget stated in ``docs/limits.md``
(3 GiB of address space, ``RLIMIT_AS``), tested by ``tests/test_hostile_budget.py``.
"""

from __future__ import annotations

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_SVG_BYTES",
    "MAX_POINTS",
    "MAX_STROKES",
    "MAX_COORDINATE",
    "MIN_FRAME_SIDE",
    "MAX_TURNING_POINTS",
    "MAX_SPANS",
    "MAX_JSON_DEPTH",
    "MAX_XML_DEPTH",
    "MAX_USE_DEPTH",
    "MAX_SVG_ELEMENTS",
    "MAX_OUTLINE_WORK",
    "MAX_TRAJECTORY_BYTES",
    "MAX_FLIGHT_DURATION_S",
    "MAX_FLIGHT_EXTENT_M",
    "MAX_FLIGHT_SPEED_M_S",
    "MAX_FLIGHT_ACCEL_M_S2",
    "MAX_FLIGHT_SAMPLES",
    "MAX_BOARD_PIXELS",
    "BOARD_CROP_MARGIN_M",
]

# ----------------------------------------------------------------------------- handwriting files

#: Largest handwriting file read, bytes: far above any real character (a KanjiVG file is ~3 kB,
#: a minute of 200 Hz tablet ink ~0.5 MB), far below a 10-million-point file (>= 40 MB).
MAX_FILE_BYTES = 16 * 2**20
#: Largest SVG file, bytes: svgelements parses in pure Python (about 1 s a MiB).
MAX_SVG_BYTES = 4 * 2**20
#: Most points one character may have in all (a tablet at 200 Hz writing for 40 minutes).
MAX_POINTS = 500_000
#: Most strokes one character (or one trajectory file's ``strokes``) may have.
MAX_STROKES = 1_000
#: Largest absolute coordinate (and ink width) in source units: anything bigger is a corrupt file.
MAX_COORDINATE = 1e9
#: Smallest side of a source's frame (its larger side), source units: the layout scales the frame
#: to the box, and a frame of 1e-300 would send every point to infinity.
MIN_FRAME_SIDE = 1e-6
#: Most turning points of one stroke (split-and-merge): the most complex KanjiVG characters
#: have about 120 in all; each becomes a waypoint of the plan, and the merge pass is quadratic.
MAX_TURNING_POINTS = 5_000
#: Most spline spans of one plan (the planner's default is about two a waypoint, or one every
#: 0.5 s): the default solvers (banded, interior point) are O(m) in time and memory, but a dense
#: solver asked for explicitly (kkt, elimination, proxsuite) needs m^2 floats, 2 GiB a matrix at
#: the limit; the most complex KanjiVG character needs about 300, the 16-character line of the
#: scale benchmark 12,100. Checked by the planner before anything is built.
MAX_SPANS = 16_000
#: Deepest nesting of JSON arrays and objects: jaxcalli JSON needs 4 levels, Make Me a Hanzi 4, a
#: trajectory file 5; Python's JSON parser recurses and fails near 1,000.
MAX_JSON_DEPTH = 64
#: Deepest nesting of XML elements, counted after SVG ``<use>`` references are followed: real
#: drawings stay under 30; the SVG reader and serialiser recurse once a level.
MAX_XML_DEPTH = 128
#: Most ``<use>`` references on one chain (a use of a symbol that uses another ...): real files need 1-3.
MAX_USE_DEPTH = 16
#: Most SVG elements once ``<use>`` references are followed: a 4 MiB drawing holds about 50,000;
#: a small file of uses of uses can ask for billions (the "billion laughs" of SVG).
MAX_SVG_ELEMENTS = 100_000
#: Most (median point, outline segment) distances measured for Make Me a Hanzi widths in one file:
#: real characters need about 10^4; 10^8 takes about a second.
MAX_OUTLINE_WORK = 10**8

# ----------------------------------------------------------------------------- trajectory files

#: Largest trajectory file read, bytes: a plan of a 500,000-point character writes about 40 MB
#: (its strokes, indented); real plans are 50 kB to 2 MB.
MAX_TRAJECTORY_BYTES = 64 * 2**20

# ----------------------------------------------------------------------------- flights

#: Longest trajectory flown, s: a 1 kg quadrotor's battery lasts 10-20 minutes; at 200 Hz an
#: hour is 720,000 steps, about 160 MB of flight records.
MAX_FLIGHT_DURATION_S = 3600.0
#: Largest extent (the side of the box holding the tip's path), m: the paper writes 1 m
#: characters in a motion-capture room of a few metres; 50 m leaves room for a long shared board
#: and refuses wrong units (millimetres read as metres) and corrupt control points.
MAX_FLIGHT_EXTENT_M = 50.0
#: Highest peak speed flown, m/s: a 1 kg quadrotor with a brush on a bearing flies at most about
#: 20 m/s; plans write at 0.1-0.5 m/s.
MAX_FLIGHT_SPEED_M_S = 20.0
#: Highest peak acceleration flown, m/s^2 (5 g): the paper's vehicle has about 3 g of thrust, so
#: no plan beyond this can be followed in any direction.
MAX_FLIGHT_ACCEL_M_S2 = 50.0
#: Most simulation steps in one call, summed over the UAVs flown together (each padded to the
#: longest): about 700 B a step (records, references and their copies), so 1.5 million steps
#: take about 1 GB: two one-hour flights at 200 Hz, or twenty of six minutes.
MAX_FLIGHT_SAMPLES = 1_500_000
#: Most pixels of one ink raster (about 70 B a pixel while the ink is measured, 0.7 GB): a
#: 3 m x 3 m board, or 6 shared 1 m character boxes in a row, at 1 px/mm.
MAX_BOARD_PIXELS = 10_000_000
#: How far beyond the planned ink (input strokes and planned contact) the raster reaches for ink
#: the flight lays elsewhere, m; contact farther away is counted, not drawn.
BOARD_CROP_MARGIN_M = 0.1
