"""Runtime faults are detected, handled by the documented fallback, counted — and never end a run."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lexstack.dsl.scenario import SensorFault
from lexstack.runtime.loading import prepare
from lexstack.runtime.hqp import QPBackend, QPError
from lexstack.runtime.loop import RunOptions, Simulation

from conftest import SPECS


def setup(scenario="ur5-test2.yaml"):
    return prepare(str(SPECS / "ur5_skin.stack"), str(SPECS / "scenarios" / scenario))


def test_sensor_faults_trigger_the_hold_fallback():
    _, sc, robot, compiled = setup()
    faults = (SensorFault(sensor="skin", cell=1, fault="nan", start=0.5, end=0.6),
              SensorFault(sensor="skin", cell=2, fault="inf", start=1.0, end=1.05),
              SensorFault(sensor="skin", cell=3, fault="negative", start=1.5, end=1.52),
              SensorFault(sensor="skin", cell=4, fault="stale", start=2.0, end=2.5))
    sc = dataclasses.replace(sc, sensor_faults=faults)
    r = Simulation(compiled, robot, sc, RunOptions(clearance=False)).run(3.0)
    s = r.summary
    assert s["ticks"] == 300                       # the run went on
    assert s["sensor_faults"] > 0 and s["fallback_ticks"] == s["sensor_faults"]
    held = r.log["status"] == 2
    assert np.all(r.log["cmd"][held] == 0.0)        # hold: zero joint velocity
    t = r.log["t"][held]
    assert ((t >= 0.5) & (t <= 0.61)).any() and ((t >= 2.0) & (t <= 2.51)).any()
    # stale data is only a fault once it is older than the allowed age
    assert not ((t > 2.0) & (t < 2.02)).any()


class _Broken(QPBackend):
    """A backend (the interface's defaults for the rest) whose solves fail in bursts."""

    name = "broken"

    def __init__(self, every: int, burst: int = 4):
        self.every, self.burst, self.calls = every, burst, 0

    def solve(self, *a, **kw):
        self.calls += 1
        if self.calls % self.every < self.burst:     # a burst of failures: every path of a tick fails
            raise QPError("injected failure")
        from lexstack.runtime.hqp import DaqpBackend
        return DaqpBackend().solve(*a, **kw)


def test_solver_failures_fall_back_and_are_counted():
    _, sc, robot, compiled = setup()
    sim = Simulation(compiled, robot, sc, RunOptions(clearance=False))
    sim.controller.solver.backend = _Broken(every=20)
    sim.controller.solver.backup = None
    s = sim.run(2.0).summary
    assert s["ticks"] == 200
    assert s["solver_failures"] > 0 and s["fallback_ticks"] >= s["solver_failures"]


def test_backup_backend_absorbs_main_backend_failures():
    _, sc, robot, compiled = setup()
    sim = Simulation(compiled, robot, sc, RunOptions(clearance=False))
    sim.controller.solver.backend = _Broken(every=20)
    s = sim.run(1.0).summary
    assert s["solver_failures"] == 0 and sim.controller.solver.backup_solves > 0


def test_nonfinite_rows_are_caught(monkeypatch):
    _, sc, robot, compiled = setup()
    sim = Simulation(compiled, robot, sc, RunOptions(clearance=False))
    rows = sim.controller.tick_inputs.rows
    real = rows.evaluate
    count = {"n": 0}

    def corrupt(p=None):
        count["n"] += 1
        if count["n"] % 10 == 0:
            rows.packed[0] = np.nan                  # a NaN joint reading reaches the compiled rows
        return real(p)
    monkeypatch.setattr(rows, "evaluate", corrupt)
    s = sim.run(1.0).summary
    assert s["nonfinite_rows"] == 10 and s["fallback_ticks"] == 10 and s["ticks"] == 100


def test_infeasible_hard_rows_fall_back():
    import dataclasses as dc
    from lexstack.dsl import spec as S
    from lexstack.runtime.loading import prepare as prep
    spec, sc, robot, _ = setup()
    # a hard level that asks for two different shoulder velocities at once
    bad = S.Level(name="impossible", hard=True, tasks=(
        S.Expression(name="a", constraint=_c("q[0]", "==", 1.0), gain=1.0),
        S.Expression(name="b", constraint=_c("q[0]", "==", -1.0), gain=1.0)))
    spec2 = dc.replace(spec, levels=(bad,) + spec.levels)
    _, _, _, compiled = prep(spec2)
    s = Simulation(compiled, robot, sc, RunOptions(clearance=False)).run(0.5).summary
    assert s["ticks"] == 50 and s["hard_infeasible"] == 50 and s["fallback_ticks"] == 50


def _c(lhs, op, value):
    from lexstack.dsl import expr as ex
    return ex.Constraint(op, ex.Index(ex.Sym("q"), (int(lhs[2]),)), ex.Num(value))


@pytest.mark.parametrize("spec_name", ["ur5_skin.stack.yaml", "talos_robust.stack.yaml"])
def test_the_compiled_rows_check_is_a_look_at_every_entry(spec_name):
    """rows_finite (from the checks the compiled function returns) against a look at every entry of
    the evaluated rows — A blocks, the torque map and the normal equations finite, bounds not NaN
    (±inf allowed) — with a NaN, ±inf or a huge value put into each parameter in turn (some reach
    only the bounds: the bias forces, the references), on random values."""
    compiled = _compiled(spec_name)
    ev = compiled.evaluator()
    rng = np.random.default_rng(11)
    caught = {"matrices": 0, "bounds only": 0}
    for slot in compiled.params:
        a, b = compiled.param_offsets[slot.name]
        for bad in (None, np.nan, np.inf, -np.inf, 1e300):
            p = rng.normal(size=compiled.n_params)
            if bad is not None:
                p[rng.integers(a, b)] = bad
            ev.evaluate(p)
            A, lb, ub, _ = ev.stacked
            tau = ev.command_map()
            matrices = [A] + ([tau[0]] if tau is not None else []) + (list(ev.normal) if ev.normal is not None else [])
            bounds = [lb, ub] + ([tau[1]] if tau is not None else [])
            finite = all(np.isfinite(m).all() for m in matrices)
            no_nan = not any(np.isnan(x).any() for x in bounds)
            # a sum of finite entries can overflow: the check then says "not finite", never the
            # reverse; so finite rows must pass where no order of summing them can overflow
            count = sum(m.size for m in matrices)
            if finite and no_nan and max(np.abs(m).max(initial=0.0) for m in matrices) < 1e307 / count:
                assert ev.rows_finite(), (slot.name, bad)
            elif not (finite and no_nan):
                assert not ev.rows_finite(), (slot.name, bad)
                caught["matrices" if not finite else "bounds only"] += 1
    assert caught["matrices"] > 0
    if spec_name.startswith("talos"):        # h and the references reach bounds the normal equations do not
        assert caught["bounds only"] > 0


_compiled_cache: dict = {}


def _compiled(spec_name):
    if spec_name not in _compiled_cache:
        from lexstack.compiler.resolve import resolve
        from lexstack.compiler.stack import compile_spec
        from lexstack.dsl import load_spec
        from conftest import SPECS
        spec = load_spec(SPECS / spec_name)
        _compiled_cache[spec_name] = compile_spec(spec, resolve(spec))
    return _compiled_cache[spec_name]


def test_a_backend_that_raises_gives_failed_and_the_fallback_and_the_next_tick_solves():
    """Any exception from inside the hierarchy solver (as DAQP's 'Model has not been set up. Call
    setup() first.' from a warm start) becomes a FAILED step with the fallback command, counted and
    with its reason; the solver's kept state is dropped, and the next tick solves again."""
    import numpy as np
    import lexstack
    from lexstack.runtime.controller import RobotState, StepStatus
    ctl = lexstack.load("ur5_skin.stack", "ur5-test1.yaml")
    state = RobotState(np.radians([0, -90, 0, -90, 0, 0]), np.zeros(6))
    skin = {"skin": np.full(8, np.inf)}
    assert ctl.step(state, skin).status is StepStatus.OK
    solve = ctl.solver.solve
    calls = []

    def broken(*a, **k):
        calls.append(1)
        raise RuntimeError("Model has not been set up. Call setup() first.")
    ctl.solver.solve = broken
    step = ctl.step(state, skin)
    assert step.status is StepStatus.FAILED and "solver raised RuntimeError: Model has not been set up" in step.reason
    assert np.all(step.command == 0) and ctl.counters["solver_exceptions"] == 1 == ctl.counters["solver_failures"]
    assert ctl.solver.screened.warm is None and ctl.solver.screened.age is None
    ctl.solver.solve = solve
    assert ctl.step(state, skin).status is StepStatus.OK and calls == [1]
