"""Shared test configuration: seeded hypothesis profiles and paths."""
from __future__ import annotations

import os
from pathlib import Path

from hypothesis import HealthCheck, settings

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile("dev", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def level_rows(controller, q, v, level: int):
    """(rows, row names) of ``controller``'s level ``level`` (0-based) at state (q, v), without
    solving anything: the rows as the controller's compiled stack evaluates them (no sensors, the
    references at t = 0)."""
    p = controller.tick_inputs.pack(q, v, {}, controller.references.joint_refs(0.0), controller.references.targets)
    return controller.compiled.evaluate_flat(p)[level], controller.levels[level].row_names
