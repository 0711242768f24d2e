"""The bounded interior-point QP (``solver="interior"``) against an independent dense reference.

Only the public call ``jaxcalli.qp.solve(..., solver="interior", bounds=..., velocity=...)`` and the
fields of its :class:`~jaxcalli.qp.QPSolution` are used. The reference is built here from the dense
pieces: ``qp_data`` (P, q, c, A, b) and the unit derivative maps (bound rows: acceleration control
points ``1 .. m - 1`` times ``alpha**2``, velocity control points ``2 .. m - 1`` times ``alpha``,
``alpha = m / T``). Each axis is solved by plain proxsuite (dense) and then polished in numpy: the
equality QP on proxsuite's active set by one dense KKT solve, the set corrected until the point is
primal and dual feasible (a primal-dual active-set method), with iterative refinement in long
double, so the reference is exact to rounding and carries no solver tolerance. Its stationarity is
checked before it is used.

Compiled shapes (each new one costs a compilation): 12 spans / 8 waypoints without velocity rows
(most cases and the gradient), 40 spans / 12 waypoints and 4 spans / 5 waypoints with velocity rows.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from proxsuite import proxqp

import jaxcalli as jc
from jaxcalli.bounds import Bounds
from jaxcalli.objective import qp_data
from jaxcalli.spline import derivative_maps_unit
from jaxcalli.status import Status

SOLVED = int(Status.SOLVED)
INF = math.inf

# (spans, waypoints) of the compiled shapes
MAIN = (12, 8)
LARGE = (40, 12)
SMALL = (4, 5)

VALUE_RTOL = 1e-9
"""The optimal value, relative: the reference is exact to rounding, the interior point is polished
on its active set (measured: below 1e-13)."""

X_ATOL = 1e-9
"""Control points in metres (the curves are O(1) m). A solve exact to rounding is off by at most
~eps times the condition number of the (equilibrated) KKT matrix on the active set, below 1e5 in
the cases here: ~2e-11 relative. The library's own ``solver="proxsuite"`` meets the reference to
3e-13 m on the 40-span cases (measured, not asserted here), and the interior point's polish is
documented as exact to rounding: 1e-9 m leaves 50x head room above the rounding bound."""

Z_RTOL = 1e-8
"""Bound multipliers (SI), relative to the largest one of the axis: by the same bound as ``X_ATOL``
(the proxsuite path meets the reference to 1.5e-12 relative)."""

ROW_RTOL = 1e-10
"""Feasibility of the bound rows, relative to ``1 + |bound|`` in SI units (measured: ~1e-14)."""

MARGIN = 1e-6
"""Strict complementarity asked of a case whose active set and multipliers are compared: every
active row has ``|z| >= MARGIN max |z|``, every inactive row a slack ``>= MARGIN (1 + |bound|)``."""


# --- problems ---------------------------------------------------------------------------------------


def curve_problem(seed, shape, duration=None):
    """Waypoints on a random smooth curve (three harmonics per axis), random times and weights."""
    spans, n = shape
    rng = np.random.default_rng(seed)
    k = np.arange(1, 4)
    a, b = rng.normal(size=(2, 3, 3)) / k[None, :, None]
    s = np.cumsum(np.r_[0.0, rng.uniform(0.5, 1.5, n - 1)])
    s /= s[-1]
    waypoints = np.sin(np.pi * np.outer(s, k)) @ a + np.cos(np.pi * np.outer(s, k)) @ b
    duration = rng.uniform(2.5, 5.0) if duration is None else duration
    problem, _ = jc.make_problem(waypoints, duration * s, rng.uniform(0.5, 2.0, n), spans=spans)
    return problem


def box(acc_lo=-INF, acc_hi=INF, vel_lo=-INF, vel_hi=INF):
    """A :class:`Bounds` from per-axis numbers or ``(3,)`` arrays (float64)."""
    return Bounds(*(jnp.asarray(np.broadcast_to(np.asarray(v, np.float64), (3,))) for v in (acc_lo, acc_hi, vel_lo, vel_hi)))


# --- the dense reference ----------------------------------------------------------------------------


def dense_qp(problem, spans, bounds, velocity):
    """The full QP in SI units: ``P, q (n, 3), c, A, b (6, 3)``, rows ``R (r, n)``, ``lo, hi (r, 3)``."""
    data = qp_data(problem, spans)
    P, q, c, A, b = (np.asarray(v, np.float64) for v in data)
    vel, acc = derivative_maps_unit(spans)
    alpha = spans / float(problem.duration)
    blocks = [(alpha**2 * acc[1:spans], bounds.accel_lower, bounds.accel_upper)]
    if velocity:
        blocks.append((alpha * vel[2:spans], bounds.velocity_lower, bounds.velocity_upper))
    R = np.vstack([rows for rows, _, _ in blocks])
    lo = np.vstack([np.tile(np.asarray(low), (rows.shape[0], 1)) for rows, low, _ in blocks])
    hi = np.vstack([np.tile(np.asarray(high), (rows.shape[0], 1)) for rows, _, high in blocks])
    return P, q, float(c), A, b, R, lo, hi


def unbounded_rows(problem, spans, velocity=False):
    """``R s`` of the equality-only optimum (numpy KKT solve): the unbounded peaks set the bounds."""
    P, q, _, A, b, R, _, _ = dense_qp(problem, spans, box(), velocity)
    n, r = P.shape[0], A.shape[0]
    kkt = np.block([[P, A.T], [A, np.zeros((r, r))]])
    s = np.linalg.solve(kkt, np.vstack([-q, b]))[:n]
    return R @ s


def _active_set_solve(P, q, A, b, R, lo, hi, active):
    """The equality QP with the rows of ``active`` (+1 upper, -1 lower) held at their bounds."""
    n, e = P.shape[0], A.shape[0]
    on = np.flatnonzero(active)
    M = np.vstack([A, R[on]])
    target = np.concatenate([b, np.where(active[on] > 0, hi[on], lo[on])])
    kkt = np.block([[P, M.T], [M, np.zeros((M.shape[0], M.shape[0]))]])
    rhs = np.concatenate([-q, target])
    sol = np.linalg.solve(kkt, rhs)
    # mixed-precision iterative refinement (residual in long double): the solution of the float64 data
    # to ~eps, not eps times the KKT condition number (up to 1e8 unscaled with many active rows)
    kkt_l, rhs_l = kkt.astype(np.longdouble), rhs.astype(np.longdouble)
    for _ in range(3):
        sol = sol + np.linalg.solve(kkt, (rhs_l - kkt_l @ sol.astype(np.longdouble)).astype(np.float64))
    z = np.zeros(R.shape[0])
    z[on] = sol[n + e :]
    return sol[:n], sol[n : n + e], z, np.linalg.matrix_rank(M) == M.shape[0]


class Reference:
    """Per-axis reference: ``feasible`` (solved), ``infeasible`` (proven so by proxsuite), ``x`` ``(n, 3)``,
    ``y`` ``(6, 3)``, ``z`` ``(r, 3)``, ``active``, ``licq`` (independent active rows), ``value``,
    ``margin`` (strict complementarity, see MARGIN)."""

    def __init__(self, problem, spans, bounds, velocity=False):
        self.P, self.q, self.c, self.A, self.b, self.R, self.lo, self.hi = dense_qp(problem, spans, bounds, velocity)
        n, r = self.P.shape[0], self.R.shape[0]
        self.feasible, self.infeasible = np.zeros(3, bool), np.zeros(3, bool)
        self.x, self.y, self.z = np.full((n, 3), np.nan), np.full((6, 3), np.nan), np.full((r, 3), np.nan)
        self.active, self.licq, self.margin = np.zeros((r, 3), np.int8), np.ones(3, bool), np.full(3, np.inf)
        for axis in range(3):
            self._solve_axis(axis)
        self.value = 0.5 * np.sum(self.x * (self.P @ self.x)) + np.sum(self.q * self.x) + self.c

    def _solve_axis(self, axis):
        P, q, A, b, R = self.P, self.q[:, axis], self.A, self.b[:, axis], self.R
        lo, hi = self.lo[:, axis], self.hi[:, axis]
        qp = proxqp.dense.QP(P.shape[0], A.shape[0], R.shape[0])
        qp.settings.eps_abs = 1e-12
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = 10_000
        qp.init(P, q, A, b, R, np.where(np.isfinite(lo), lo, -1e20), np.where(np.isfinite(hi), hi, 1e20))
        qp.solve()
        status = qp.results.info.status
        if status != proxqp.QPSolverOutput.PROXQP_SOLVED:
            # proven infeasible, or undecided (at the edge of feasibility): not feasible either way
            self.infeasible[axis] = status == proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE
            return
        z0 = qp.results.z
        scale_z = max(1.0, float(np.abs(z0).max()))
        active = np.where(np.isfinite(hi) & (z0 > 1e-9 * scale_z), 1, np.where(np.isfinite(lo) & (z0 < -1e-9 * scale_z), -1, 0))
        tol = 1e-12 * (1.0 + np.where(np.isfinite(hi), np.abs(hi), 0.0) + np.where(np.isfinite(lo), np.abs(lo), 0.0))
        for _ in range(20):  # primal-dual active-set steps from proxsuite's set (usually none needed)
            x, y, z, licq = _active_set_solve(P, q, A, b, R, lo, hi, active)
            Rx = R @ x
            wrong = ((active > 0) & (z < 0)) | ((active < 0) & (z > 0))
            above, below = (active == 0) & (Rx > hi + tol), (active == 0) & (Rx < lo - tol)
            if not (wrong.any() or above.any() or below.any()):
                break
            active = np.where(wrong, 0, np.where(above, 1, np.where(below, -1, active)))
        else:
            raise AssertionError("the reference active set did not settle")
        stationarity = P @ x + q + A.T @ y + R.T @ z
        assert np.abs(stationarity).max() <= 1e-11 * (np.abs(q).max() + np.abs(P).max() * np.abs(x).max())
        self.feasible[axis], self.licq[axis] = True, licq
        self.x[:, axis], self.y[:, axis], self.z[:, axis], self.active[:, axis] = x, y, z, active
        with np.errstate(invalid="ignore"):  # inf / inf for a missing bound: masked to an infinite slack
            slack = np.minimum(
                np.where(np.isfinite(hi), (hi - Rx) / (1.0 + np.abs(hi)), np.inf),
                np.where(np.isfinite(lo), (Rx - lo) / (1.0 + np.abs(lo)), np.inf),
            )
        on = active != 0
        z_margin = np.abs(z[on]).min() / np.abs(z[on]).max() if on.any() else np.inf
        s_margin = slack[~on].min() if (~on).any() else np.inf
        self.margin[axis] = min(z_margin, s_margin)


def interior(problem, spans, bounds, velocity=False):
    return jc.qp.solve(
        problem, spans, solver="interior", bounds=bounds, velocity=velocity, on_failure="nan"
    )  # status, not an exception


def row_violation(ref, x):
    """``(3,)`` largest violation of the bound rows by the control points ``x``, relative to ``1 + |bound|``."""
    Rx = ref.R @ np.asarray(x)
    with np.errstate(invalid="ignore"):  # inf / inf on a missing bound, masked out
        over = np.where(np.isfinite(ref.hi), (Rx - ref.hi) / (1.0 + np.abs(ref.hi)), -np.inf)
        under = np.where(np.isfinite(ref.lo), (ref.lo - Rx) / (1.0 + np.abs(ref.lo)), -np.inf)
    return np.max(np.maximum(over, under), axis=0)


def errors(sol, ref):
    """The measured differences from the reference (printed by a failing assertion)."""
    z, y = np.asarray(sol.bound_multipliers), np.asarray(sol.multipliers)
    z_scale = np.abs(ref.z).max(axis=0)
    z_scale = np.where(z_scale > 0, z_scale, max(1.0, float(np.abs(ref.z).max())))  # an axis without active rows
    return {
        "value (relative)": abs(float(sol.value) - ref.value) / abs(float(ref.value)),
        "x (m)": float(np.abs(np.asarray(sol.x) - ref.x).max()),
        "row violation (relative)": float(row_violation(ref, sol.x).max()),
        "boundary multipliers (relative)": float(np.abs(y - ref.y).max()) / max(1.0, float(np.abs(ref.y).max())),
        "bound multipliers (relative, per axis)": [float(f"{e:.2e}") for e in np.abs(z - ref.z).max(axis=0) / z_scale],
        "active set equal": bool(np.array_equal(np.asarray(sol.active), ref.active)),
        "active rows per axis": np.count_nonzero(ref.active, axis=0).tolist(),
    }


def describe(err):
    return "; ".join(f"{k}: {v:.2e}" if isinstance(v, float) else f"{k}: {v}" for k, v in err.items())


def assert_matches_reference(sol, ref):
    """Every solved-case assertion: status, value, control points, feasibility, active set, multipliers."""
    assert ref.feasible.all(), "the case must be feasible (the reference solves every axis)"
    assert ref.licq.all() and np.all(ref.margin >= MARGIN), ("the case must be non-degenerate", ref.licq, ref.margin)
    assert np.asarray(sol.status).tolist() == [SOLVED] * 3, np.asarray(sol.status)
    err = errors(sol, ref)
    assert err["value (relative)"] <= VALUE_RTOL, describe(err)
    assert err["x (m)"] <= X_ATOL, describe(err)
    assert err["row violation (relative)"] <= ROW_RTOL, describe(err)
    # the fixed boundary control points' multipliers (the same sign convention: P x + q + A^T y + R^T z = 0)
    assert err["boundary multipliers (relative)"] <= Z_RTOL, describe(err)
    assert err["active set equal"], describe(err)
    z = np.asarray(sol.bound_multipliers)
    assert np.all(z[ref.active > 0] > 0) and np.all(z[ref.active < 0] < 0)  # SI multipliers: > 0 upper, < 0 lower
    assert max(err["bound multipliers (relative, per axis)"]) <= Z_RTOL, describe(err)


def scaled_box(rows_unbounded, spans, acc_fraction, vel_fraction=None, seed=0):
    """Asymmetric boxes at ``fraction`` times the unbounded peak ``max |R s|`` per axis (0 strictly inside)."""
    rng = np.random.default_rng(1000 + seed)
    acc_peak = np.abs(rows_unbounded[: spans - 1]).max(axis=0)
    kw = {}
    if acc_fraction is not None:
        kw.update(
            acc_lo=-acc_fraction * acc_peak * rng.uniform(0.8, 1.25, 3),
            acc_hi=acc_fraction * acc_peak * rng.uniform(0.8, 1.25, 3),
        )
    if vel_fraction is not None:
        vel_peak = np.abs(rows_unbounded[spans - 1 :]).max(axis=0)
        kw.update(
            vel_lo=-vel_fraction * vel_peak * rng.uniform(0.8, 1.25, 3),
            vel_hi=vel_fraction * vel_peak * rng.uniform(0.8, 1.25, 3),
        )
    return box(**kw)


# --- 1-3: random bounded QPs against the reference ---------------------------------------------------


def feasible_case(problem, spans, bounds, velocity=False):
    """``(problem, reference)`` with the times stretched by 1.25 until the reference meets the bounds
    on every axis (bounds that contain 0 can always be met in a long enough time)."""
    for _ in range(12):
        ref = Reference(problem, spans, bounds, velocity)
        if ref.feasible.all():
            return problem, ref
        problem = problem._replace(times=problem.times * 1.25)
    raise AssertionError("no feasible total time found")


# fraction of the unbounded peak |L s| -> the share of the 3 (m - 1) acceleration rows active (all axes)
TIGHTNESS = {"none": 2.0, "few": 0.8, "many": 0.2}


@pytest.mark.parametrize("shape", [MAIN, LARGE], ids=["12 spans", "40 spans"])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("level", list(TIGHTNESS))
def test_acceleration_bounds_match_the_reference(shape, seed, level):
    spans = shape[0]
    velocity = shape == LARGE  # velocity rows present but unbounded: the same QP, and the compiled shape of the velocity tests
    problem = curve_problem(seed, shape)
    bounds = scaled_box(unbounded_rows(problem, spans), spans, TIGHTNESS[level], seed=seed)
    problem, ref = feasible_case(problem, spans, bounds, velocity)
    sol = interior(problem, spans, bounds, velocity)
    share = np.count_nonzero(ref.active) / (3 * (spans - 1))
    if level == "none":
        assert share == 0
        # the unbounded optimum meets every bound: returned at once, every multiplier exactly 0
        assert np.asarray(sol.iterations).tolist() == [0, 0, 0]
        assert np.all(np.asarray(sol.bound_multipliers) == 0.0) and np.all(np.asarray(sol.active) == 0)
    elif level == "few":
        assert 0 < share <= 0.25, share
    else:
        assert share >= 0.5, share
    assert_matches_reference(sol, ref)


@pytest.mark.parametrize(
    "shape,seed,acc_fraction,vel_fraction",
    [
        (LARGE, 3, None, 0.5),  # velocity rows only
        (LARGE, 4, 0.6, 0.6),  # both kinds of rows
        (LARGE, 6, 0.3, 0.5),
        (SMALL, 6, None, 0.4),  # 4 spans: one free control point, at most one active row per axis
        (SMALL, 6, 0.6, 0.6),
        (SMALL, 8, 0.2, 0.8),
    ],
    ids=lambda v: f"{v[0]} spans" if isinstance(v, tuple) else str(v),
)
def test_velocity_rows_match_the_reference(shape, seed, acc_fraction, vel_fraction):
    spans = shape[0]
    problem = curve_problem(seed, shape)
    bounds = scaled_box(unbounded_rows(problem, spans, velocity=True), spans, acc_fraction, vel_fraction, seed=seed)
    problem, ref = feasible_case(problem, spans, bounds, velocity=True)
    sol = interior(problem, spans, bounds, velocity=True)
    if spans > SMALL[0]:
        if vel_fraction is not None:
            assert np.count_nonzero(ref.active[spans - 1 :]) >= 1, "some velocity row must be active"
        if acc_fraction is not None:
            assert np.count_nonzero(ref.active[: spans - 1]) >= 1, "some acceleration row must be active"
    else:
        assert np.all(np.count_nonzero(ref.active, axis=0) == 1)
    assert_matches_reference(sol, ref)


# --- 4: infeasible input -----------------------------------------------------------------------------


def assert_flags_infeasible_axes(sol, ref):
    """Axes the reference finds infeasible are not reported solved; the others are solved and right."""
    status = np.asarray(sol.status)
    assert ref.infeasible.any() and np.all(ref.feasible | ref.infeasible), "the case must be infeasible on some axis"
    for axis in range(3):
        if ref.feasible[axis]:
            assert status[axis] == SOLVED
            np.testing.assert_allclose(np.asarray(sol.x)[:, axis], ref.x[:, axis], rtol=0, atol=X_ATOL)
        else:
            assert status[axis] != SOLVED, f"axis {axis}: infeasible but reported solved ({Status(int(status[axis])).name})"
    # whatever is reported solved meets its rows: no violated point returned as a solution
    solved = status == SOLVED
    assert np.all(row_violation(ref, sol.x)[solved] <= ROW_RTOL)


INFEASIBLE_ACCELERATION = {
    # x'' >= 0.1 on the inner knots: the rest-to-rest boundary needs the accelerations to integrate to 0
    "positive lower acceleration bound on x": box(acc_lo=[0.1, -100.0, -100.0], acc_hi=100.0),
    # lower above upper on x
    "crossed acceleration bounds on x": box(acc_lo=[1.0, -100.0, -100.0], acc_hi=[-1.0, 100.0, 100.0]),
    # |a| <= 0.02 m/s^2 cannot move the O(1) m of the curve in a few seconds (needs 2 sqrt(D / a) s)
    "acceleration bound too tight for the total time": box(acc_lo=-0.02, acc_hi=0.02),
}


@pytest.mark.parametrize("name", list(INFEASIBLE_ACCELERATION))
def test_infeasible_acceleration_bounds_are_not_reported_solved(name):
    spans = MAIN[0]
    problem = curve_problem(0, MAIN)
    bounds = INFEASIBLE_ACCELERATION[name]
    ref = Reference(problem, spans, bounds)
    assert_flags_infeasible_axes(interior(problem, spans, bounds), ref)


def test_infeasible_at_just_below_the_shortest_time_and_solved_just_above():
    """A bound that the waypoint times miss by 0.1 %: scale the times about the shortest feasible one
    (found here by bisection on the reference's feasibility, a factor of 1 + 1e-6 apart)."""
    spans = MAIN[0]
    base = curve_problem(0, MAIN)
    bounds = box(acc_lo=-1.0, acc_hi=1.0)

    def stretched(c):
        return base._replace(times=base.times * c)

    lo_c, hi_c = 0.5, 2.0
    assert (
        not Reference(stretched(lo_c), spans, bounds).feasible.all() and Reference(stretched(hi_c), spans, bounds).feasible.all()
    )
    while hi_c - lo_c > 1e-6 * hi_c:
        mid = 0.5 * (lo_c + hi_c)
        lo_c, hi_c = (lo_c, mid) if Reference(stretched(mid), spans, bounds).feasible.all() else (mid, hi_c)
    below = stretched(lo_c * 0.999)
    assert_flags_infeasible_axes(interior(below, spans, bounds), Reference(below, spans, bounds))
    above = stretched(hi_c * 1.001)
    sol, ref = interior(above, spans, bounds), Reference(above, spans, bounds)
    assert ref.feasible.all() and np.asarray(sol.status).tolist() == [SOLVED] * 3
    assert abs(float(sol.value) - ref.value) <= VALUE_RTOL * abs(ref.value)
    assert np.all(row_violation(ref, sol.x) <= ROW_RTOL)


def test_infeasible_velocity_bound_is_not_reported_solved():
    """|v| <= 0.01 m/s on every axis, with O(1) m to cover in a few seconds (and the velocity control
    points next to the fixed ends pinned at 0): infeasible on every axis."""
    spans = SMALL[0]
    problem = curve_problem(6, SMALL)
    bounds = box(vel_lo=-0.01, vel_hi=0.01)
    ref = Reference(problem, spans, bounds, velocity=True)
    assert ref.infeasible.all()
    assert_flags_infeasible_axes(interior(problem, spans, bounds, velocity=True), ref)


def test_nan_waypoint_is_not_reported_solved():
    spans = MAIN[0]
    problem = curve_problem(0, MAIN)
    problem = problem._replace(waypoints=problem.waypoints.at[3, 0].set(jnp.nan))
    sol = interior(problem, spans, box(acc_lo=-1.0, acc_hi=1.0))
    assert int(np.asarray(sol.status)[0]) != SOLVED


# --- 5: derivatives of the optimal value ------------------------------------------------------------


def test_gradient_of_the_value_matches_finite_differences_and_the_envelope_theorem():
    spans = MAIN[0]
    problem = curve_problem(1, MAIN)
    bounds = scaled_box(unbounded_rows(problem, spans), spans, 0.5, seed=1)
    ref = Reference(problem, spans, bounds)
    assert ref.feasible.all() and np.count_nonzero(ref.active) >= 3
    # the active set must not change within the finite-difference step (relative 6e-6 of the times)
    assert ref.licq.all() and np.all(ref.margin >= 1e-3), ref.margin

    def value(times, w_g):
        return interior(problem._replace(times=times, w_g=w_g), spans, bounds).value

    g_t, g_w = jax.grad(value, argnums=(0, 1))(problem.times, problem.w_g)
    g_t, g_w = np.asarray(g_t), float(g_w)

    # central difference on one random direction of the times (times[0] = 0 stays; T moves, so do the rows)
    rng = np.random.default_rng(11)
    direction = np.r_[0.0, rng.normal(size=MAIN[1] - 1)]
    direction /= np.linalg.norm(direction)
    h = np.finfo(np.float64).eps ** (1 / 3) * float(problem.duration)  # balances truncation h^2 and rounding eps / h
    t0 = np.asarray(problem.times)
    fd = (
        float(value(jnp.asarray(t0 + h * direction), problem.w_g)) - float(value(jnp.asarray(t0 - h * direction), problem.w_g))
    ) / (2 * h)
    # truncation ~ h^2 |J'''| and rounding ~ eps |J| / h are both ~1e-10 relative here (measured: 8e-10)
    assert abs(g_t @ direction - fd) <= 1e-8 * max(abs(fd), np.abs(g_t).max()), (g_t @ direction, fd)

    # envelope theorem on the dense Lagrangian at the reference optimum (x, y, z held fixed): dJ*/dt and dJ*/dw_g
    x, y, z = (jnp.asarray(v) for v in (ref.x, ref.y, ref.z))
    bound = jnp.asarray(np.where(ref.active > 0, ref.hi, np.where(ref.active < 0, ref.lo, 0.0)))
    vel, acc = derivative_maps_unit(spans)
    rows_unit = jnp.asarray(acc[1:spans])

    def lagrangian(times, w_g):
        data = qp_data(problem._replace(times=times, w_g=w_g), spans)
        R = (spans / times[-1]) ** 2 * rows_unit
        objective = 0.5 * jnp.sum(x * (data.P @ x)) + jnp.sum(data.q * x) + data.c
        return objective + jnp.sum(y * (data.A @ x - data.b)) + jnp.sum(z * (R @ x - bound))

    e_t, e_w = jax.jit(jax.grad(lagrangian, argnums=(0, 1)))(problem.times, problem.w_g)
    # exact at the exact optimum; the interior point's control points and multipliers are within 1e-11 of the
    # reference on this shape, which bounds the difference (measured: 1.5e-15 and 8e-15)
    np.testing.assert_allclose(g_t, np.asarray(e_t), rtol=0, atol=1e-10 * float(np.abs(e_t).max()))
    np.testing.assert_allclose(g_w, float(e_w), rtol=1e-10)
