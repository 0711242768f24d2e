"""What the pad's server does, without the web: plan, simulate the ink, save; thread-safe.

:class:`PadService` answers validated requests (:class:`~jaxcalli.pad.protocol.PadRequest`) with
the library pipeline (:func:`jaxcalli.plan_characters`, several characters as one batch) and the
flight simulator (:func:`jaxcalli.sim.fly_trajectories_full`). One lock serialises the JAX work,
so concurrent requests queue instead of competing for the CPU and for the compilation caches; the
web layer calls these methods from worker threads, so its event loop stays free.

Plans are kept in a small least-recently-used cache keyed by the request digest: the ink request
after a plan, and a save after a plan, reuse it instead of planning again (planning is
deterministic, so a cached plan is the plan). Saving writes ``NAME.strokes.json`` (the jaxcalli JSON
that ``jaxcalli plan`` reads) and ``NAME.trajectory.json`` for every character of the request as
one :class:`~jaxcalli._files.OutputSet`: all files appear, or none, and a failed plan writes nothing.
"""

from __future__ import annotations

import dataclasses
import json
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

from .._atomic import atomic_write_text
from .._files import OutputSet
from ..layout import LayoutOptions
from ..options import PlanOptions, TimingOptions
from ..trajectory import write_trajectory
from .answer import ink_answer, plan_answer
from .protocol import MAX_BODY_BYTES, MAX_CHARACTERS, OPTION_RANGES, PadRequest, PadRequestError

__all__ = ["FLIGHT_BUCKET_S", "MAX_INK_DURATION_S", "PadService", "bucketed_flight_options"]

#: Longest plan whose flight the pad simulates for the ink, s.
MAX_INK_DURATION_S = 600.0
#: Simulated flights are padded (hovering at the end) to a multiple of this length, s, so that
#: characters of similar duration share one compiled simulation instead of compiling their own.
FLIGHT_BUCKET_S = 10.0


class _Entry(NamedTuple):
    characters: tuple
    options: PlanOptions
    plans: list
    answer: dict
    ink: dict | None = None


