"""Independent re-construction of a trajectory file's problem from scipy and numpy alone.

Nothing here calls jaxcalli: the basis comes from ``scipy.interpolate.BSpline``, the jerk Gram
matrix from Gauss-Legendre quadrature in time, and the acceleration rows from scipy's second
derivative at the knots. Used to re-verify files that jaxcalli wrote.
"""

import numpy as np
from scipy.interpolate import BSpline


def reference_qp(raw: dict):
    """``(P, q, A, b, L, knots)`` of the file's problem: minimise 1/2 x'Px + q'x, A x = b per axis."""
    knots = np.array(raw["spline"]["knots"])
    n = len(raw["spline"]["control_points"])
    wp = raw["problem"]["waypoints"]
    tk, d, w = np.array(wp["t"]), np.array(wp["p"]), np.array(wp["w"])
    H = BSpline.design_matrix(tk, knots, 3).toarray()
    nodes, gw = np.polynomial.legendre.leggauss(2)
    inner = np.unique(knots)
    tq = np.concatenate([(a + b) / 2 + (b - a) / 2 * nodes for a, b in zip(inner[:-1], inner[1:])])
    wq = np.concatenate([(b - a) / 2 * gw for a, b in zip(inner[:-1], inner[1:])])
    basis = [BSpline(knots, np.eye(n)[i], 3) for i in range(n)]
    third = np.stack([f(tq, nu=3) for f in basis], axis=1)
    G = third.T @ (wq[:, None] * third)
    P = 2 * (raw["problem"]["w_g"] * G + H.T @ (w[:, None] * H))
    q = -2 * H.T @ (w[:, None] * d)
    fixed = [0, 1, 2, n - 3, n - 2, n - 1]
    A = np.eye(n)[fixed]
    b = np.stack([d[0]] * 3 + [d[-1]] * 3)
    L = np.stack([f(inner, nu=2) for f in basis], axis=1)  # accelerations at the knots
    return P, q, A, b, L, knots


def solve_equality(P, q, A, b):
    """The equality-constrained optimum by numpy's dense KKT solve, ``(n, 3)``."""
    n, r = P.shape[0], A.shape[0]
    kkt = np.block([[P, A.T], [A, np.zeros((r, r))]])
    return np.linalg.solve(kkt, np.concatenate([-q, b]))[:n]
