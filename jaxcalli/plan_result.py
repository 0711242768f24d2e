"""What the planning loop makes of a character: its :class:`Plan` or its :class:`PlanFailure`, the
check that decides between them (:func:`check_step`) and the messages that report them. Shared by
:mod:`jaxcalli.pipeline` (the loop) and :mod:`jaxcalli.scale_search` (the time scale of bounded plans)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .errors import PlanCheckError
from .options import PlanOptions
from .path import PlanCheck, Waypoints, check_plan
from .plan_step import Prepared, Step
from .strokes import Character
from .trajectory import Trajectory

__all__ = ["Plan", "PlanFailure", "check_failure", "check_step", "labelled", "planned_message"]


class Plan(NamedTuple):
    """One planned character.

    Attributes:
        name: the output name (safe as a file name; unique within one :func:`plan_characters` call).
        label: where the character came from, for messages (a file, or ``'光'``).
        trajectory: the plan; its ``stats`` hold the planner's figures plus the check's
            (``ink_error_m``, ``min_transit_height_m``), ``time_scale`` (how much slower than the
            path's times it was planned) and ``times`` (``"re-segmented"`` or ``"path times"``).
        board: the character on the board, in metres.
        waypoints: the waypoints with the times actually planned (re-segmented when they were).
        check: :func:`~jaxcalli.path.check_plan` of the trajectory.
    """

    name: str
    label: str
    trajectory: Trajectory
    board: Character
    waypoints: Waypoints
    check: PlanCheck


class PlanFailure(NamedTuple):
    """A character that could not be planned: its ``name``, ``label`` and the ``error`` (a
    :class:`~jaxcalli.errors.JaxcalliError` whose message starts with the label)."""

    name: str
    label: str
    error: BaseException

    @property
    def reason(self) -> str:
        """The error's class name (``"PlanCheckError"``, ``"InfeasibleError"``, ...)."""
        return type(self.error).__name__

    @property
    def message(self) -> str:
        """The error's message on one line."""
        return " ".join(str(self.error).split()) or self.reason


def labelled(error: BaseException, label: str) -> BaseException:
    """``error`` with its message starting with ``label`` (the same object, its class kept)."""
    if not str(error).startswith(label):
        error.args = (f"{label}: {error}",)
    return error


def check_step(
    prep: Prepared, traj: Trajectory, step: Step, options: PlanOptions, sample_step: float = 2e-3
) -> tuple[Plan | None, PlanCheck]:
    """:func:`~jaxcalli.path.check_plan` of one trajectory: ``(Plan or None when it fails, PlanCheck)``;
    the plan's stats get the check's figures and the step's time scale. ``sample_step`` (s): the
    check's sampling interval (a plan stretched ``k`` times can be sampled ``k`` times more sparsely)."""
    assert traj.problem is not None  # the planner always writes the problem block
    used = prep.waypoints.retimed(np.asarray(traj.problem["waypoints"]["t"]))
    chk = check_plan(traj, prep.board, used, options.path, step=sample_step)
    if not chk.ok:
        return None, chk
    stats = {
        **traj.stats,
        "ink_error_m": chk.ink_error,
        "min_transit_height_m": chk.min_transit_height,
        "time_scale": step.slow,
        "times": step.label,
    }
    if "resegment" in stats:  # the block last, as the files have always had it
        stats["resegment"] = stats.pop("resegment")
    return Plan(prep.name, prep.label, traj.replace(stats=stats), prep.board, used, chk), chk


def planned_message(name: str, traj: Trajectory, chk: PlanCheck, label: str, seconds: float) -> str:
    transit = f"lowest transit {chk.min_transit_height * 1e3:.0f} mm" if np.isfinite(chk.min_transit_height) else "no transit"
    return (
        f"{name}: {traj.duration:.1f} s ({label}), pen-down path within {chk.ink_error * 1e3:.1f} mm "
        f"of the strokes, {transit}, peak |a| (norm) {traj.stats['peak_acceleration_norm_m_per_s2']:.2f} m/s² ({seconds:.1f} s)"
    )


def check_failure(prep: Prepared, chk: PlanCheck, options: PlanOptions) -> PlanCheckError:
    advice = (
        "a smaller jerk weight (PlanOptions.w_g), lower speeds (PathOptions.writing_speed, PathOptions.transit_speed, "
        "PathOptions.vertical_speed)" + (" or looser bounds (PlanOptions.bounds)" if options.bounds is not None else "")
    )
    return PlanCheckError(f"{prep.label}: the plan fails its checks: {'; '.join(chk.messages)} (try {advice})")
