"""Golden files: the pipeline writes the same trajectories as the CLI did before the layout change.

``tests/data/golden/`` holds trajectory files written by ``jaxcalli write`` / ``jaxcalli plan``
(commit 698c559, before the pipeline moved into the library) for the test characters and files:
``fixed__*`` with ``--no-resegment``, ``reseg__*`` with the default re-segmentation (today's
``method="gradient"``), ``bounded__*`` with ``--max-accel 0.05 --no-resegment``, ``batch4__*``
from ``jaxcalli write 一马当先`` (re-segmented in one batched call). Each is planned again with
:func:`jaxcalli.plan_characters` and compared field by field: control points and waypoint times
to 1e-9 (m, s), every number in ``stats`` to 1e-9 relative, the rest exactly.

The fast cases run by default; ``JAXCALLI_GOLDEN=all`` runs every file (slow: about a minute).
"""

import gzip
import json
import math
import os
from pathlib import Path

import pytest

import jaxcalli as jc
from jaxcalli.trajectory import trajectory_to_dict

DATA = Path(__file__).parent / "data"
GOLDEN = DATA / "golden"
FILES = {"tablet": "tablet.json", "ma": "ma.json", "drawing": "drawing.svg", "pen": "pen.inkml"}
FAST = {"fixed__光", "fixed__drawing", "fixed__pen", "reseg__一", "reseg__tablet", "bounded__一"}
CASES = sorted(f.name.removesuffix(".trajectory.json.gz") for f in GOLDEN.glob("*.gz"))
SELECTED = CASES if os.environ.get("JAXCALLI_GOLDEN") == "all" else sorted(FAST)


def _options(mode: str) -> jc.PlanOptions:
    if mode == "fixed":
        return jc.PlanOptions(timing=None)
    if mode == "bounded":  # recorded with proxsuite, then the only bounded solver
        return jc.PlanOptions(timing=None, bounds=jc.BoundSpec(max_accel=0.05), solver="proxsuite")
    return jc.PlanOptions(timing=jc.TimingOptions(method="gradient"))


def _source(name: str):
    return DATA / FILES[name] if name in FILES else name


def _compare(got, want, where="", rtol=1e-9):
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) >= set(want), f"{where}: keys {sorted(set(want) - set(got))} missing"
        for k in want:
            _compare(got[k], want[k], f"{where}.{k}", rtol)
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{where}: length {len(got)} != {len(want)}"
        for i, (g, w) in enumerate(zip(got, want)):
            _compare(g, w, f"{where}[{i}]", rtol)
    elif isinstance(want, float) and not isinstance(want, bool):
        assert isinstance(got, (int, float)), f"{where}: {got!r} is not a number"
        assert math.isclose(got, want, rel_tol=rtol, abs_tol=rtol), f"{where}: {got!r} != {want!r}"
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


RENAMED = {"proxsuite_iterations": "qp_iterations"}  # stats.bounds keys renamed since (same values)


def _renamed(d):
    if isinstance(d, dict):
        return {RENAMED.get(k, k): _renamed(v) for k, v in d.items()}
    return d


def _golden(case: str) -> dict:
    with gzip.open(GOLDEN / f"{case}.trajectory.json.gz", "rt", encoding="utf-8") as f:
        return _renamed(json.load(f))


@pytest.mark.parametrize("case", [c for c in SELECTED if not c.startswith("batch4__")])
def test_single_plans_are_unchanged(case):
    mode, name = case.split("__")
    plan = jc.plan_character(_source(name), _options(mode), name=name)
    _compare(trajectory_to_dict(plan.trajectory), _golden(case), case)


@pytest.mark.skipif(os.environ.get("JAXCALLI_GOLDEN") != "all", reason="slow: set JAXCALLI_GOLDEN=all")
def test_batched_plans_are_unchanged():
    plans = jc.plan_characters(list("一马当先"), _options("reseg"))
    for plan in plans:
        case = f"batch4__{plan.name}"
        _compare(trajectory_to_dict(plan.trajectory), _golden(case), case)
