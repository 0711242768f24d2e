"""The result of a re-segmentation, the same for every optimiser."""

from __future__ import annotations

from typing import NamedTuple

from jax import Array

from ..status import Status

__all__ = ["ResegmentResult"]


class ResegmentResult(NamedTuple):
    """Result of :func:`~jaxcalli.timing.resegment` (a pytree; inside :func:`jaxcalli.plan_batch`'s
    ``vmap``-ed program every field carries a batch axis).

    Attributes:
        durations: ``(S,)`` final durations, s (0 for padded segments).
        initial_durations: ``(S,)`` the durations it started from: the given ones projected onto
            the feasible set (unchanged when all are at least ``min_segment_time``), s.
        value: ``()`` ``f`` at the final durations, without the time cost (m^2).
        initial_value: ``()`` ``f`` at the initial durations (m^2).
        objective: ``()`` the minimised objective, ``f`` plus ``k_T sum(T)`` in free mode.
        grad: ``(S,)`` full gradient ``df/dT`` at the final durations (m^2/s), by ``gradient``.
        iterations: ``()`` iterations taken.
        status: ``()`` int32 :class:`~jaxcalli.status.Status` code (``Status.describe(status)``).
        evaluations: ``()`` QP solves of ``f`` (line-search trials, and each gradient's solves:
            1 for AD, 2 for the envelope formula, ``S + 1`` forward and ``2 S`` central differences).
        history_value: ``(max_iter + 1,)`` objective per iteration (entry 0: start), NaN after
            the last.
        history_grad_norm: ``(max_iter + 1,)`` the stationarity measure of the stopping test per
            iteration, NaN after.
        history_step: ``(max_iter + 1,)`` accepted step size per iteration (entry 0: NaN).
        tracking: ``()`` the tracking term ``w P`` at the final durations (m^2,
            :mod:`jaxcalli.timing.tracking`); 0 when ``TimingOptions.tracking_weight`` is 0. With
            it, ``value`` is still ``f`` alone, ``objective`` and ``grad`` those of ``f + w P``.
    """

    durations: Array
    initial_durations: Array
    value: Array
    initial_value: Array
    objective: Array
    grad: Array
    iterations: Array
    status: Array
    evaluations: Array
    history_value: Array
    history_grad_norm: Array
    history_step: Array
    tracking: Array = 0.0  # type: ignore[assignment]

    @property
    def converged(self) -> Array:
        """True where the stop was a convergence test (not the cap or a failed line search)."""
        s = self.status
        return (s == Status.STALLED) | (s == Status.GRADIENT_SMALL) | (s == Status.CONVERGED)
