"""The QP backends by name (``control.solver``, ``--solver``)."""
from __future__ import annotations

from lexstack.runtime.hqp.backends import QPBackend
from lexstack.runtime.hqp.clarabel_backend import ClarabelBackend
from lexstack.runtime.hqp.daqp_backend import DaqpBackend

BACKENDS = {"daqp": DaqpBackend, "clarabel": ClarabelBackend}


def make_backend(name: str) -> QPBackend:
    """A new backend of this name."""
    try:
        return BACKENDS[name]()
    except KeyError:
        raise ValueError(f"unknown solver backend '{name}' (choices: {', '.join(BACKENDS)})") from None
