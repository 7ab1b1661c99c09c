"""Readings of a proximity skin as the damper rows take them: lost returns held (a sensor group's
``hold`` and ``approach``), and every return taken nearer by the group's declared noise and lag.

A real cell sometimes reports nothing where something is: no return, read as "nothing seen"
(``inf``). Taken as it comes, that reading releases the cell's damper row for the tick, and a
task pushing the robot toward the obstacle moves it in. The policy, per cell:

* a return (a finite reading) is taken as it is and remembered with its time;
* a cell that reads nothing ``a`` seconds after a return at ``d`` is believed when its obstacle
  could have left the range since: by the group's ``release`` rule, ``cautious`` (the default)
  ``d − margin + approach·a ≥ range`` — even the nearest the return may really have been could
  have left — or ``plausible`` ``d + margin + approach·a ≥ range`` — the farthest could have
  (``margin``: how far the return may be off, from the group's declared noise and lag, below; 0
  for exact readings, where the two agree); otherwise the return was lost: the cell reads
  ``max(0, d − approach·a)``, the nearest the obstacle could have come — for at most ``hold``
  seconds;
* a lost return held longer than ``hold`` is a sensor fault (the controller's fallback, counted).

Every held reading is counted (``held_returns``). The policy changes nothing while every cell
returns what it sees, and nothing for a cell that has seen nothing since the controller started.

A group that declares its noise σ (``noise``), ``sigmas`` k and ``lag`` L has every return taken
nearer by k σ + approach · L (:func:`nearer`; held ones too): the damper then keeps d_min on a
reading that the true distance exceeds with the probability of k σ of Gaussian noise, and that an
obstacle approaching at ``approach`` cannot have closed during the lag. Readings of nothing stay
nothing: a return lost is the hold's business.
"""
from __future__ import annotations

import numpy as np

from lexstack.dsl.errors import LexstackError
from lexstack.runtime.reductions import any_set

#: a hold's rules for believing a lost return gone (module docstring)
RELEASE_RULES = ("cautious", "plausible")


class HoldRuleError(LexstackError, ValueError):
    """A hold made with a release rule it does not know (the spec language admits only RELEASE_RULES)."""


class ReadingHold:
    """The policy above for one sensor group: ``range_m`` [m], ``hold_s`` [s], ``approach_mps`` [m/s],
    ``margin_m`` [m], ``release`` (one of RELEASE_RULES), ``cells`` readings a tick."""

    def __init__(self, cells: int, range_m: float, hold_s: float, approach_mps: float, margin_m: float = 0.0,
                 release: str = "cautious"):
        if release not in RELEASE_RULES:
            raise HoldRuleError(f"release rule {release!r}: expected one of {', '.join(RELEASE_RULES)}")
        self.range_m = range_m
        self.hold_s = hold_s
        self.approach = approach_mps
        #: how far a return may be off (the group's declared noise and lag) [m]
        self.margin = margin_m
        #: the leave rule: the return's distance taken nearer (cautious) or farther (plausible) by the margin
        self.release = release
        self._offset = -margin_m if release == "cautious" else margin_m
        self.last_return = np.full(cells, np.inf)
        #: per cell, the time of its last return [s] — kept up to date for the cells that remember one
        #: and see nothing (the only ones whose age is read), from the last call's returns
        self.last_time = np.full(cells, -np.inf)
        self._seen_before = np.zeros(cells, dtype=bool)     # the last call's returns, and its time [s]
        self._time_before = -np.inf
        self.held = 0
        # inf as an array of the readings' shape: numpy compares two arrays faster than an array and a scalar
        self._nothing = np.full(cells, np.inf)
        self._nothing.flags.writeable = False

    def reset(self) -> None:
        self.last_return[:] = np.inf
        self.last_time[:] = -np.inf
        self._seen_before = np.zeros(self.last_return.shape, dtype=bool)
        self._time_before = -np.inf

    def apply(self, readings: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, int]:
        """(the readings the rows get [m], the cells whose lost return is held past ``hold``, how many
        were held) at time ``t`` [s]; ``readings`` [m, inf: nothing seen] are validated (no NaN, none
        negative). The readings the rows get are ``readings`` itself when no return is held, else a
        new array.

        A return believed gone is forgotten (its cell remembers nothing): once its obstacle could have
        left the range it could have at any later time too (the rule only grows with the age), so the
        answer is the same, and a skin that sees nothing costs a few array operations a tick."""
        seen = readings < self._nothing     # validated readings: a return is finite
        np.copyto(self.last_return, readings, where=seen)
        # the cells that remember a return and see nothing now: after the copy, the only cells whose
        # memory differs from their reading (a seen cell remembers it; one that sees nothing reads inf)
        remembered = self.last_return != readings
        seen_before, time_before = self._seen_before, self._time_before
        self._seen_before, self._time_before = seen, t
        if not any_set(remembered):
            return readings, _NONE, 0
        # a remembered cell's last return came at the last call if it saw then, else it was
        # remembered at that call too and its time is already kept: a seen cell's time needs
        # writing only once it sees nothing (one array operation fewer on a tick that holds nothing)
        np.copyto(self.last_time, time_before, where=remembered & seen_before)
        age = t - self.last_time
        lost = remembered & (self.last_return + self._offset + self.approach * age < self.range_m)
        self.last_return[remembered & ~lost] = np.inf          # believed gone: forgotten
        if not any_set(lost):
            return readings, _NONE, 0
        out = readings.copy()
        expired = lost & (age > self.hold_s)
        keep = lost & ~expired
        out[keep] = np.maximum(0.0, self.last_return[keep] - self.approach * age[keep])
        held = int(keep.sum())
        self.held += held
        return out, np.nonzero(expired)[0], held


_NONE = np.zeros(0, dtype=np.intp)      # no cell (the expired cells' indices when none expired)
_NONE.flags.writeable = False


def nearer(readings: np.ndarray, margin: float) -> np.ndarray:
    """``readings`` [m, inf: nothing seen] with every return taken ``margin`` [m] nearer (at least 0):
    a new array; nothing seen stays inf."""
    out = readings - margin
    np.maximum(out, 0.0, out=out)
    return out
