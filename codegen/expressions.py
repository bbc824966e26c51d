"""Parsing formulas from untrusted files into sympy, by a whitelist.

The text is parsed by Python's own parser into a syntax tree (nothing is run),
and the tree is walked node by node: numbers, declared names, ``+ - * / **``,
unary signs, calls of a fixed set of functions, and ``pi``. Every other kind of
node (attributes, subscripts, lambdas, comprehensions, strings, comparisons,
keyword arguments, ...) is refused. Limits on length, depth, node count and
exponent size refuse ``9**9**9`` or a megabyte of text before any work is done.
Nothing here calls ``eval``, ``exec``, ``sympify`` or ``parse_expr``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import ast
import math
import warnings

import sympy

from aej.robot import FORMULA_CONSTANTS, FORMULA_FUNCTIONS

if TYPE_CHECKING:
    from collections.abc import Mapping

MAX_LENGTH = 5000
MAX_NODES = 2000
MAX_DEPTH = 60
MAX_EXPONENT = 64
MAX_INTEGER = 10**15

FUNCTIONS = {name: (getattr(sympy, name), arity) for name, arity in FORMULA_FUNCTIONS.items()}
CONSTANTS = {name: getattr(sympy, name) for name in FORMULA_CONSTANTS}


class ExpressionError(ValueError):
    """A formula that is not in the allowed language; the message says why."""


_BINARY = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
}


def parse_expression(text: str | int | float, symbols: Mapping[str, sympy.Basic]) -> sympy.Expr:
    """Parse ``text`` into a sympy expression over ``symbols`` (name -> sympy object).

    Raises ``ExpressionError`` with a short reason for anything outside the
    whitelist or over the limits.
    """
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise ExpressionError(f"expected a formula (text or number), got {type(text).__name__}")
    if not isinstance(text, str):
        text = repr(text)
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"formula of {len(text)} characters; at most {MAX_LENGTH} allowed")
    if not text.strip():
        raise ExpressionError("empty formula")
    if _paren_depth(text) > MAX_DEPTH:
        raise ExpressionError(f"formula nested too deeply (more than {MAX_DEPTH} parentheses)")
    try:
        with warnings.catch_warnings():     # Python's own remarks on odd literals: not ours to print
            warnings.simplefilter("ignore", SyntaxWarning)
            tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"not a valid formula: {exc.msg}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExpressionError("formula too complex to parse") from None
    count = sum(1 for _ in ast.walk(tree))
    if count > MAX_NODES:
        raise ExpressionError(f"formula has {count} terms; at most {MAX_NODES} allowed")
    expr = _defined(_Walker(symbols).visit(tree.body, 0))
    check_constants(expr)
    return expr


def _defined(expr):
    """``expr``, refused where it holds an infinite or undefined value."""
    if expr.has(sympy.zoo, sympy.oo, -sympy.oo, sympy.nan):
        raise ExpressionError("formula evaluates to an infinite or undefined value")
    return expr


MAX_CONSTANT = 1e300


def check_constants(expr: sympy.Expr) -> None:
    """Every constant part of ``expr`` must be a finite real number of at most 1e300 in
    magnitude: the generated code prints each as a float literal."""
    if expr.has(sympy.I):
        raise ExpressionError("formula has a complex constant (such as sqrt(-1) or log(-1))")
    for sub in sympy.preorder_traversal(expr):
        if sub.free_symbols or not sub.is_number:
            continue
        value = complex(sub.evalf(20))
        if value.imag != 0:
            raise ExpressionError(f"constant {_short(sub)} is not real ({value:.6g})")
        if not math.isfinite(value.real) or abs(value.real) > MAX_CONSTANT:
            raise ExpressionError(f"constant {_short(sub)} is {value.real:.6g}; constants must be "
                                  f"finite and at most {MAX_CONSTANT:g} in magnitude")


def _short(expr):
    text = str(expr)
    return text if len(text) <= 40 else text[:37] + "..."


class _Walker:
    def __init__(self, symbols):
        self.symbols = symbols

    def visit(self, node, depth):
        if depth > MAX_DEPTH:
            raise ExpressionError(f"formula nested more than {MAX_DEPTH} levels deep")
        depth += 1
        if isinstance(node, ast.Constant):
            return self._constant(node.value)
        if isinstance(node, ast.Name):
            return self._name(node.id)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            operand = self.visit(node.operand, depth)
            return -operand if isinstance(node.op, ast.USub) else operand
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            # A chain a + b - c + ... is a left spine of the parse tree as deep as it is
            # long: walk it in a loop, so that only real nesting counts toward the depth.
            chain = []
            while isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
                chain.append((node.op, node.right))
                node = node.left
            value = self.visit(node, depth)
            for op, right_node in reversed(chain):
                right = self.visit(right_node, depth)
                if isinstance(op, ast.Div) and right == 0:
                    raise ExpressionError("division by zero")
                value = _BINARY[type(op)](value, right)
            return value
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            base = self.visit(node.left, depth)
            exponent = self.visit(node.right, depth)
            if exponent.is_number:
                if abs(float(exponent)) > MAX_EXPONENT:
                    raise ExpressionError(f"exponent {exponent} too large; at most "
                                          f"{MAX_EXPONENT} in absolute value")
                if base == 0 and float(exponent) < 0:
                    raise ExpressionError("zero raised to a negative power")
                if base.is_number and base != 0 and (
                        abs(float(exponent)) * math.log10(abs(complex(base))) > 300):
                    raise ExpressionError("constant power too large (beyond 1e300)")
            return base ** exponent
        if isinstance(node, ast.Call):
            return self._call(node, depth)
        raise ExpressionError(f"{_describe(node)} is not allowed; use numbers, declared names, "
                              f"+ - * / **, and {', '.join(FUNCTIONS)}, pi")

    def _constant(self, value):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ExpressionError(f"constant {value!r} is not allowed; only numbers")
        if isinstance(value, int):
            if abs(value) > MAX_INTEGER:
                raise ExpressionError(f"integer {value} too large; at most {MAX_INTEGER:.0e}")
            return sympy.Integer(value)
        if not math.isfinite(value):
            raise ExpressionError(f"number {value!r} is not finite")
        return sympy.Float(value)

    def _name(self, name):
        if name in self.symbols:
            return self.symbols[name]
        if name in CONSTANTS:
            return CONSTANTS[name]
        if name in FUNCTIONS:
            raise ExpressionError(f"function '{name}' used without a call")
        raise ExpressionError(f"unknown name '{name}'; declared names: "
                              f"{', '.join(sorted(self.symbols)) or '(none)'}")

    def _call(self, node, depth):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            what = node.func.id if isinstance(node.func, ast.Name) else _describe(node.func)
            raise ExpressionError(f"call of '{what}' is not allowed; functions: "
                                  f"{', '.join(FUNCTIONS)}")
        function, arity = FUNCTIONS[node.func.id]
        if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
            raise ExpressionError(f"'{node.func.id}' takes plain arguments only")
        if len(node.args) != arity:
            raise ExpressionError(f"'{node.func.id}' takes {arity} argument(s), "
                                  f"got {len(node.args)}")
        # An undefined argument is refused before the call: sympy raises TypeError on some
        # (atan2 compares its arguments with 0, and nan cannot be compared).
        return function(*(_defined(self.visit(a, depth)) for a in node.args))


def _paren_depth(text):
    depth = deepest = 0
    for char in text:
        if char in "([{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in ")]}":
            depth -= 1
    return deepest


def _describe(node):
    names = {
        ast.Attribute: "attribute access", ast.Subscript: "indexing", ast.Lambda: "lambda",
        ast.ListComp: "a comprehension", ast.GeneratorExp: "a comprehension",
        ast.SetComp: "a comprehension", ast.DictComp: "a comprehension",
        ast.JoinedStr: "an f-string", ast.Compare: "a comparison", ast.BoolOp: "and/or",
        ast.IfExp: "if/else", ast.NamedExpr: "assignment", ast.Starred: "unpacking",
        ast.List: "a list", ast.Tuple: "a tuple", ast.Dict: "a dict", ast.Set: "a set",
        ast.Await: "await", ast.Yield: "yield", ast.YieldFrom: "yield",
    }
    if isinstance(node, ast.BinOp):
        return f"operator {type(node.op).__name__}"
    if isinstance(node, ast.UnaryOp):
        return f"operator {type(node.op).__name__}"
    return names.get(type(node), type(node).__name__)
