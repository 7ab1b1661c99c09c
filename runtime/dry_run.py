"""`lexstack check`'s dry run: what a run does before its first tick, and that tick, with every
failure put at the declaration it comes from (:func:`dry_run`). Apart from
:mod:`lexstack.runtime.loading` because it runs the simulated loop, which loads through that module."""
from __future__ import annotations

from lexstack.compiler.resolve import reporter_for
from lexstack.compiler.robots import RobotModel
from lexstack.compiler.stack import CompiledStack, compile_spec
from lexstack.dsl import scenario as SC
from lexstack.dsl import spec as S
from lexstack.dsl.errors import SpecError


#: stacks compiled by :func:`dry_run` in this process, by spec hash (``lexstack check`` of a spec with
#: several scenarios compiles it once)
_DRY_RUN_STACKS: dict[str, CompiledStack] = {}


def dry_run(spec: S.Spec, robot: RobotModel, scenario: SC.Scenario | None = None) -> CompiledStack:
    """Everything a run does before its first tick, and that tick: the skin's cells on the robot's
    geometry, the compiled stack, the MuJoCo scene (the robot file as MuJoCo reads it, the
    scenario's obstacles) and one tick of the simulated loop from the initial state. What fails is
    a SpecError at the declaration it comes from — a sensor, else the robot line or the spec.
    Returns the compiled stack."""
    from lexstack.compiler.skin import SkinError, expand_sensors
    from lexstack.compiler.stack import spec_hash
    from lexstack.dsl.errors import LexstackError

    from .loop import RunOptions, Simulation
    from .references import ReferenceSetupError

    rep = reporter_for(spec)
    key = spec_hash(spec, robot, {"disable": []})
    try:
        compiled = _DRY_RUN_STACKS.get(key) or compile_spec(spec, robot)
    except SpecError:
        raise
    except SkinError:
        # which sensor: its cells alone (done only on failure: a big skin's cells take a while)
        for sensor in spec.sensors:
            try:
                expand_sensors(_only_sensor(spec, sensor), robot)
            except SkinError as exc:
                rep.error(sensor.loc, f"sensor '{sensor.name}': {exc}")
        rep.raise_if_any()
        raise
    except LexstackError as exc:
        raise rep.fail(spec.loc, f"the stack cannot be compiled: {exc}") from None
    _DRY_RUN_STACKS[key] = compiled
    try:
        options = RunOptions(clearance=False, detailed_log=False, plan_worker="thread")
        sim = Simulation(compiled, robot, scenario, options)
    except LexstackError as exc:
        raise rep.fail(spec.robot.loc, f"the simulation cannot be built for robot '{robot.name}': {exc}") from None
    try:
        sim.run(duration=compiled.dt)
    except ReferenceSetupError as exc:
        if scenario is not None:            # alone, a spec may leave a reference's data to its scenario
            raise rep.fail(spec.loc, f"the first tick cannot start: {exc}") from None
    finally:
        sim.controller.close()
    return compiled


def _only_sensor(spec: S.Spec, sensor) -> S.Spec:
    import dataclasses
    return dataclasses.replace(spec, sensors=(sensor,))
