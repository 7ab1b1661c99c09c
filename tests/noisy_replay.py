"""The states a closed-loop Talos run's controller read through a state estimator's noise (shared by
the tests that replay them: no two ticks alike, the capture-point rows active from tick ~154).

The run uses a copy of the bundled spec whose capture point looks one control period ahead
(2 ms, thesis Table 3.2): under that noise its rows cannot always be met, which is what the
tests of the relaxed path need. The bundled specs' 20 ms horizon leaves no relaxed tick on these
states (docs/balance.md)."""
from __future__ import annotations

import numpy as np

import os
import tempfile
from pathlib import Path

from lexstack.runtime.loading import find_file, prepare
from lexstack.runtime.loop import RunOptions, Simulation
from lexstack.runtime.noise import ESTIMATOR


#: the bundled specs' capture-point horizon, and the one the relaxed-path tests run with
BUNDLED_HORIZON, RELAXING_HORIZON = "horizon: 20 ms", "horizon: 2 ms"


def with_period_horizon(spec_name: str) -> str:
    """The path of a copy of bundled spec ``spec_name`` whose capture point looks one control
    period ahead (Table 3.2's Δt) instead of 20 ms."""
    text = find_file(spec_name).read_text(encoding="utf-8")
    if text.count(BUNDLED_HORIZON) != 1:
        raise ValueError(f"{spec_name}: expected one capture point with '{BUNDLED_HORIZON}'")
    folder = Path(tempfile.gettempdir()) / "lexstack-tests-2ms-horizon"
    folder.mkdir(exist_ok=True)
    path = folder / spec_name
    # written whole and renamed: test workers may make the same copy at once
    partial = folder / f"{spec_name}.{os.getpid()}.part"
    partial.write_text(text.replace(BUNDLED_HORIZON, RELAXING_HORIZON), encoding="utf-8")
    os.replace(partial, path)
    return str(path)


def noisy_talos_run(spec_name: str, ticks: int, scenario_name: str = "balance-test2.yaml"):
    """(spec path, scenario path, [(q, v, t)] of the first ``ticks`` ticks the controller read): the
    bundled spec ``spec_name`` with its capture point one period ahead (module docstring)."""
    spec, scenario = with_period_horizon(spec_name), str(find_file(scenario_name))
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
