"""The tick's cheap reductions (argmax in place of a ufunc reduction) agree with numpy's own on
every kind of entry a tick meets: NaN, ±inf, negative zero, ties, one entry and thousands."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from lexstack.runtime.hqp.rows import meets_rows, outside
from lexstack.runtime.reductions import all_set, any_set, largest, smallest

ENTRIES = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                    st.sampled_from([0.0, -0.0, 1e-7, -1e-7, np.nan, np.inf, -np.inf]))


@settings(max_examples=400, derandomize=True)
@given(hnp.arrays(np.float64, st.integers(1, 60), elements=ENTRIES))
def test_largest_and_smallest_are_numpys_and_nan_when_there_is_one(a):
    for got, expected in ((largest(a), a.max()), (smallest(a), a.min())):      # NaN when any entry is NaN
        if np.isnan(expected):
            assert np.isnan(got)
        else:
            assert got == expected


@settings(max_examples=200, derandomize=True)
@given(hnp.arrays(np.bool_, st.integers(0, 40)))
def test_any_and_all_of_a_mask_are_numpys(mask):
    assert any_set(mask) is bool(mask.any())
    assert all_set(mask) is bool(mask.all())


@settings(max_examples=500, derandomize=True)
@given(st.integers(0, 2**32 - 1), st.integers(1, 30), st.sampled_from(["met", "missed", "nan_x", "nan_bound", "inf_x"]),
       st.sampled_from(["dense", "zeros", "zero_column", "bound_nothing"]))
def test_meets_rows_is_the_row_by_row_test(seed, m, case, rows):
    """meets_rows against the definition: x finite and no row outside [lb, ub] by more than
    tol·(1 + |A x|); with answers exactly at, just inside and just outside the tolerance. ``rows``:
    A dense, with zero entries and rows, with a zero column (where a non-finite x is read only as
    0·x), or with every row bounding nothing (a skin that sees nothing: only x's finiteness decides)."""
    rng = np.random.default_rng(seed)
    n, tol = 4, 1e-7
    A = rng.normal(size=(m, n))
    if rows == "zeros":
        A[rng.random((m, n)) < 0.5] = 0.0
        A[rng.random(m) < 0.3] = 0.0
    elif rows == "zero_column":
        A[:, 0] = 0.0
    x = rng.normal(size=n)
    if rows == "zero_column" and case in ("nan_x", "inf_x"):
        x[0] = np.nan if case == "nan_x" else -np.inf
        case = "as_set"
    y = A @ x
    lb = y - rng.uniform(0, 1, m) * rng.integers(0, 2, m)     # some rows active at lb
    ub = y + rng.uniform(0, 1, m) * rng.integers(0, 2, m)
    lb[rng.random(m) < 0.2] = -np.inf
    ub[rng.random(m) < 0.2] = np.inf
    i = int(rng.integers(m))
    if case == "missed":
        ub[i] = y[i] - tol * (1 + abs(y[i])) * rng.choice([0.5, 1.5, 10.0])
        lb[i] = min(lb[i], ub[i])
    elif case == "nan_x":
        x[int(rng.integers(n))] = np.nan
    elif case == "inf_x":
        x[int(rng.integers(n))] = np.inf
    elif case == "nan_bound":
        lb[i] = np.nan
    if rows == "bound_nothing":
        lb[:], ub[:] = -np.inf, np.inf
    yy = A @ x
    expected = bool(np.isfinite(x).all()) and not outside(yy, lb, ub, tol).any()
    assert meets_rows(x, A, lb, ub, tol) is expected


def test_meets_rows_without_rows_asks_only_for_a_finite_x():
    A, none = np.zeros((0, 3)), np.zeros(0)
    assert meets_rows(np.ones(3), A, none, none, 1e-7) is True
    for bad in (np.nan, np.inf, -np.inf):
        assert meets_rows(np.array([0.0, bad, 1.0]), A, none, none, 1e-7) is False
