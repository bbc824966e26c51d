"""Symbolic derivation of everything the runtime evaluates.

From F(x, q) = 0 and h(q; f):
  J_x = dF/dx (m x m), J_q = -dF/dq (m x n)               -- Eq. (3), N and M of Eq. (23)
  dh/dq = A_0(q) + sum_j f_j A_j(q)  (r x n)               -- Eqs. (5)-(6), rows of Eq. (30)
so that the runtime can combine many coefficient candidates numerically from
one evaluation of A_0..A_p. The forward map x(q), where the file gives one, is
expanded so that every entry depends on q only.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy

from .spec import RobotSpec


@dataclass
class Derived:
    """The symbolic model: matrices over the joint, task and coefficient symbols."""

    spec: RobotSpec
    q: list
    x: list
    f: list
    closure: sympy.Matrix
    J_x: sympy.Matrix
    J_q: sympy.Matrix
    constraints: sympy.Matrix
    constraint_jacobian: sympy.Matrix
    constraint_rows: list  # [A_0, A_1, ..., A_p]
    forward: sympy.Matrix | None
    drawing: sympy.Matrix | None = None   # points (columns) of the mechanism to draw
    definitions: list = None              # (symbol, expression), in order (see RobotSpec)

    def expanded(self, matrix: sympy.Matrix) -> sympy.Matrix:
        """``matrix`` with every defined symbol replaced by what it stands for."""
        for symbol, value in reversed(self.definitions or []):
            matrix = matrix.xreplace({symbol: value})
        return matrix


def total_jacobian(matrix: sympy.Matrix, variables: list[sympy.Symbol],
                   definitions: list) -> sympy.Matrix:
    """d matrix / d variables through the definitions (forward mode), and the definitions
    of the derivatives it needs, appended to ``definitions``: linear in the chain's length."""
    gradient = {}                              # symbol -> [d symbol / d variable]
    for symbol, value in list(definitions):
        if not value.free_symbols & (set(variables) | set(gradient)):
            continue
        row = []
        for j, variable in enumerate(variables):
            term = value.diff(variable)
            for other in value.free_symbols & set(gradient):
                d_other = gradient[other][j]
                if d_other != 0:
                    term += value.diff(other) * d_other
            if term != 0 and not term.is_number and not term.is_Symbol:
                name = sympy.Symbol(f"_d{str(symbol).lstrip('_')}_{j}", real=True)
                definitions.append((name, term))
                term = name
            row.append(term)
        gradient[symbol] = row
    out = sympy.zeros(matrix.rows, len(variables))
    for i in range(matrix.rows):
        entry = matrix[i]
        inner = entry.free_symbols & set(gradient)
        for j, variable in enumerate(variables):
            term = entry.diff(variable)
            for other in inner:
                if gradient[other][j] != 0:
                    term += entry.diff(other) * gradient[other][j]
            out[i, j] = term
    return out


def derive(spec: RobotSpec) -> Derived:
    q, x, f = spec.symbols["q"], spec.symbols["x"], spec.symbols["f"]
    F = sympy.Matrix(spec.closure)
    h = sympy.Matrix(spec.constraints)
    at_zero = {fj: 0 for fj in f}
    rows = [h.subs(at_zero).jacobian(q)]
    rows += [h.diff(fj).jacobian(q) for fj in f]
    forward = sympy.Matrix([spec.forward[t] for t in spec.task]) if spec.forward else None
    definitions = list(spec.definitions)
    J_q = -(total_jacobian(F, q, definitions) if definitions else F.jacobian(q))
    return Derived(
        spec=spec, q=q, x=x, f=f,
        closure=F,
        J_x=F.jacobian(x),
        J_q=J_q,
        constraints=h,
        constraint_jacobian=h.jacobian(q),
        constraint_rows=rows,
        forward=forward,
        drawing=(sympy.Matrix(spec.drawing[1]).T if spec.drawing else None),
        definitions=definitions,
    )
