"""Printing sympy expressions as Python source that builds CasADi SX expressions.

Symbols print as mangled local names (``q_d1``, ``x_y``, ``f_f4``), so that no
user name can clash with the generated code's own names; common subexpressions
are pulled out by ``sympy.cse`` into ``_t0, _t1, ...`` in a canonical order, so
the output is the same on every run. Floats print with ``repr`` (round-trip).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import math

import sympy
from sympy.printing.precedence import PRECEDENCE
from sympy.printing.str import StrPrinter

from aej.robot import FORMULA_FUNCTIONS

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

# The formula functions under CasADi's names (sqrt prints as a power), and what sympy's
# simplification may bring in besides.
_CASADI_FUNCTIONS = {**{name: f"ca.{name}" for name in FORMULA_FUNCTIONS if name != "sqrt"},
                     "Abs": "ca.fabs", "sign": "ca.sign"}


class CasadiPrinter(StrPrinter):
    """sympy -> Python/CasADi source for one expression."""

    def __init__(self, names: Mapping[sympy.Symbol, str]):
        super().__init__({"full_prec": True})
        self.names = names

    def _print_Symbol(self, expr):
        try:
            return self.names[expr]
        except KeyError:
            raise ValueError(f"symbol {expr} has no generated name") from None

    def _print_Float(self, expr):
        return _literal(float(expr))

    def _print_Integer(self, expr):
        value = int(expr)
        return str(value) if abs(value) <= 2**53 else _literal(float(value))

    def _print_Rational(self, expr):
        if abs(expr.p) > 2**53 or abs(expr.q) > 2**53:
            return _literal(float(expr))
        return f"{expr.p}/{expr.q}"

    def _print_Pi(self, expr):
        return "ca.pi"

    def _print_NumberSymbol(self, expr):       # E, and any other named constant
        return _literal(float(expr))

    def _print_Exp1(self, expr):
        return _literal(float(expr))

    def _print_ImaginaryUnit(self, expr):
        raise ValueError("a complex constant cannot be printed")

    def _print_Pow(self, expr, rational=False):
        base, exponent = expr.as_base_exp()
        if exponent == sympy.S.Half:
            return f"ca.sqrt({self._print(base)})"
        if exponent == -sympy.S.Half:
            return f"1/ca.sqrt({self._print(base)})"
        if exponent == -1:
            return f"1/{self.parenthesize(base, PRECEDENCE['Pow'], strict=True)}"
        return (f"{self.parenthesize(base, PRECEDENCE['Pow'], strict=True)}**"
                f"{self.parenthesize(exponent, PRECEDENCE['Pow'], strict=True)}")

    def _print_Function(self, expr):
        name = type(expr).__name__
        if name not in _CASADI_FUNCTIONS:
            raise ValueError(f"function {name} has no CasADi counterpart")
        return f"{_CASADI_FUNCTIONS[name]}({', '.join(self._print(a) for a in expr.args)})"


def _literal(value):
    """A finite float as a Python literal that reads back to the same float."""
    if not math.isfinite(value):
        raise ValueError(f"constant {value} is not finite")
    return repr(value)


def needed(matrices: list[sympy.Matrix], definitions: list) -> list:
    """The definitions the entries of ``matrices`` depend on, in their order."""
    wanted = set().union(*(e.free_symbols for M in matrices for e in M)) if matrices else set()
    out = []
    for symbol, value in reversed(definitions):
        if symbol in wanted:
            out.append((symbol, value))
            wanted |= value.free_symbols
    return out[::-1]


def print_block(matrices: list[sympy.Matrix], names: Mapping[sympy.Symbol, str],
                definitions: Sequence = ()) -> tuple[list, list]:
    """Print a list of sympy matrices with shared subexpressions.

    Returns ``(temporaries, entries)``: ``temporaries`` is a list of
    ``(name, source)`` assignments in order (first the ``definitions`` the
    matrices need, then the common subexpressions of the matrices), ``entries``
    one nested list of source strings (rows of columns) per matrix.
    """
    flat = [e for M in matrices for e in M]
    replacements, reduced = sympy.cse(flat, symbols=sympy.numbered_symbols("_t"),
                                      order="canonical")
    local = dict(names)
    used = needed(matrices, list(definitions))
    for symbol, _ in used:
        local[symbol] = str(symbol)
    for symbol, _ in replacements:
        local[symbol] = str(symbol)
    printer = CasadiPrinter(local)
    temporaries = [(str(s), printer.doprint(v)) for s, v in used]
    temporaries += [(str(s), printer.doprint(v)) for s, v in replacements]
    entries, k = [], 0
    for M in matrices:
        rows = []
        for i in range(M.rows):
            rows.append([printer.doprint(reduced[k + i * M.cols + j]) for j in range(M.cols)])
        entries.append(rows)
        k += M.rows * M.cols
    return temporaries, entries
