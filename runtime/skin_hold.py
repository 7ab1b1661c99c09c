"""Lost returns of a proximity skin, held (a sensor group's ``hold`` and ``approach``).

A real cell sometimes reports nothing where something is: no return, read as "nothing seen"
(``inf``). Taken as it comes, that reading releases the cell's damper row for the tick, and a
task pushing the robot toward the obstacle moves it in. The policy, per cell:

* a return (a finite reading) is taken as it is and remembered with its time;
* a cell that reads nothing ``a`` seconds after a return at ``d`` is believed when its obstacle
  could have left the range since, ``d + approach·a ≥ range``; otherwise the return was lost: the
  cell reads ``max(0, d − approach·a)``, the nearest the obstacle could have come — for at most
  ``hold`` seconds;
* a lost return held longer than ``hold`` is a sensor fault (the controller's fallback, counted).

Every held reading is counted (``held_returns``). The policy changes nothing while every cell
returns what it sees, and nothing for a cell that has seen nothing since the controller started.
"""
from __future__ import annotations

import numpy as np


class ReadingHold:
    """The policy above for one sensor group: ``range_m`` [m], ``hold_s`` [s], ``approach_mps`` [m/s],
    ``cells`` readings a tick."""

    def __init__(self, cells: int, range_m: float, hold_s: float, approach_mps: float):
        self.range_m = range_m
        self.hold_s = hold_s
        self.approach = approach_mps
        self.last_return = np.full(cells, np.inf)
        self.last_time = np.full(cells, -np.inf)
        self.held = 0

    def reset(self) -> None:
        self.last_return[:] = np.inf
        self.last_time[:] = -np.inf

    def apply(self, readings: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, int]:
        """(the readings the rows get [m], the cells whose lost return is held past ``hold``, how many
        were held) at time ``t`` [s]; ``readings`` [m, inf: nothing seen] are validated (no NaN, none
        negative)."""
        out = readings.copy()
        seen = np.isfinite(readings)
        self.last_return[seen] = readings[seen]
        self.last_time[seen] = t
        age = t - self.last_time
        lost = ~seen & np.isfinite(self.last_return) & (self.last_return + self.approach * age < self.range_m)
        expired = lost & (age > self.hold_s)
        keep = lost & ~expired
        out[keep] = np.maximum(0.0, self.last_return[keep] - self.approach * age[keep])
        held = int(keep.sum())
        self.held += held
        return out, np.nonzero(expired)[0], held
