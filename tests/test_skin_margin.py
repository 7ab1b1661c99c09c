"""A sensor group's declared noise and lag (``noise``, ``sigmas``, ``lag``; runtime/skin_hold.py):
every return is taken nearer by sigmas·σ + approach·lag before the damper rows read it. Checked
against the rule written out here, through the spec language and the controller's rows, over
the declared σ and the geometry (the readings, d_min); a margin that reaches the range is warned
about at check; a fall of a reading within the declared noise is no approach. (The hold's rule with
a margin: tests/test_skin_hold.py.)"""
from __future__ import annotations

import copy
import dataclasses
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import lexstack
from lexstack.dsl import SpecWarning
from lexstack.runtime.controller import Controller, RobotState

from conftest import SPECS

RING = ("sensor skin = proximity_ring(link upper_arm_link, cells 8, radius 6 cm, at 20 cm, range 20 cm{extra})\n")
STACK = """robot ur5
control velocity, dt 10 ms
{ring}reference trajectory = joint_trajectory()
level joint_limits(gain 0.2 /s)
level velocity_damper(skin, d_min {d_min} mm, gain 0.5 /s)
level posture(trajectory, gain 1 /s)
"""
Q = np.array([0.0, -1.2, 1.0, -1.4, -1.57, 0.0])


def _text(d_min_mm: float, extra: str = "") -> str:
    return STACK.format(ring=RING.format(extra=extra), d_min=d_min_mm)


@pytest.mark.parametrize("extra,margin", [
    ("", 0.0),
    (", noise 3 mm", 0.006),                                   # sigmas 2 by default
    (", noise 3 mm, sigmas 3", 0.009),
    (", noise 2 mm, lag 20 ms", 0.004 + 0.5 * 0.02),           # approach 0.5 m/s by default
    (", noise 2 mm, sigmas 1, lag 20 ms, approach 1 m/s", 0.002 + 0.02),
])
def test_the_spec_declares_the_margin_the_cells_carry(extra, margin):
    controller = lexstack.load(_text(40, extra))
    cells = controller.compiled.cells["skin"]
    assert all(c.margin == pytest.approx(margin, abs=1e-12) for c in cells)


_BASE = {}


def _controller(margin: float, d_min_mm: float) -> Controller:
    """A controller of the ring stack whose cells carry ``margin`` (one compile per d_min)."""
    if d_min_mm not in _BASE:
        _BASE[d_min_mm] = lexstack.load(_text(d_min_mm))
    base = _BASE[d_min_mm]
    compiled = copy.copy(base.compiled)
    compiled.cells = {g: [dataclasses.replace(c, margin=margin) for c in cs] for g, cs in base.compiled.cells.items()}
    return Controller(compiled, base.robot)


def _damper_bounds(controller: Controller, readings: np.ndarray) -> np.ndarray:
    step = controller.step(RobotState(Q, np.zeros(6)), {"skin": readings})
    damper = [lv.name for lv in controller.levels].index("velocity_damper")
    return step.levels[damper].ub.copy()


@settings(max_examples=40, deadline=None)
@given(sigma=st.floats(0.0, 0.01), sigmas=st.floats(0.0, 4.0), lag=st.floats(0.0, 0.05),
       approach=st.floats(0.1, 2.0), d_min_mm=st.sampled_from([20.0, 45.0]),
       readings=st.lists(st.one_of(st.floats(0.0, 0.25), st.just(math.inf)), min_size=8, max_size=8),
       more=st.floats(0.0005, 0.01))
