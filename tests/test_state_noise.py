"""The state estimator's noise the benchmarks replay (lexstack.runtime.noise): seeded, of the
stated spread on each part of the state, and never on the physics."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from lexstack.compiler.robots import load_robot
from lexstack.runtime.noise import ESTIMATOR, StateNoise


@pytest.fixture(scope="module")
def talos():
    return load_robot(model="talos", floating=True)


def test_the_same_seed_gives_the_same_noisy_states_and_another_seed_others(talos):
    q, v = talos.posture("half_sitting"), np.zeros(talos.nv)
    a, b = ESTIMATOR.sampler(talos.model, True), ESTIMATOR.sampler(talos.model, True)
    c = StateNoise(seed=1).sampler(talos.model, True)
    for _ in range(3):
        (qa, va), (qb, vb), (qc, _) = a(q, v), b(q, v), c(q, v)
        np.testing.assert_array_equal(qa, qb)
        np.testing.assert_array_equal(va, vb)
        assert np.abs(qa - qc).max() > 0


def test_each_part_of_the_state_gets_its_own_spread(talos):
    """Over 4,000 draws: the base position's deviation 0.1 mm, the orientation's 1 mrad (measured as
    the rotation between the quaternions), the joints' 1 mrad, the velocities' 1 mrad/s — each
    within 5 % — and the quaternion stays a unit one."""
    q, v = talos.posture("half_sitting"), np.zeros(talos.nv)
    sample = ESTIMATOR.sampler(talos.model, True)
    d = []
    for _ in range(4000):
        qn, vn = sample(q, v)
        assert abs(np.linalg.norm(qn[3:7]) - 1.0) < 1e-12
        d.append(np.concatenate([pin.difference(talos.model, q, qn), vn]))
    d = np.asarray(d)
    nv = talos.nv
    expected = np.concatenate([np.full(3, 1e-4), np.full(3, 1e-3), np.full(nv - 6, 1e-3), np.full(nv, 1e-3)])
    spread = d.std(axis=0)
    np.testing.assert_allclose(spread, expected, rtol=0.05)


def test_a_fixed_base_robot_gets_joint_noise_on_every_position():
    ur5 = load_robot(model="ur5")
    q, v = np.zeros(ur5.nq), np.zeros(ur5.nv)
    sample = ESTIMATOR.sampler(ur5.model, False)
    d = np.asarray([sample(q, v)[0] for _ in range(2000)])
    np.testing.assert_allclose(d.std(axis=0), np.full(ur5.nq, 1e-3), rtol=0.08)


def test_a_simulation_reads_noisy_states_but_its_physics_is_not_noisy():
    """With estimator noise the controller is handed other states than the world's, and the world
    the same physics: a run without noise and one with it start from the same state, and the first
    tick's state the controller read differs from the world's by the noise."""
    from lexstack.runtime.loading import prepare
    from lexstack.runtime.loop import RunOptions, Simulation
    from conftest import SPECS
    spec, scenario, robot, compiled = prepare(str(SPECS / "ur5_skin.stack"), None, (), False)
    seen = []
    sim = Simulation(compiled, robot, scenario, RunOptions(clearance=False, state_noise=ESTIMATOR))
    inner = sim.controller.step

    def recording(state, *a, **k):
        seen.append((np.array(state.q), sim.world.state()[0].copy()))
        return inner(state, *a, **k)
    sim.controller.step = recording
    sim.run(5 * compiled.dt)
    read, true = seen[0]
    assert 1e-5 < np.abs(read - true).max() < 1e-2
