"""Simulated proximity skin: readings, synthetic distances and injected faults.

A driver for MuJoCo's rangefinders (or a scenario's synthetic distances). Its raw
convention is MuJoCo's: a distance in metres, or −1 when no ray of the cell hits
anything within range. It hands the controller the controller's convention —
``math.inf`` for "nothing seen" — and NaN for every reading this driver cannot
produce: NaN, ±inf, negative other than −1, or stale (its sample time has not
advanced for more than ``max_age`` ticks). The controller treats NaN as a sensor
fault (fallback command, counted; see :mod:`lexstack.runtime.controller`).
"""
from __future__ import annotations

import numpy as np

from lexstack.dsl import scenario as SC

NO_HIT = -1.0


def _profile(samples) -> tuple[np.ndarray, np.ndarray]:
    return np.array([s.time for s in samples]), np.array([s.distance for s in samples])


class SkinSensing:
    """Turns the world's rangefinder data (or a scenario's synthetic distances) into controller inputs."""

    def __init__(self, world, groups: dict[str, int], scenario: SC.Scenario | None, max_age: int = 2):
        self.world = world
        self.groups = groups                        # group -> number of cells
        self.max_age = max_age
        self.synthetic: dict[str, tuple] = {}
        self.faults = list(scenario.sensor_faults) if scenario is not None else []
        syn = scenario.synthetic_distances if scenario is not None else None
        if syn is not None:
            default = _profile(syn.default)
            cells = {c.cell: _profile(c.profile) for c in syn.cells}
            self.synthetic[syn.sensor] = (default, cells)
        self.last_value = {g: np.full(n, NO_HIT) for g, n in groups.items()}
        self.sample_tick = {g: np.zeros(n, dtype=int) for g, n in groups.items()}

    def raw(self, group: str, t: float) -> np.ndarray:
        """Readings as a driver reports them (−1: no hit), before fault injection."""
        if group in self.synthetic:
            (dt, dd), cells = self.synthetic[group]
            out = np.full(self.groups[group], float(np.interp(t, dt, dd)))
            for i, (ct, cd) in cells.items():
                if i < out.size:
                    out[i] = float(np.interp(t, ct, cd))
            return out
        return self.world.read_skin(group)

    def read(self, t: float, tick: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """(controller distances [m, inf = nothing seen, NaN = invalid reading], raw readings)."""
        distances, raws = {}, {}
        for group, n in self.groups.items():
            values = self.raw(group, t)
            stamp = np.full(n, tick)
            for f in self.faults:
                if f.sensor == group and f.start <= t <= f.end and f.cell < n:
                    if f.fault == "nan":
                        values[f.cell] = np.nan
                    elif f.fault == "inf":
                        values[f.cell] = np.inf
                    elif f.fault == "negative":
                        values[f.cell] = -0.5
                    elif f.fault == "stale":
                        values[f.cell] = self.last_value[group][f.cell]
                        stamp[f.cell] = self.sample_tick[group][f.cell]
            self.last_value[group] = values.copy()
            self.sample_tick[group] = stamp
            bad = ~np.isfinite(values) | ((values < 0) & (values != NO_HIT)) | (tick - stamp > self.max_age)
            d = np.where(values == NO_HIT, np.inf, values)
            d[bad] = np.nan
            distances[group] = d
            raws[group] = values
        return distances, raws