def test_the_damper_reads_every_return_nearer_by_the_declared_margin(sigma, sigmas, lag, approach, d_min_mm,
                                                                     readings, more):
    """Each damper row's bound is K (max(0, d − kσ − a L) − d_min) for a return d within range, +inf
    otherwise (the oracle written here), and a larger declared σ never allows a faster approach
    (the margin grows with σ), at every cell, returns at, inside and beyond the range included."""
    d = np.array(readings)
    K, d_min, range_m = 0.5, d_min_mm / 1000, 0.2
    margin = sigmas * sigma + approach * lag
    got = _damper_bounds(_controller(margin, d_min_mm), d)
    seen = np.maximum(d - margin, 0.0)
    want = np.where(seen < range_m, K * (seen - d_min), np.inf)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    wider = _damper_bounds(_controller(sigmas * (sigma + more) + approach * lag, d_min_mm), d)
    assert np.all(wider <= got)
    # where the return stays a return with the larger margin, the bound is lower by exactly K·k·Δσ
    kept = np.isfinite(d) & (d - margin - sigmas * more > 0) & (seen < range_m)
    np.testing.assert_allclose((got - wider)[kept], K * sigmas * more, rtol=1e-6, atol=1e-12)


def test_a_margin_that_reaches_the_range_is_warned_about():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        lexstack.load(_text(190, ", noise 5 mm"))
    messages = [str(w.message) for w in caught if isinstance(w.message, SpecWarning)]
    assert any("reach its range (200 mm)" in m and "10 mm" in m for m in messages), messages
    with warnings.catch_warnings():
        warnings.simplefilter("error", SpecWarning)
        lexstack.load(_text(150, ", noise 5 mm"))


def test_a_larger_declared_noise_keeps_the_arm_farther_from_the_box_on_noisy_readings(tmp_path):
    """ur5-test1 in the benchmark's own kinematic loop with σ 5 mm, 5 % dropouts and 3 ticks of lag on
    the readings: declaring that noise and lag (sigmas 2) puts the arm fewer ticks more than 5 mm
    inside d_min than declaring nothing (measured: 740 and 433 ticks)."""
    import sys
    sys.path.insert(0, str(SPECS.parents[0] / "benchmarks"))
    import skin_realism

    plain = str(SPECS / "ur5_skin.stack")
    declared = tmp_path / "ur5_skin_noise.stack"
    declared.write_text((SPECS / "ur5_skin.stack").read_text(encoding="utf-8").replace(
        "hold 50 ms, approach 0.5 m/s)", "hold 50 ms, approach 0.5 m/s, noise 5 mm, lag 30 ms)"), encoding="utf-8")
    rows = []
    for spec in (plain, str(declared)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SpecWarning)
            rows.append(skin_realism.run_kinematic(spec, "ur5-test1.yaml", "noisy", 0.005, 0.05, 3))
    assert rows[1]["ticks_inside_d_min_5mm"] < 0.8 * rows[0]["ticks_inside_d_min_5mm"], rows
    assert rows[1]["closest_true_mm"] > rows[0]["closest_true_mm"]


def _approach_controller(sigma_um: int, sigmas_milli: int, lag_ms: int = 0) -> Controller:
    """The ring (20 cm range, d_min 40 mm, gain 0.5 /s) with ``obstacle_speed 0.5 m/s`` and the
    declared noise σ [µm], sigmas [1/1000] and lag [ms]; one per declaration, reset still at Q."""
    text = _text(40, f", noise {sigma_um / 1000:.3f} mm, sigmas {sigmas_milli / 1000:.3f}, lag {lag_ms} ms").replace(
        "gain 0.5 /s)", "gain 0.5 /s, obstacle_speed 0.5 m/s)")
    controller = _BASE.get(("approach", text))
    if controller is None:
        controller = _BASE[("approach", text)] = lexstack.load(text)
    controller.reset(RobotState(Q, np.zeros(6)))
    return controller


@settings(max_examples=30, deadline=None)
@given(sigma_um=st.integers(0, 10000), sigmas_milli=st.integers(0, 3000), d=st.floats(0.08, 0.15),
       fall=st.floats(0.0, 0.03))
