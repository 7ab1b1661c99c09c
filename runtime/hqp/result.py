"""What a hierarchy solve returns: its status, why it failed, and the result record."""
from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from lexstack.runtime.hqp.relaxed import MET
from lexstack.runtime.hqp.rows import LevelProblem


class HQPStatus(str, enum.Enum):
    """What a hierarchy solve reached (equal to its value's string: ``status == "ok"`` holds)."""

    OK = "ok"              #: every level above the last is met (the last is an objective)
    RELAXED = "relaxed"    #: a level above the last could not be met: the least-violation compromise
    FAILED = "failed"      #: a hard level cannot be met or the QP solver failed; no x


class FailureReason(str, enum.Enum):
    """Why a solve FAILED."""

    HARD_INFEASIBLE = "hard_infeasible"    #: the hard rows cannot be met
    QP_ERROR = "qp_error"                  #: the backend (and the backup) failed


@dataclass
class HQPResult:
    """Solution of one hierarchy solve: ``x`` (n, None when FAILED), its status, ‖w_k‖² per level
    (``violations``), the QPs it took, its time [s], a message, whether the cascade stalled
    numerically (it then kept the solution of the level above), why it FAILED, and per level the
    signed violation w of its rows at x (``row_violations``: rows.violation of each level). Every
    result status_of judged carries them (the cascade's and the relaxed tick's, so every RELAXED
    one); the one QP's OK answer and a FAILED one have None."""

    x: np.ndarray | None
    status: HQPStatus
    violations: list[float]
    qp_solves: int
    solve_time: float
    message: str = ""
    stalled: bool = False
    reason: FailureReason | None = None
    row_violations: list[np.ndarray] | None = None


def status_of(levels: list[LevelProblem], viols: list[float], stalled: bool) -> HQPStatus:
    """OK when every level above the last soft one is met (‖w‖² ≤ MET) and the cascade did not stall."""
    last = max((i for i, lv in enumerate(levels) if not lv.hard), default=-1)
    met = all(v <= MET for i, v in enumerate(viols) if i != last)
    return HQPStatus.OK if met and not stalled else HQPStatus.RELAXED

