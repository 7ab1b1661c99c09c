"""Lost returns held (a sensor group's ``hold``, runtime/skin_hold.py): a cell that reads nothing
sooner than its obstacle could have left the range keeps its last return (nearer by the obstacle
speed bound), for at most ``hold``; then it is a sensor fault. Checked cell by cell against the
policy written out here, and through the controller: the damper row of a dropped cell stays on the
tick it drops."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import lexstack
from lexstack.runtime.controller import RobotState, StepStatus
from lexstack.runtime.skin_hold import ReadingHold

from conftest import SPECS

RANGE, HOLD, SPEED, DT = 0.06, 0.05, 0.5, 0.01


@settings(max_examples=300, deadline=None)
@given(st.floats(0.0, RANGE, exclude_max=True), st.integers(1, 12), st.floats(0.05, 3.0), st.floats(0.0, 0.1),
       st.one_of(st.just(0.0), st.floats(0.0, 0.02)), st.sampled_from(["cautious", "plausible"]))
def test_a_lost_return_is_held_nearer_by_the_speed_bound_until_it_could_have_left(d, ticks, speed, hold, margin,
                                                                                  release):
    """``margin``: how far the group's declared noise and lag say the return may be off. ``cautious``:
    it is believed gone only when even the nearer reading, d − margin, could have left the range;
    ``plausible``: when the farther one, d + margin, could have."""
    h = ReadingHold(1, RANGE, hold, speed, margin, release)
    h.apply(np.array([d]), 0.0)
    for k in range(1, ticks + 1):
        out, expired, _ = h.apply(np.array([math.inf]), k * DT)
    age = ticks * DT
    taken = d - margin if release == "cautious" else d + margin
    could_have_left = taken + speed * age >= RANGE
    if could_have_left:
        assert out[0] == math.inf and expired.size == 0
    elif age > hold:
        assert expired.tolist() == [0]
    else:
        assert out[0] == pytest.approx(max(0.0, d - speed * age)) and expired.size == 0


def _held_cell_by_cell(calls, range_m, hold, speed, margin, release):
    """The module's policy written out per cell (the oracle of the test below): per call the readings
    the rows get, the cells held past ``hold``, and how many were held."""
    offset = -margin if release == "cautious" else margin
    memory = [None] * len(calls[0][0])          # per cell: (last return [m], its time [s]) or None
    out = []
    for readings, t in calls:
        got, expired, held = [], [], 0
        for i, r in enumerate(readings):
            if math.isfinite(r):
                memory[i] = (r, t)
                got.append(r)
                continue
            if memory[i] is None:
                got.append(math.inf)
                continue
            d, t_return = memory[i]
            age = t - t_return
            if d + offset + speed * age >= range_m:          # could have left: believed gone
                memory[i] = None
                got.append(math.inf)
            elif age > hold:
                expired.append(i)
                got.append(math.inf)
            else:
                got.append(max(0.0, d - speed * age))
                held += 1
        out.append((got, expired, held))
    return out


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6), st.integers(1, 40), st.floats(0.0, 0.9),
       st.floats(0.0, 0.01), st.sampled_from(["cautious", "plausible"]))
def test_the_hold_is_the_policy_cell_by_cell_over_irregular_dropouts(seed, cells, calls, drop, margin, release):
    """Several cells that drop their returns at random, read at irregular times (1-30 ms apart), some
    returns beyond the range: every call's readings, expired cells and held count are the oracle's."""
    rng = np.random.default_rng(seed)
    t, sequence = 0.0, []
    for _ in range(calls):
        t += float(rng.uniform(0.001, 0.03))
        readings = rng.uniform(0.0, RANGE * 1.2, cells)
        readings[rng.random(cells) < drop] = math.inf
        sequence.append((readings, t))
    h = ReadingHold(cells, RANGE, HOLD, SPEED, margin, release)
    for (readings, t), (got, expired, held) in zip(sequence, _held_cell_by_cell(sequence, RANGE, HOLD, SPEED, margin,
                                                                              release)):
        out, out_expired, out_held = h.apply(readings.copy(), t)
        np.testing.assert_allclose(out, got, rtol=0, atol=1e-15)
        assert out_expired.tolist() == expired and out_held == held


def test_returns_pass_unchanged_and_a_cell_that_never_saw_anything_is_not_held():
    h = ReadingHold(3, RANGE, HOLD, SPEED)
    for k in range(5):
        readings = np.array([0.02 + 0.001 * k, math.inf, 0.05])
        out, expired, _ = h.apply(readings, k * DT)
        np.testing.assert_array_equal(out, readings)
        assert expired.size == 0
    assert h.held == 0


def _ur5():
    return lexstack.load(str(SPECS / "ur5_skin.stack"))


def _step(c, reading, k):
    q = np.array([0.0, -1.2, 1.0, -1.4, -1.57, 0.0])
    return c.step(RobotState(q, np.zeros(6)), {"skin": reading}, time_s=k * c.dt)


def test_a_dropped_cell_keeps_its_damper_row_on_the_tick_it_drops():
    """Cell 2 sees the obstacle at 40 mm, then reads nothing. The rows' bounds of that tick are those
    of a reading of 40 mm − 0.5 m/s × 10 ms = 35 mm, not those of nothing seen, and the tick counts
    one held return."""
    c = _ur5()
    seen = np.full(8, math.inf)
    seen[2] = 0.04
    _step(c, seen, 0)
    dropped = np.full(8, math.inf)
    step = _step(c, dropped, 1)
    assert step.status is StepStatus.OK and c.counters["held_returns"] == 1
    held_bounds = c.tick_inputs.rows.stacked[2].copy()
    d = _ur5()
    _step(d, seen, 0)
    explicit = np.full(8, math.inf)
    explicit[2] = 0.04 - 0.5 * 0.01
    _step(d, explicit, 1)
    np.testing.assert_allclose(held_bounds, d.tick_inputs.rows.stacked[2])
    free = _ur5()
    _step(free, np.full(8, math.inf), 0)
    _step(free, dropped, 1)
    assert not np.allclose(held_bounds, free.tick_inputs.rows.stacked[2])


def test_a_lost_return_held_past_its_hold_is_a_sensor_fault():
    c = _ur5()
    seen = np.full(8, math.inf)
    seen[5] = 0.01          # 1 cm: the obstacle cannot leave 6 cm in 50 ms at 0.5 m/s
    _step(c, seen, 0)
    statuses = [_step(c, np.full(8, math.inf), k).status for k in range(1, 8)]
    assert statuses[:5] == [StepStatus.OK] * 5          # 10-50 ms: held
    assert statuses[5] is StepStatus.FALLBACK            # 60 ms > hold
    assert c.counters["sensor_faults"] >= 1 and c.counters["held_returns"] == 5


def test_a_hold_with_a_rule_it_does_not_know_is_refused():
    from lexstack.dsl.errors import LexstackError
    with pytest.raises(LexstackError, match="cautious, plausible"):
        ReadingHold(1, RANGE, HOLD, SPEED, 0.01, "eventually")


@pytest.mark.parametrize("form", ["stack", "yaml"])
def test_the_release_rule_is_declared_with_the_group(form, tmp_path):
    """``release plausible`` in either spec form reaches the controller's hold: a return 5 mm inside
    the 6 cm range of a group that declares a 2 mm noise (margin 4 mm at sigmas 2), lost, is believed
    gone on the tick it drops (55 + 4 + 5 ≥ 60 mm); as ``cautious`` (the default) it is held."""
    held = {}
    for release in ("cautious", "plausible"):
        if form == "stack":
            text = (SPECS / "ur5_skin.stack").read_text()
            text = text.replace("range 6 cm,", f"range 6 cm, noise 2 mm, release {release},", 1)
            path = tmp_path / f"{release}.stack"
        else:
            text = (SPECS / "ur5_skin.stack.yaml").read_text()
            text = text.replace("range: 6 cm", f"range: 6 cm, noise: 2 mm, release: {release}", 1)
            path = tmp_path / f"{release}.stack.yaml"
        assert release in text
        path.write_text(text)
        c = lexstack.load(str(path))
        seen = np.full(8, math.inf)
        seen[2] = 0.055
        _step(c, seen, 0)
        _step(c, np.full(8, math.inf), 1)
        held[release] = c.counters["held_returns"]
    assert held == {"cautious": 1, "plausible": 0}