def bucketed_flight_options(durations: list[float], base):
    """``base`` (a :class:`~jaxcalli.sim.FlightOptions`) with ``hover_after_s`` lengthened so the
    longest flight's sample count (as :func:`jaxcalli.sim.reference_from_trajectory` counts it) is
    a multiple of :data:`FLIGHT_BUCKET_S` seconds of samples."""
    dt = 1.0 / base.rate_hz
    after = round(base.hover_after_s / dt)
    n = round(base.hover_before_s / dt) + math.floor(max(durations) / dt + 1e-9) + 1 + after
    bucket = round(FLIGHT_BUCKET_S / dt)
    padded = -(-n // bucket) * bucket
    return base._replace(hover_after_s=(after + padded - n) * dt)


class PadService:
    """Plans, ink and files for the pad (see the module doc).

    Args:
        out_dir: where :meth:`save` writes.
        options: the base :class:`~jaxcalli.PlanOptions` (from ``jaxcalli pad``'s command line);
            the page's options (box, writing speed, re-segmentation, max acceleration) change it.
        cache_size: plans kept for :meth:`ink` and :meth:`save`.
        planner: the planning function (``jaxcalli.plan_characters``; tests may pass another).
    """

    def __init__(
        self, out_dir, options: PlanOptions = PlanOptions(), *, cache_size: int = 16, planner: Callable[..., list] | None = None
    ):
        self.out = Path(out_dir)
        self.base = options
        self._planner = planner
        self._lock = threading.Lock()
        self._cache: OrderedDict[str, _Entry] = OrderedDict()
        self._cache_size = cache_size

    # ------------------------------------------------------------------ options

    def defaults(self) -> dict:
        """What the page needs to start: its options' defaults and ranges, the limits, the folder."""
        o = self.base
        layout = o.layout or LayoutOptions()
        return {
            "options": {
                "box": layout.box,
                "writing_speed": o.path.writing_speed,
                "resegment": o.timing is not None,
                "max_accel": None if o.bounds is None else o.bounds.max_accel,
            },
            "ranges": {k: {"min": lo, "max": hi, "unit": u} for k, (lo, hi, u) in OPTION_RANGES.items()},
            "limits": {"characters": MAX_CHARACTERS, "body_bytes": MAX_BODY_BYTES},
            "out": str(self.out),
        }

    def options_for(self, page: dict) -> PlanOptions:
        """The base options with the page's changes (see :mod:`jaxcalli.pad.protocol`)."""
        o = self.base
        try:
            layout = o.layout or LayoutOptions()
            if "box" in page:
                layout = layout.replace(box=page["box"])
            path = o.path.replace(writing_speed=page["writing_speed"]) if "writing_speed" in page else o.path
            timing = o.timing
            if "resegment" in page:
                timing = (o.timing or TimingOptions()) if page["resegment"] else None
            bounds = o.bounds
            if "max_accel" in page:
                from ..bounds import BoundSpec

                bounds = dataclasses.replace(o.bounds or BoundSpec(), max_accel=page["max_accel"])
            return o.replace(layout=layout, path=path, timing=timing, bounds=bounds)
        except ValueError as e:  # InputError from the option types
            raise PadRequestError(f"options: {e}") from None

    # ------------------------------------------------------------------ work

    def _plan_entry(self, request: PadRequest) -> tuple[_Entry, bool]:
        """The cached entry of ``request``, or a new plan; call with the lock held."""
        entry = self._cache.get(request.key)
        if entry is not None:
            self._cache.move_to_end(request.key)
            return entry, True
        options = self.options_for(request.options)
        planner = self._planner
        if planner is None:
            from ..pipeline import plan_characters

            planner = plan_characters
        t0 = time.perf_counter()
        plans = planner(list(request.characters), options, names=[c.name for c in request.characters])
        t1 = time.perf_counter()
        layout = options.layout or LayoutOptions()  # options_for always sets it
        answers = [plan_answer(p, c, layout) for p, c in zip(plans, request.characters)]
        answer = {
            "id": request.key,
            "plans": answers,
            "options": options.to_dict(),
            "seconds": {"plan": t1 - t0, "answer": time.perf_counter() - t1},
        }
        entry = _Entry(request.characters, options, plans, answer)
        self._cache[request.key] = entry
        while len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return entry, False

    def plan(self, request: PadRequest) -> dict:
        """Plan the request's characters (one batch); the answer of :func:`~jaxcalli.pad.answer.plan_answer`
        for each, the request's ``id`` (for :meth:`ink`), and ``seconds`` (plan, answer)."""
        with self._lock:
            entry, cached = self._plan_entry(request)
        return {**entry.answer, "cached": cached}

    def ink(self, plan_id: Any) -> dict:
        """Fly the plans of an earlier :meth:`plan` (all UAVs at once) and answer their ink."""
        if not isinstance(plan_id, str):
            raise PadRequestError('"id" must be the id of a plan from /api/plan')
        with self._lock:
            entry = self._cache.get(plan_id)
            if entry is None:
                raise PadRequestError("no plan with this id (it was not made, or is no longer kept): plan again", 404)
            ink = entry.ink
            if ink is None:
                ink = self._fly(entry)
                self._cache[plan_id] = entry._replace(ink=ink)
            return ink

    def _fly(self, entry: _Entry) -> dict:
        from ..sim import FlightOptions, fly_trajectories_full

        trajs = [p.trajectory for p in entry.plans]
        longest = max(t.duration for t in trajs)
        if longest > MAX_INK_DURATION_S:
            raise PadRequestError(
                f"the plan takes {longest:.0f} s; the pad simulates flights up to "
                f"{MAX_INK_DURATION_S:.0f} s (write faster or with fewer strokes)",
                422,
            )
        flight = bucketed_flight_options([t.duration for t in trajs], FlightOptions(figures=False))
        t0 = time.perf_counter()
        results = fly_trajectories_full(trajs, None, flight, names=[p.name for p in entry.plans])
        seconds = time.perf_counter() - t0
        layout = entry.options.layout or LayoutOptions()  # options_for always sets it
        ink = [ink_answer(r, c, layout) for r, c in zip(results, entry.characters)]
        return {"id": entry.answer["id"], "ink": ink, "seconds": {"fly": seconds}}

    def save(self, request: PadRequest) -> dict:
        """Plan (or reuse the cached plan) and write every character's two files as one set."""
        with self._lock:
            entry, cached = self._plan_entry(request)
            names = [p.name for p in entry.plans]
            with OutputSet(self.out) as out:
                for doc, plan in zip(request.documents, entry.plans):
                    strokes, trajectory = (
                        self._inside(out.tmp, f"{plan.name}.{kind}.json") for kind in ("strokes", "trajectory")
                    )
                    atomic_write_text(strokes, json.dumps(doc, ensure_ascii=False, indent=1) + "\n")
                    write_trajectory(plan.trajectory, trajectory)
                paths = out.commit()
        return {"id": request.key, "names": names, "files": [str(p) for p in paths], "cached": cached}

    @staticmethod
    def _inside(folder: Path, file_name: str) -> Path:
        """``folder / file_name``, refusing any name that would resolve outside ``folder``."""
        path = folder / file_name
        if path.resolve().parent != folder.resolve():
            raise PadRequestError(f"the name {file_name!r} would leave the output folder", 400)
        return path
