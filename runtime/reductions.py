"""Reductions of the small vectors a tick meets, without a ufunc reduction's setup.

On numpy 2.4 ``a.max()`` or ``mask.any()`` over a few dozen entries costs ~1.2 µs, nearly all of it
the reduction's setup; ``argmax`` reads the same entries in ~0.15 µs. Both give numpy's answer,
NaN included (argmax returns the first NaN's index): tests/test_tick_reductions.py checks them
against numpy on NaN, ±inf, signed zeros and ties.
"""
from __future__ import annotations

import numpy as np


def largest(a: np.ndarray) -> float:
    """The largest entry of the non-empty array ``a``, NaN when it holds one (``a.max()``)."""
    return a[a.argmax()]


def smallest(a: np.ndarray) -> float:
    """The smallest entry of the non-empty array ``a``, NaN when it holds one (``a.min()``)."""
    return a[a.argmin()]


def all_set(mask: np.ndarray) -> bool:
    """Whether every entry of the boolean array ``mask`` is set (``mask.all()``; True when empty)."""
    return not mask.size or bool(mask[mask.argmin()])


def any_set(mask: np.ndarray) -> bool:
    """Whether any entry of the boolean array ``mask`` is set (``mask.any()``; False when empty)."""
    return bool(mask.size) and bool(mask[mask.argmax()])