def test_a_reading_that_falls_within_the_declared_noise_is_no_approach(sigma_um, sigmas_milli, d, fall):
    """With ``obstacle_speed``, a still robot's cell whose reading falls by δ from one tick to the next
    sees its obstacle approach at (δ − b)/dt where δ > b = k σ √2 (what the declared noise alone can
    do), and at 0 otherwise: the damper row's bound is K (d' − d_min) minus that rate, d' the reading
    taken nearer by the margin (the oracle written here)."""
    sigma, sigmas = sigma_um * 1e-6, sigmas_milli * 1e-3
    controller = _approach_controller(sigma_um, sigmas_milli)
    first = np.full(8, np.inf)
    first[3] = d
    second = first.copy()
    second[3] = d - fall
    _damper_bounds(controller, first)
    got = _damper_bounds(controller, second)[3]
    band = sigmas * sigma * math.sqrt(2.0)
    rate = -(fall - band) / 0.01 if fall > band else 0.0
    margin = sigmas * sigma
    want = 0.5 * (max(0.0, d - fall - margin) - 0.04) + rate
    assert got == pytest.approx(want, rel=1e-9, abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(sigma_um=st.integers(0, 10000), sigmas_milli=st.integers(0, 3000), depth=st.floats(0.0005, 0.05),
       lag_ms=st.sampled_from([0, 20]))
def test_a_new_return_at_the_range_edge_within_the_declared_noise_is_no_approach(sigma_um, sigmas_milli,
                                                                                   depth, lag_ms):
    """With ``obstacle_speed``, a cell that read nothing and now reads a return ``depth`` inside its
    range (20 cm) sees its obstacle approach at obstacle_speed — unless depth ≤ k σ √2, what noise
    alone makes of a surface at the range's edge: then at 0. The reading the rule looks at is the
    cell's own, before the controller takes it nearer by the margin k σ + approach · lag."""
    sigma, sigmas = sigma_um * 1e-6, sigmas_milli * 1e-3
    controller = _approach_controller(sigma_um, sigmas_milli, lag_ms)
    _damper_bounds(controller, np.full(8, np.inf))
    readings = np.full(8, np.inf)
    readings[3] = 0.2 - depth
    got = _damper_bounds(controller, readings)[3]
    band = sigmas * sigma * math.sqrt(2.0)
    margin = sigmas * sigma + 0.5 * lag_ms * 1e-3
    rate = 0.0 if depth <= band else -0.5
    want = 0.5 * (max(0.0, 0.2 - depth - margin) - 0.04) + rate
    assert got == pytest.approx(want, rel=1e-9, abs=1e-9)


def test_a_planned_reference_maps_what_the_cells_read_not_the_dampers_caution(monkeypatch):
    """With a declared noise (a 4 mm margin) and a hold, the damper rows read a return 4 mm nearer
    and a lost one held; the replanner's map of sensed points gets the readings as the cells gave
    them: 55 mm, then nothing."""
    from lexstack.runtime import planning
    text = (SPECS / "ur5_skin_replan.stack").read_text()
    text = text.replace("range 6 cm,", "range 6 cm, noise 2 mm, hold 50 ms,", 1)
    assert "noise 2 mm" in text
    seen = []
    monkeypatch.setattr(planning.Replanner, "see", lambda self, t, q, distances: seen.append(distances["skin"].copy()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpecWarning)        # the margin reaches the range: warned at check
        controller = lexstack.load(text, str(SPECS / "scenarios" / "ur5-test1.yaml"))
    controller.reset(RobotState(Q, np.zeros(6)))
    readings = np.full(8, np.inf)
    readings[2] = 0.055
    got = _damper_bounds(controller, readings)[2]
    assert got == pytest.approx(0.1 * (0.055 - 0.004 - 0.058), rel=1e-9)
    controller.step(RobotState(Q, np.zeros(6)), {"skin": np.full(8, np.inf)}, time_s=controller.dt)
    assert controller.counters["held_returns"] == 1
    assert len(seen) == 2 and seen[0][2] == 0.055 and np.isinf(seen[1]).all()
