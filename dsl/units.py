"""Physical units of the spec language. Every quantity is stored in SI.

A *dimension* names what a parameter measures; each unit belongs to one dimension
and has a factor to SI. A bare number (no unit) is taken as SI for its parameter.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import LexstackError


@dataclass(frozen=True)
class Dimension:
    """A physical dimension with its canonical SI unit (used when writing specs back)."""

    name: str
    si_unit: str
    description: str


LENGTH = Dimension("length", "m", "a length")
ANGLE = Dimension("angle", "rad", "an angle")
TIME = Dimension("time", "s", "a duration")
RATE = Dimension("rate", "/s", "a rate (gain)")
STIFFNESS = Dimension("stiffness", "/s^2", "a stiffness gain")
FRACTION = Dimension("fraction", "", "a fraction (bare number or %)")
FORCE = Dimension("force", "N", "a force")
TORQUE = Dimension("torque", "N m", "a torque")
MASS = Dimension("mass", "kg", "a mass")
SPEED = Dimension("speed", "m/s", "a speed")
ANGULAR_SPEED = Dimension("angular_speed", "rad/s", "an angular speed")
ANGULAR_ACCEL = Dimension("angular_accel", "rad/s^2", "an angular acceleration")
ANGULAR_JERK = Dimension("angular_jerk", "rad/s^3", "an angular jerk")
TORQUE_RATE = Dimension("torque_rate", "Nm/s", "a torque rate")
DIMENSIONLESS = Dimension("dimensionless", "", "a plain number")

DIMENSIONS = {d.name: d for d in (LENGTH, ANGLE, TIME, RATE, STIFFNESS, FRACTION, FORCE, TORQUE,
                                  MASS, SPEED, ANGULAR_SPEED, ANGULAR_ACCEL, ANGULAR_JERK, TORQUE_RATE,
                                  DIMENSIONLESS)}

# unit symbol -> (dimension, factor to SI)
UNITS: dict[str, tuple[Dimension, float]] = {
    "m": (LENGTH, 1.0),
    "cm": (LENGTH, 1e-2),
    "mm": (LENGTH, 1e-3),
    "rad": (ANGLE, 1.0),
    "deg": (ANGLE, math.pi / 180.0),
    "s": (TIME, 1.0),
    "ms": (TIME, 1e-3),
    "/s": (RATE, 1.0),
    "1/s": (RATE, 1.0),
    "Hz": (RATE, 1.0),
    "/s^2": (STIFFNESS, 1.0),
    "1/s^2": (STIFFNESS, 1.0),
    "%": (FRACTION, 1e-2),
    "N": (FORCE, 1.0),
    "N m": (TORQUE, 1.0),
    "Nm": (TORQUE, 1.0),
    "kg": (MASS, 1.0),
    "g": (MASS, 1e-3),
    "m/s": (SPEED, 1.0),
    "mm/s": (SPEED, 1e-3),
    "cm/s": (SPEED, 1e-2),
    "rad/s": (ANGULAR_SPEED, 1.0),
    "deg/s": (ANGULAR_SPEED, math.pi / 180.0),
    "rad/s^2": (ANGULAR_ACCEL, 1.0),
    "deg/s^2": (ANGULAR_ACCEL, math.pi / 180.0),
    "rad/s^3": (ANGULAR_JERK, 1.0),
    "deg/s^3": (ANGULAR_JERK, math.pi / 180.0),
    "Nm/s": (TORQUE_RATE, 1.0),
}


def units_of(dim: Dimension) -> list[str]:
    """All unit symbols of a dimension, canonical first."""
    syms = [u for u, (d, _) in UNITS.items() if d == dim]
    syms.sort(key=lambda u: (u != dim.si_unit, u))
    return syms


class UnitError(LexstackError, ValueError):
    """A unit is unknown or of the wrong dimension. ``choices`` lists the valid symbols."""

    def __init__(self, message: str, choices: list[str], expected: str, hint: str | None = None):
        super().__init__(message)
        self.choices = choices
        self.expected = expected
        #: a better guess than spelling similarity, e.g. 'mm' for '58 ms' given as a length
        self.hint = hint


def to_si(value: float, unit: str | None, dim: Dimension) -> float:
    """Convert ``value`` written in ``unit`` (None: bare SI number) to SI for dimension ``dim``."""
    if unit is None or unit == "":
        return float(value)
    entry = UNITS.get(unit)
    if entry is None:
        raise UnitError(f"unknown unit '{unit}'", units_of(dim) if dim is not DIMENSIONLESS else sorted(UNITS),
                        f"{dim.description} in one of: {', '.join(units_of(dim)) or 'no unit'}")
    udim, factor = entry
    if udim != dim:
        if dim is DIMENSIONLESS:
            raise UnitError(f"unit '{unit}' ({udim.description}) given for a plain number", [], "a number without unit")
        same_prefix = unit[:1] + dim.si_unit if len(unit) > 1 and dim.si_unit else None
        raise UnitError(
            f"unit '{unit}' is {udim.description}, but this parameter is {dim.description}",
            units_of(dim),
            f"{dim.description} in one of: {', '.join(units_of(dim))}",
            hint=f"did you mean '{same_prefix}'?" if same_prefix in units_of(dim) else None,
        )
    return float(value) * factor


def format_number(x: float) -> str:
    """Shortest text that reads back to exactly the same float."""
    if isinstance(x, bool):
        raise TypeError("bool is not a number")
    if float(x).is_integer() and abs(x) < 1e15:
        return str(int(x)) if not (x == 0 and math.copysign(1.0, x) < 0) else "0"
    return repr(float(x))


def format_quantity(x: float, dim: Dimension) -> str:
    """Write an SI value in the unit of its dimension that reads shortest, e.g. ``58 mm``.

    Only units whose text reads back to exactly the same float are considered.
    """
    if dim is DIMENSIONLESS:
        return format_number(x)
    best = f"{format_number(x)} {dim.si_unit}".rstrip()
    for unit in units_of(dim):
        factor = UNITS[unit][1]
        if factor == 1.0 and unit != dim.si_unit:
            continue
        text = format_number(x / factor)
        try:
            back = float(text) * factor
        except ValueError:
            continue
        if back != x:
            continue
        cand = f"{text} {unit}"
        if len(text) < len(best.split(" ", 1)[0]) or (unit == "%" and len(text) <= len(best.split(" ", 1)[0]) + 1):
            best = cand
    if dim is FRACTION and x > 1.0 and not best.endswith("%"):
        # a bare fraction above 1 reads as a probable mistake (a warning): write it in percent,
        # with the shortest percentage that reads back to exactly x, if there is one
        pct = x / UNITS["%"][1]
        for cand in (pct, math.nextafter(pct, math.inf), math.nextafter(pct, -math.inf)):
            text = format_number(cand)
            if float(text) * UNITS["%"][1] == x:
                return f"{text} %"
    return best


def format_vector(values, dim: Dimension) -> tuple[list[str], str | None]:
    """Element texts and one shared unit that reads back exactly (None: bare SI numbers)."""
    if dim is DIMENSIONLESS or dim is FRACTION:
        return [format_number(x) for x in values], None
    best = ([format_number(x) for x in values], None)
    best_len = sum(len(t) for t in best[0]) + len(dim.si_unit)
    for unit in units_of(dim):
        factor = UNITS[unit][1]
        texts = [format_number(x / factor) for x in values]
        if any(float(t) * factor != x for t, x in zip(texts, values)):
            continue
        length = sum(len(t) for t in texts) + len(unit)
        if length < best_len:
            best, best_len = (texts, unit), length
    if best[1] is None and values:
        return best[0], dim.si_unit
    return best
