"""The states a closed-loop Talos run's controller read through a state estimator's noise (shared by
the tests that replay them: no two ticks alike, the capture-point rows active from tick ~154)."""
from __future__ import annotations

import numpy as np

from lexstack.runtime.loading import find_file, prepare
from lexstack.runtime.loop import RunOptions, Simulation
from lexstack.runtime.noise import ESTIMATOR


def noisy_talos_run(spec_name: str, ticks: int, scenario_name: str = "balance-test2.yaml"):
    """(spec path, scenario path, [(q, v, t)] of the first ``ticks`` ticks the controller read)."""
    spec, scenario = str(find_file(spec_name)), str(find_file(scenario_name))
    _, sc, robot, compiled = prepare(spec, scenario, (), False)
    sim = Simulation(compiled, robot, sc, RunOptions(clearance=False, detailed_log=False, state_noise=ESTIMATOR))
    states = []
    inner = sim.controller.step

    def recording(state, sensors=None, references=None, *, time_s=None):
        states.append((np.array(state.q), np.array(state.v), time_s))
        return inner(state, sensors, references, time_s=time_s)
    sim.controller.step = recording
    sim.run(ticks * compiled.dt)
    return spec, scenario, states
