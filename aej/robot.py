"""Plain robot types shared by code generation and the runtime (no CasADi, no sympy).

``Coefficient`` describes one adaptive coefficient f_j of the constraint
functions. ``FORMULA_FUNCTIONS`` and ``FORMULA_CONSTANTS`` are the one list of
what a formula in a robot file may call or name; the parser (sympy side), the
printer (CasADi side) and the name checks all read it from here.
"""

from __future__ import annotations

from dataclasses import dataclass

# name -> number of arguments
FORMULA_FUNCTIONS = {
    "sin": 1, "cos": 1, "tan": 1, "asin": 1, "acos": 1, "atan": 1, "atan2": 2,
    "sqrt": 1, "exp": 1, "log": 1,
}
FORMULA_CONSTANTS = ("pi",)
# Names user symbols may not take: the formula language's own, and those of generated code.
RESERVED_NAMES = frozenset(tuple(FORMULA_FUNCTIONS) + FORMULA_CONSTANTS + ("e", "ca", "np", "math"))


@dataclass(frozen=True)
class Coefficient:
    """An adaptive coefficient f_j: its search box, grid step and fixed baseline value."""

    name: str
    low: float
    high: float
    step: float
    fixed: float

    @property
    def span(self) -> float:
        return self.high - self.low
