"""The support polygon as an expression of the contacts' poses, for the compiled function.

The capture-point rows need the half-planes B x ≤ b (outward unit normals, world xy) of the convex
hull of the contacts' corners, shrunk by a margin, and the support height z. The corners move with
the feet every tick, so the hull is built here as a branch-free expression of their world
positions (Jarvis's march with ``if_else`` selections): the generated code computes it exactly,
every tick, in the same pass as the rows, and the runtime has nothing to fill (the Talos stacks:
~1 µs against 15–30 µs for the hull in Python).

The march starts at the lowest-x vertex (the lowest y among those within TIE of it) and goes
counter-clockwise: row i is the edge from vertex i to vertex i + 1, the order of
:func:`lexstack.compiler.records.support_polygon` (the monotone chain the video and the tests use),
and its rows past the hull's edges are (0, 0) x ≤ +inf. Points within TIE of each other are one
point and a turn smaller than COLLINEAR [m²] is none: of the points on one line from a vertex the
march takes the farthest, so collinear corners (two feet side by side) are never vertices.
"""
from __future__ import annotations

import casadi as ca

from .records import COLLINEAR

#: points within this of each other along x and y are one point [m] (the monotone chain's 1e-12 grid)
TIE = 1e-12
#: an edge shorter than this is no edge [m] (it bounds nothing: the row is padding)
SHORTEST_EDGE = 1e-12


def support_half_planes(xs: list, ys: list, margin: float, rows: int) -> tuple[ca.SX, ca.SX]:
    """(B (rows×2), b (rows×1)) of the convex hull of the points (xs[k], ys[k]) (SX scalars, world
    xy, m), shrunk by ``margin`` [m], padded with (0, 0, +inf) (module docstring)."""
    sx, sy = _lowest(xs, ys)
    cx, cy = sx, sy
    done = ca.SX(0)
    normals, offsets = [], []
    for _ in range(rows):
        nx, ny = _next_vertex(xs, ys, cx, cy)
        ex, ey = ny - cy, cx - nx                      # outward for a counter-clockwise hull
        norm = ca.sqrt(ex * ex + ey * ey)
        edge = ca.logic_and(ca.logic_not(done), norm >= SHORTEST_EDGE)
        safe = ca.fmax(norm, SHORTEST_EDGE)
        ux, uy = ex / safe, ey / safe
        normals.append(ca.horzcat(ca.if_else(edge, ux, 0.0), ca.if_else(edge, uy, 0.0)))
        offsets.append(ca.if_else(edge, ux * cx + uy * cy - margin, ca.inf))
        closes = ca.logic_and(ca.fabs(nx - sx) <= TIE, ca.fabs(ny - sy) <= TIE)
        done = ca.logic_or(done, closes)
        cx, cy = nx, ny
    return ca.vertcat(*normals), ca.vertcat(*offsets)


def _lowest(xs: list, ys: list) -> tuple[ca.SX, ca.SX]:
    """The point of lowest x, the lowest y among those within TIE of it."""
    bx, by = xs[0], ys[0]
    for x, y in zip(xs[1:], ys[1:]):
        lower = ca.logic_or(x < bx - TIE, ca.logic_and(x <= bx + TIE, y < by))
        bx, by = ca.if_else(lower, x, bx), ca.if_else(lower, y, by)
    return bx, by


def _next_vertex(xs: list, ys: list, cx: ca.SX, cy: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The hull vertex after (cx, cy) counter-clockwise: the point every other lies left of (or on
    the line to, nearer), scanning the points once; (cx, cy) itself when no other point is apart
    from it."""
    nx, ny = cx, cy
    found = ca.SX(0)
    for x, y in zip(xs, ys):
        dx, dy = x - cx, y - cy
        apart = ca.logic_or(ca.fabs(dx) > TIE, ca.fabs(dy) > TIE)
        ex, ey = nx - cx, ny - cy
        turn = ex * dy - ey * dx                       # > 0: the point is left of the edge so far
        right = turn < -COLLINEAR
        farther = ca.logic_and(ca.fabs(turn) <= COLLINEAR, dx * dx + dy * dy > ex * ex + ey * ey)
        take = ca.logic_and(apart, ca.logic_or(ca.logic_not(found), ca.logic_or(right, farther)))
        nx, ny = ca.if_else(take, x, nx), ca.if_else(take, y, ny)
        found = ca.logic_or(found, apart)
    return nx, ny
