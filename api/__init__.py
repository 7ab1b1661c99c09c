"""lexstack — a declarative language and compiler for prioritized robot control.

The public API (see docs/api.md)::

    import lexstack
    controller = lexstack.load("specs/ur5_skin.stack")          # a path, spec text or a Spec
    step = controller.step(lexstack.RobotState(q, v), {"skin": distances})
    step.command, step.status                                    # joint velocities, StepStatus.OK

Sub-packages: ``lexstack.dsl`` (the spec language), ``lexstack.compiler`` (robot models,
lowering to CasADi), ``lexstack.runtime`` (the controller, solvers, simulation, CLI).
"""
from __future__ import annotations

import importlib.metadata as _md

from lexstack.dsl import LexstackError, SpecError, SpecWarning, load_scenario, load_spec
from lexstack.runtime.controller import (Controller, InputError, InputInfo, RobotState, SensorFault, Step,
                                         StepStatus, Timings, load)
from lexstack.runtime.planning import PlanningOptions
from lexstack.runtime.threads import limit_blas_threads

try:
    __version__ = _md.version("lexstack")
except _md.PackageNotFoundError:  # pragma: no cover - running from an uninstalled tree
    __version__ = "0+unknown"

__all__ = ["Controller", "InputError", "InputInfo", "LexstackError", "PlanningOptions", "RobotState", "SensorFault",
           "SpecError", "SpecWarning", "Step", "StepStatus", "Timings", "limit_blas_threads", "load", "load_scenario",
           "load_spec", "__version__"]
