"""The range of a number, checked and described in one way wherever a value comes in.

A model parameter (:mod:`hmmr_bullet.core.params`), a scenario key
(:mod:`hmmr_bullet.scenario.schema`) and a command-line flag (:mod:`hmmr_bullet.cli.flags`)
each hold their range as an :class:`Interval`, so a bound reads the same in every message:
``an integer in [1, 500]``, ``a number in (0, 1]``, ``a finite number > 0``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

#: how a number is written, in a CSV cell or on the command line: plain decimals (nan and inf
#: too, which a range then refuses in its own words), not Python's underscores ('1_000' is 1000
#: to float()) or its other spellings
NUMBER = re.compile(r"[+-]?((\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|nan|inf|infinity)", re.IGNORECASE)
INTEGER = re.compile(r"[+-]?\d+")


def as_number(v, kind: str) -> int | float | None:
    """``v`` as an int (kind ``"int"``: Python or numpy integers, no bools) or a finite float
    (kind ``"float"``: Python or numpy integers and floats, an int past float64 not); None if
    it is not one."""
    if isinstance(v, (bool, np.bool_)):
        return None
    if kind == "int":
        return int(v) if isinstance(v, (int, np.integer)) else None
    if not isinstance(v, (int, float, np.integer, np.floating)):
        return None
    try:
        f = float(v)
    except OverflowError:  # an int past float64
        return None
    return f if math.isfinite(f) else None


def bound_text(x: float, kind: str) -> str:
    """A bound as a message shows it: an integer in full (``4294967295``), a float ``%g``."""
    return f"{int(x)}" if kind == "int" else f"{x:g}"


def pretty(x: float, kind: str = "float") -> str:
    """A number for people (the README): ``4,294,967,295``, ``1,000``, ``10^6``, ``10^-12``, ``0.01``."""
    if kind == "int":
        return f"{int(x):,}"
    g = f"{x:g}"
    if "e" in g:
        mantissa, exp = g.split("e")
        return f"10^{int(exp)}" if mantissa == "1" else f"{mantissa} x 10^{int(exp)}"
    return f"{int(x):,}" if float(x).is_integer() else g


@dataclass(frozen=True)
class Interval:
    """``low <= v <= high`` (``low < v`` with ``strict_low``; a None bound is open) for an
    ``"int"`` or ``"float"`` (``kind``: how the bounds print, and which values are integers)."""

    kind: str = "float"
    low: float | None = None
    high: float | None = None
    strict_low: bool = False

    def holds(self, v: float) -> bool:
        """Whether the number ``v`` (already an int or a float) is in the interval; a float must
        be finite (an int past float64, ``10**400``, is not)."""
        try:
            if self.kind != "int" and not math.isfinite(v):
                return False
        except OverflowError:
            return False
        return (self.low is None or (v > self.low if self.strict_low else v >= self.low)) and (
            self.high is None or v <= self.high)

    def accepts(self, v) -> bool:
        """Whether ``v``, any Python or numpy value, is a number of this kind
        (:func:`as_number`) in the interval."""
        x = as_number(v, self.kind)
        return x is not None and self.holds(x)

    def words(self, fmt=bound_text) -> str:
        """The range in words: ``"in [1, 500]"``, ``"in (0, 1]"``, ``"> 0"``, ``"<= 5"``; ``""``
        without a bound. ``fmt(x, kind)`` writes a bound (:func:`pretty` for the README)."""
        if self.low is not None and self.high is not None:
            return f"in {'(' if self.strict_low else '['}{fmt(self.low, self.kind)}, {fmt(self.high, self.kind)}]"
        if self.low is not None:
            return f"{'>' if self.strict_low else '>='} {fmt(self.low, self.kind)}"
        return f"<= {fmt(self.high, self.kind)}" if self.high is not None else ""

    def describe(self) -> str:
        """What a valid value is, for messages: ``"an integer in [1, 500]"``, ``"a number in
        (0, 1]"``, ``"a finite number > 0"`` (a one-sided range says that inf is not in it)."""
        noun = "an integer" if self.kind == "int" else (
            "a number" if self.low is not None and self.high is not None else "a finite number")
        return f"{noun} {self.words()}".strip()
