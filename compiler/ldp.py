"""The last level's objective in least-distance form, built symbolically with its sparsity.

A least-squares last level L x = b with the damping ε‖x‖² is the quadratic objective
½ xᵀ H x − (Lᵀb)ᵀ x with H = LᵀL + ε I (n×n, positive definite for ε > 0). With H's upper
Cholesky factor R (H = RᵀR) the change of variables u = R x turns it into ½‖u‖² plus a linear
term: a least-distance problem, in which a dense active-set solver has no factorisation of its
own to do. This module writes R⁻¹ as CasADi expressions, so the compiled function returns it
with the rows; the runtime forms the rows' A R⁻¹ for the few rows its QP holds.

H's structure makes that cheap: the joints a task does not couple give diagonal entries only,
and a Cholesky factor has no fill outside the variables that off-diagonal entries connect (on
Talos: the base, the torso and the reaching arm — 21 of 50 variables). Structural zeros are
followed through the factorisation and the triangular inverse, so no operation on them is ever
written.

The pivots (R's squared diagonal) are taken in the order a dense Cholesky factorisation takes
them, top left first. The compiled function also says whether the factor can be used
(:func:`factor_check`: finite, and the pivots not too far apart — the test a dense solver applies
to H itself); when it cannot, the runtime hands the solver H as before.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np


def inverse_cholesky_factor(H: ca.SX) -> ca.SX:
    """R⁻¹ (n×n, upper triangular, SX) of the upper Cholesky factor R of the symmetric positive
    definite ``H`` (n×n SX; its upper triangle is read), so that R⁻ᵀ H R⁻¹ = I. Entries that are
    structural zeros of ``H`` start as zeros and stay so unless the factorisation fills them."""
    n = H.size1()
    if H.size2() != n:
        raise ValueError(f"H must be square, got {H.size1()}x{H.size2()}")
    sp = H.sparsity()
    upper: list[dict[int, ca.SX]] = [{} for _ in range(n)]      # per row: column -> H's entry, upper triangle
    rows, cols = sp.get_triplet()
    for r, c, value in zip(rows, cols, H.nonzeros()):
        if r <= c:
            upper[r][c] = value
    # R by rows: R[j] maps column i >= j to its entry; above[i]: the rows k < i with R[k, i] != 0
    R: list[dict[int, ca.SX]] = []
    above: list[list[int]] = [[] for _ in range(n)]
    for j in range(n):
        ks = above[j]
        pivot = upper[j].get(j, ca.SX(0.0))
        for k in ks:
            pivot = pivot - R[k][j] * R[k][j]
        r_jj = ca.sqrt(pivot)
        row = {j: r_jj}
        # columns i > j that this row reaches: H's own entries and the fill of the rows above
        reach = {c for c in upper[j] if c > j}
        for k in ks:
            reach.update(c for c in R[k] if c > j)
        for i in sorted(reach):
            acc = upper[j].get(i, ca.SX(0.0))
            for k in ks:
                rki = R[k].get(i)
                if rki is not None:
                    acc = acc - R[k][j] * rki
            row[i] = acc / r_jj
            above[i].append(j)
        R.append(row)
    # X = R⁻¹ (upper) by columns, back substitution: X[c, c] = 1/R[c, c],
    # X[i, c] = -(sum over k in (i, c] of R[i, k] X[k, c]) / R[i, i]
    X = ca.SX(n, n)
    for c in range(n):
        col: dict[int, ca.SX] = {c: 1.0 / R[c][c]}
        for i in range(c - 1, -1, -1):
            acc = None
            for k, rik in R[i].items():
                if i < k <= c and k in col:
                    term = rik * col[k]
                    acc = term if acc is None else acc + term
            if acc is not None:
                col[i] = -acc / R[i][i]
        for i, value in col.items():
            X[i, c] = value
    return X


#: a factor is used only while its smallest pivot R_jj² exceeds this times its largest (DAQP's zero
#: tolerance: the test it applies to H when it factorises H itself)
FACTOR_PIVOT_RATIO = 1e-11


def factor_check(X: ca.SX) -> ca.SX:
    """1 when ``X`` = R⁻¹ (n×n SX) can be used, else 0 (a scalar SX): every entry finite (their sum
    is; one that overflows counts as not), R's diagonal positive and its pivots R_jj² no further
    apart than :data:`FACTOR_PIVOT_RATIO` — the test :func:`factor_usable` makes of a matrix."""
    d = ca.diag(X)                                   # 1 / R_jj
    lo, hi = ca.mmin(d), ca.mmax(d)
    finite = ca.fabs(ca.sum1(ca.sum2(X))) < ca.inf   # false for NaN and ±inf
    return finite * (lo > 0) * (lo * lo > FACTOR_PIVOT_RATIO * hi * hi)


def factor_usable(factor: np.ndarray) -> bool:
    """:func:`factor_check` of a numeric R⁻¹ (n×n)."""
    d = factor.diagonal()
    lo, hi = d.min(), d.max()
    return bool(math.isfinite(float(factor.sum())) and lo > 0.0 and lo * lo > FACTOR_PIVOT_RATIO * hi * hi)
