"""Strict hierarchical QP (lexicographic least violation) for the control tick.

Semantics (docs/runtime.md, "Hierarchy semantics and solvers"): level k minimises the squared
violation ‖w_k‖² of its rows lb ≤ A x ≤ ub (w = A x − proj_[lb,ub](A x)) while every higher
level keeps its optimal violation; hard levels are never relaxed.

* :mod:`.rows` — a level's rows, violations, the tolerances answers are checked with;
* :mod:`.backends` — the backends' interface and warm starts; :mod:`.daqp_backend` (default) and
  :mod:`.clarabel_backend` (reference) behind it, chosen by name in :mod:`.available`;
* :mod:`.screened` — one QP, and the same QP screened to the recently active rows, with its memory;
* :mod:`.cascade` — one QP per level over the minimisers of the levels above (the exact path);
* :mod:`.solver` — :class:`HQPSolver`, which picks between them each tick, with :mod:`.predictor`
  (which QP a tick tries first); :mod:`.result` — its status, failure reason and result record.
"""
from lexstack.runtime.hqp.available import BACKENDS, make_backend
from lexstack.runtime.hqp.backends import QPBackend, QPError, WarmStart
from lexstack.runtime.hqp.clarabel_backend import ClarabelBackend
from lexstack.runtime.hqp.daqp_backend import DaqpBackend
from lexstack.runtime.hqp.rows import INF, LevelProblem, finite, meets_rows, outside, violation
from lexstack.runtime.hqp.screened import SCREEN_MIN_ROWS, SCREEN_MIN_VARIABLES
from lexstack.runtime.hqp.result import FailureReason, HQPResult, HQPStatus
from lexstack.runtime.hqp.solver import HQPSolver

__all__ = ["BACKENDS", "ClarabelBackend", "DaqpBackend", "FailureReason", "HQPResult", "HQPSolver", "HQPStatus",
           "INF", "LevelProblem", "QPBackend", "QPError", "SCREEN_MIN_ROWS", "SCREEN_MIN_VARIABLES", "WarmStart",
           "finite", "make_backend", "meets_rows", "outside", "violation"]
