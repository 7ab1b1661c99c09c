"""Oracles of the robust capture-point tests, sharing no code with the compiler: sampled
parameter sets around a controller model, and the exact maximum of a ratio N(φ)/D(φ) over a
product of vertex hulls.

Each uncertain link j contributes a point of the convex hull of its vertices k, at which N
gains ``values[j][k]`` and D ``masses[j][k]``; links without uncertainty add the constants
``n0`` and ``d0``. With weights λ_jk ≥ 0 summing to 1 per link, N and D are linear in λ, and
the linear-fractional program max N/D becomes the linear program of Charnes and Cooper:
y = λ τ, τ = 1/D ≥ 0, maximise Σ values·y + n0 τ with Σ masses·y + d0 τ = 1 and Σ_k y_jk = τ.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.optimize import linprog


def sample_truth(ctrl: pin.Model, links, rng, mass: float, com: float, vertex_share: float) -> pin.Model:
    """A copy of ``ctrl`` whose ``links`` (joint ids) each take, with probability ``vertex_share``,
    a vertex of their polytope (mass × (1 ± mass), CoM + a corner of the ±com box), else a
    uniform point inside it."""
    truth = ctrl.copy()
    for j in links:
        inertia = ctrl.inertias[j]
        if rng.uniform() < vertex_share:
            scale = 1.0 + mass * rng.choice([-1.0, 1.0])
            delta = com * rng.choice([-1.0, 1.0], 3)
        else:
            scale = 1.0 + rng.uniform(-mass, mass)
            delta = rng.uniform(-com, com, 3)
        truth.inertias[j] = pin.Inertia(inertia.mass * scale, np.asarray(inertia.lever) + delta,
                                        np.asarray(inertia.inertia))
    return truth


def max_ratio(values: list[np.ndarray], masses: list[np.ndarray], n0: float, d0: float) -> float:
    cost = np.concatenate(list(values) + [[n0]])
    n = len(cost)
    A_eq = np.zeros((1 + len(values), n))
    A_eq[0, :-1] = np.concatenate(masses)
    A_eq[0, -1] = d0
    off = 0
    for r, block in enumerate(values, start=1):
        A_eq[r, off:off + len(block)] = 1.0
        A_eq[r, -1] = -1.0
        off += len(block)
    b_eq = np.zeros(1 + len(values))
    b_eq[0] = 1.0
    res = linprog(-cost, A_eq=A_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    if res.status != 0:
        raise AssertionError(f"the oracle's LP failed: {res.message}")
    return float(-res.fun)
