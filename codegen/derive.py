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


def derive(spec: RobotSpec) -> Derived:
    q, x, f = spec.symbols["q"], spec.symbols["x"], spec.symbols["f"]
    F = sympy.Matrix(spec.closure)
    h = sympy.Matrix(spec.constraints)
    at_zero = {fj: 0 for fj in f}
    rows = [h.subs(at_zero).jacobian(q)]
    rows += [h.diff(fj).jacobian(q) for fj in f]
    forward = sympy.Matrix([spec.forward[t] for t in spec.task]) if spec.forward else None
    return Derived(
        spec=spec, q=q, x=x, f=f,
        closure=F,
        J_x=F.jacobian(x),
        J_q=-F.jacobian(q),
        constraints=h,
        constraint_jacobian=h.jacobian(q),
        constraint_rows=rows,
        forward=forward,
        drawing=(sympy.Matrix(spec.drawing[1]).T if spec.drawing else None),
    )
