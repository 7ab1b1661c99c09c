"""Simulated proximity skin: readings, synthetic distances, what a real cell does to them (a
scenario's ``skin_models``: noise, dropouts, lag, quantization, a sample rate) and injected faults.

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


class CellEffects:
    """One sensor group's :class:`~lexstack.dsl.scenario.SkinModel` on its raw readings (MuJoCo's
    convention: metres, −1 for no return), seeded. Each sample of the true distances gets Gaussian
    noise (a return pushed below 0 reads 0, beyond ``range_m`` reads no return), is quantized, and
    drops out (no return) with the model's probability; a sample is taken every ``1 / rate`` and
    held in between; and it arrives ``lag`` later (before the first one has arrived, the first is
    read). ``dropouts`` counts the returns dropped (a cell that saw something read as seeing nothing)."""

    def __init__(self, model: SC.SkinModel, cells: int, range_m: float, dt: float, seed: int):
        self.model = model
        self.range_m = range_m
        self.lag_ticks = int(round(model.lag / dt))
        self.every = max(1, int(round(1.0 / (model.rate * dt)))) if model.rate is not None else 1
        # one stream per group, the same for every run of the scenario's seed
        self.rng = np.random.default_rng([seed, sum(ord(ch) for ch in model.sensor), len(model.sensor)])
        self.sampled = np.full(cells, NO_HIT)
        self.queue: list[np.ndarray] = []
        self.dropouts = 0

    def apply(self, true: np.ndarray, tick: int) -> np.ndarray:
        """The reading the driver reports this tick, from this tick's true readings [m, −1: no hit]."""
        m = self.model
        if tick % self.every == 0:
            hit = true != NO_HIT
            value = true.copy()
            if m.noise > 0:
                value[hit] += m.noise * self.rng.standard_normal(int(hit.sum()))
                value[hit] = np.maximum(value[hit], 0.0)
            if m.quantization > 0:
                value[hit] = np.round(value[hit] / m.quantization) * m.quantization
            value[hit & (value > self.range_m)] = NO_HIT
            if m.dropout > 0:
                dropped = self.rng.random(true.size) < m.dropout
                self.dropouts += int((dropped & (value != NO_HIT)).sum())
                value[dropped] = NO_HIT
            self.sampled = value
        self.queue.append(self.sampled)
        if len(self.queue) > self.lag_ticks + 1:
            self.queue.pop(0)
        return self.queue[0].copy()

    def describe(self) -> str:
        m = self.model
        parts = [f"noise {m.noise * 1000:g} mm", f"dropout {m.dropout * 100:g} %", f"lag {m.lag * 1000:g} ms"]
        if m.quantization:
            parts.append(f"quantization {m.quantization * 1000:g} mm")
        if m.rate is not None:
            parts.append(f"rate {m.rate:g} Hz")
        return ", ".join(parts)


class SkinSensing:
    """Turns the world's rangefinder data (or a scenario's synthetic distances) into controller inputs.
    ``ranges``: each group's range [m] (the cells' models need it; without one a group has none),
    ``dt``: the control period [s]."""

    def __init__(self, world, groups: dict[str, int], scenario: SC.Scenario | None, max_age: int = 2,
                 ranges: dict[str, float] | None = None, dt: float = 0.01):
        self.world = world
        self.groups = groups                        # group -> number of cells
        self.max_age = max_age
        self.ranges = dict(ranges or {})
        seed = scenario.seed if scenario is not None else 0
        self.effects = {m.sensor: CellEffects(m, groups[m.sensor], self.ranges.get(m.sensor, np.inf), dt, seed)
                        for m in (scenario.skin_models if scenario is not None else ()) if m.sensor in groups}
        #: this tick's true readings per group [m, −1: no hit], before the cells' effects and faults
        self.true: dict[str, np.ndarray] = {}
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
            self.true[group] = values.copy()
            if group in self.effects:
                values = self.effects[group].apply(values, tick)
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

    def true_min(self) -> float | None:
        """The smallest true distance this tick over every group's cells [m] (nothing seen: the
        group's range); None without a group."""
        if not self.true:
            return None
        mins = [float(np.where(v == NO_HIT, self.ranges.get(g, np.inf), v).min()) if v.size else np.inf
                for g, v in self.true.items()]
        return min(mins)

    @property
    def dropouts(self) -> int:
        """Returns dropped by the cells' models so far."""
        return sum(e.dropouts for e in self.effects.values())
