"""The contact wrench cone (compiler/wrench_cone.py) and when a contact is held as one wrench."""
from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings, strategies as st

from lexstack.compiler.lowering import wrench_contact
from lexstack.compiler.wrench_cone import generators, spans_wrenches, wrench_cone
from lexstack.dsl import load_spec

from conftest import SPECS


def caron_inside(w, X, Y, mu, tol):
    """Oracle: the closed-form wrench cone of a rectangle of half-sides X, Y centred on the frame
    origin with 4-face pyramids (Caron, Pham, Nakamura 2015), in the contact frame."""
    fx, fy, fz, tx, ty, tz = w
    tmin = -mu * (X + Y) * fz + abs(Y * fx - mu * tx) + abs(X * fy - mu * ty)
    tmax = mu * (X + Y) * fz - abs(Y * fx + mu * tx) - abs(X * fy + mu * ty)
    return (abs(fx) <= mu * fz + tol and abs(fy) <= mu * fz + tol and abs(tx) <= Y * fz + tol
            and abs(ty) <= X * fz + tol and tmin - tol <= tz <= tmax + tol)


@settings(max_examples=300)
@given(X=st.floats(0.02, 0.3), Y=st.floats(0.02, 0.3), mu=st.floats(0.1, 1.2), seed=st.integers(0, 2**31 - 1))
def test_a_rectangles_cone_is_the_closed_form_one(X, Y, mu, seed):
    """Rectangle, 4 faces: the computed faces admit a wrench exactly when the closed form does, on
    wrenches drawn around the cone's boundary (sums of one to six generators, moved off by up to
    20 % in a random direction)."""
    corners = np.array([[X, Y, 0], [X, -Y, 0], [-X, -Y, 0], [-X, Y, 0]])
    C = wrench_cone(corners, mu, 4)
    assert C.shape == (16, 6)
    rng = np.random.default_rng(seed)
    G = generators(corners, mu, 4)
    picks = rng.choice(len(G), size=rng.integers(1, 7), replace=False)
    w = G[picks].T @ rng.uniform(0.1, 1.0, len(picks))
    d = rng.normal(size=6)
    w = w + rng.uniform(-0.2, 0.2) * np.linalg.norm(w) * d / np.linalg.norm(d)
    margin = float((C @ w).max())
    if abs(margin) < 1e-7:
        return                                        # on a face within round-off
    assert (margin <= 0) == caron_inside(w, X, Y, mu, 0.0)


def test_every_generator_is_on_the_cone_and_every_face_is_a_facet():
    corners = np.array([[0.1, 0.05, 0], [-0.08, 0.06, 0.01], [-0.1, -0.05, 0], [0.02, -0.07, 0]])
    for faces in (3, 4, 6):
        C = wrench_cone(corners, 0.4, faces)
        G = generators(corners, 0.4, faces)
        G = G / np.linalg.norm(G, axis=1, keepdims=True)
        assert (G @ C.T).max() <= 1e-9
        for row in C:
            assert np.linalg.matrix_rank(G[np.abs(G @ row) <= 1e-9], tol=1e-7) == 5


def test_which_contacts_are_held_as_one_wrench():
    spec = load_spec(SPECS / "talos_robust.stack.yaml")
    assert wrench_contact(spec, "left_sole")
    pushed = dataclasses.replace(spec, contacts=tuple(dataclasses.replace(c, min_force=1.0) for c in spec.contacts))
    assert not wrench_contact(pushed, "left_sole")             # a minimum force per corner: not a cone
    line = dataclasses.replace(spec, contacts=tuple(
        dataclasses.replace(c, corners=((0.1, 0.0, 0.0), (-0.1, 0.0, 0.0))) for c in spec.contacts))
    assert not spans_wrenches(np.array([[0.1, 0, 0], [-0.1, 0, 0]]))
    assert not wrench_contact(line, "left_sole")               # an edge contact: no moment about its line
    eight = dataclasses.replace(spec, levels=tuple(
        dataclasses.replace(lv, tasks=tuple(dataclasses.replace(t, faces=8) if t.KIND == "friction_cone" else t
                                            for t in lv.tasks)) for lv in spec.levels))
    assert len(wrench_cone(np.array(spec.contact("left_sole").corners), 0.3, 8)) == 84
    assert not wrench_contact(eight, "left_sole")              # 84 faces against 36 corner rows
