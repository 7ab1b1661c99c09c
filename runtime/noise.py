"""The noise of a state estimator on the state a controller reads.

A simulation knows the robot's state exactly; a robot knows it through encoders and an estimator
of its floating base. :class:`StateNoise` adds seeded Gaussian noise to what the controller is
given (never to the physics): on the floating base's position [m] and orientation [rad] (a
rotation about a random axis, through pinocchio's ``integrate``), on the joint positions [rad],
and on every velocity entry [rad/s, m/s for the base's linear part]. :data:`ESTIMATOR` is what a
good estimator leaves: 0.1 mm, 1 mrad, 1 mrad and 1 mrad/s. Benchmarks time the tick on such
states by default: the speed of a tick may not depend on its inputs being perfectly consistent.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class StateNoise:
    """Standard deviations of the noise (see the module docstring) and the seed of its draws."""

    base_position_m: float = 1e-4
    base_orientation_rad: float = 1e-3
    joints_rad: float = 1e-3
    velocity: float = 1e-3
    seed: int = 0

    def sampler(self, model: pin.Model, floating: bool) -> Callable[[np.ndarray, np.ndarray],
                                                                   tuple[np.ndarray, np.ndarray]]:
        """A function (q, v) -> (noisy q, noisy v) for ``model`` (nq, nv) drawing from one seeded
        generator: the same sequence of calls gives the same noisy states."""
        rng = np.random.default_rng(self.seed)
        nv = model.nv
        sigma = np.full(nv, self.joints_rad)
        if floating:
            sigma[:3] = self.base_position_m
            sigma[3:6] = self.base_orientation_rad

        def noisy(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            dq = rng.normal(0.0, 1.0, nv) * sigma
            dv = rng.normal(0.0, self.velocity, nv)
            return pin.integrate(model, q, dq), v + dv
        return noisy

    def describe(self) -> str:
        return (f"estimator noise (seed {self.seed}): base {self.base_position_m * 1e3:g} mm, "
                f"{self.base_orientation_rad * 1e3:g} mrad; joints {self.joints_rad * 1e3:g} mrad; "
                f"velocities {self.velocity * 1e3:g} mrad/s")


#: what a good state estimator leaves on a humanoid's state
ESTIMATOR = StateNoise()
#: the names `lexstack bench --state-noise` takes
STATE_NOISE = {"estimator": ESTIMATOR, "none": None}
