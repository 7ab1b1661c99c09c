"""Which QP a tick tries first: the one QP, or the least violation of the relaxed tick.

Both orders give the tick the same answer (docs/runtime.md, "The relaxed tick"): the least-violation
QP that finds every level met hands the tick to the one QP as on any tick, and the one QP that is
infeasible hands it to the least violation. Only the cost differs. On a feasible tick the one QP
alone is cheapest; on a relaxed tick its attempt is wasted — it runs to its iteration limit (DAQP
takes long to call an active-set QP infeasible: 60 iterations, ~0.2 ms on Talos) before the least
violation is sought.

The predictor reads one number a tick, the *signal*: how far the previous tick's answer x misses
this tick's rows of the deepest soft inequality level above the last (the level the relaxed tick
tries first; the capture-point rows on Talos), max over its rows of max(A x − ub, lb − A x), in the
rows' own unit. On a noisy Talos robust replay, the 5 % of ticks with the largest signal hold 53 of
the 64 relaxed ones. The least violation comes first when the signal exceeds a threshold that
calibrates itself in those units: it is the signal of the first tick that relaxed after trying the
one QP first, it is lowered (÷ STEP) at every such miss and raised (× STEP) at every false alarm (the
least violation first, and the tick was met). A threshold that moves by the same factor both ways
settles where misses and false alarms are about as frequent, and each costs about as much: the
attempt wasted on a relaxed tick, against a least-violation QP too many on a met one.

Nothing the predictor keeps reaches the answer: it only orders two QPs whose answers are the same.
"""
from __future__ import annotations

import numpy as np

from lexstack.compiler.tick_problem import TickProblem

#: the factor by which the threshold moves at a miss (down) or a false alarm (up)
STEP = 1.25
_UNREAD = object()      # this tick's signal is not read yet


class RelaxedPredictor:
    """The order of a tick's QPs (module docstring). Counts over its life: ``hits`` (the least
    violation came first and the tick relaxed), ``false_alarms`` and ``misses``."""

    def __init__(self):
        self.threshold: float | None = None     # in the unit of the watched level's rows; None: none yet
        self._previous: tuple | None = None     # (problem structure, the last answer x)
        self._level: tuple | None = None        # (problem structure, index of the watched level or None)
        self._tick: TickProblem | None = None   # this tick's problem, from predicts() to learn()
        self._signal_value = _UNREAD            # this tick's signal once read (see signal)
        self.predicted = False                  # this tick's order: the least violation first
        self.hits = 0
        self.false_alarms = 0
        self.misses = 0

    def forget(self) -> None:
        """Start afresh: no previous answer and no threshold."""
        self.threshold = None
        self._previous = None
        self._level = None
        self._tick = None
        self._signal_value = _UNREAD
        self.predicted = False

    def predicts(self, problem: TickProblem) -> bool:
        """Whether this tick's least violation comes first. The signal is read only when it is
        needed: with a threshold, or at a miss (:meth:`learn`) — a stack that never relaxed reads
        none (Talos balance: ~5 µs a tick)."""
        self._tick = problem
        self._signal_value = _UNREAD
        self.predicted = False
        if self.threshold is not None:
            signal = self.signal
            self.predicted = signal is not None and signal > self.threshold
        return self.predicted

    @property
    def signal(self) -> float | None:
        """This tick's signal (module docstring): None with no previous answer of this structure or
        no watched level. Read once a tick, from the problem :meth:`predicts` was given."""
        if self._signal_value is _UNREAD:
            self._signal_value = None if self._tick is None else self._signal(self._tick)
        return self._signal_value

    def learn(self, problem: TickProblem, x: np.ndarray | None, relaxed: bool, attempted_first: bool) -> None:
        """After the tick: its answer ``x`` (None when these QPs gave none: the cascade decides, and
        nothing is learned), whether it ``relaxed``, and whether the one QP was tried first (and failed,
        when it relaxed)."""
        if self._tick is None:
            # learning without predicts() this tick: the signal is this problem's (else it is the
            # problem predicts() was given, as when it was read there)
            self._tick = problem
            self._signal_value = _UNREAD
        if x is None:
            self._previous = None
            self._tick = None
            return
        # a miss's signal is read before the answer becomes the previous one (the signal's reference)
        signal = self.signal if not self.predicted and relaxed and attempted_first else None
        self._previous = (problem.structure, x.copy())
        self._tick = None
        if self.predicted:
            if relaxed:
                self.hits += 1
            else:
                self.false_alarms += 1
                if self.threshold is not None:
                    self.threshold *= STEP
        elif relaxed and attempted_first and signal is not None and signal > 0.0:
            self.misses += 1
            self.threshold = signal if self.threshold is None else self.threshold / STEP

    def _signal(self, problem: TickProblem) -> float | None:
        """How far the previous answer misses this tick's rows of the watched level (module
        docstring); None with no previous answer of this structure or no such level."""
        previous = self._previous
        if previous is None or previous[0] != problem.structure:
            return None
        k = self._watched(problem)
        if k is None:
            return None
        level = problem.levels[k]
        if level.A.shape[0] == 0:
            return None
        y = level.A.dot(previous[1])
        return float(np.maximum(y - level.ub, level.lb - y).max())

    def _watched(self, problem: TickProblem) -> int | None:
        """The deepest soft inequality level above the last (per problem structure)."""
        memo = self._level
        if memo is not None and memo[0] == problem.structure:
            return memo[1]
        above = problem.levels[:-1]
        soft = [k for k, lv in enumerate(above) if not lv.hard and not lv.eq.any()]
        k = soft[-1] if soft else None
        self._level = (problem.structure, k)
        return k
