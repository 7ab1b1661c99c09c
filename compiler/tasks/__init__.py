"""Task families: one module each, one contract.

A family module declares ``TASK`` (the spec node class it lowers) and ``lower(task, ctx) ->
Rows``; see :mod:`lexstack.compiler.lowering` for the decision variables and parameters.
Optionally ``MONITOR`` names a per-run summary key: the runtime then logs the task's row
rates A x and bounds ub every tick and reports their largest violation under that key
(``{key}_max_violation_{MONITOR_UNIT}``, unit ``mps`` unless the family names another) and the
ticks on which one was violated (``{key}_violated_ticks``); ``MONITOR_ROWS(row_name) -> bool``
picks the rows when only some of the task's rows share that unit.
``GAUGE(task) -> (name, unit, scale, offset)`` names a quantity the monitored rows' bounds tell
(value = scale · ub + offset where ub is finite); the runtime logs it per tick and reports its
smallest value (``{name}_min_{unit}``).
``DAMPER = True`` marks rows that hold the robot back from an obstacle: a planned reference
replans when the tracking stalls while one of them is active.
``check_robot(task, spec, robot) -> [(field, message, hint)]`` finds what only the robot model
can tell is wrong with a task (``lexstack check`` reports each at the task's field, "" for the
task itself, as an error).
Every module in this package is discovered: adding a kind needs no edit here.
"""
from __future__ import annotations

import importlib
import pkgutil

FAMILIES = {}
for _info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
    _module = importlib.import_module(f"{__name__}.{_info.name}")
    if hasattr(_module, "TASK") and hasattr(_module, "lower"):
        FAMILIES[_module.TASK] = _module

#: spec node class -> its lowering
LOWERINGS = {cls: module.lower for cls, module in FAMILIES.items()}

#: spec node class -> its robot-model check (families that have one)
ROBOT_CHECKS = {cls: module.check_robot for cls, module in FAMILIES.items() if hasattr(module, "check_robot")}
