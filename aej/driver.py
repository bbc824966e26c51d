"""Following a path: one method, point by point, keeping whatever was solved.

``follow`` returns a ``PathResult`` whether the run ends well or not: a point
that cannot be reached, a non-finite value or an interrupt stops the run, and
the result holds the points solved before it and a ``failure`` record (point
index, target, reason, residual, coefficients, iterations).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .integrate import PointFailure


@dataclass
class PathResult:
    method: str
    targets: np.ndarray
    q: list = field(default_factory=list)
    f: list = field(default_factory=list)
    ci: list = field(default_factory=list)
    iterations: list = field(default_factory=list)
    residual: list = field(default_factory=list)
    failure: dict | None = None
    elapsed_s: float = 0.0
    q0: np.ndarray | None = None

    @property
    def solved(self):
        return len(self.q)

    @property
    def complete(self):
        return self.failure is None and self.solved == len(self.targets)


def follow(model, method, targets, q0, progress=None):
    """Solve ``targets`` (N, m) in order from posture ``q0`` with ``method``."""
    targets = np.asarray(targets, dtype=float)
    result = PathResult(method=method.name, targets=targets, q0=np.array(q0, dtype=float))
    q = np.array(q0, dtype=float)
    x = model.task_position(q, targets[0])
    f = model.fixed_coefficients()
    start = time.perf_counter()
    method.begin(targets)
    k = 0
    try:
        while k < len(targets):
            try:
                points = method.solve_points(q, x, k, f)
            except PointFailure as failure:
                result.failure = _failure(model, k, targets[k], failure.reason, failure.q,
                                          x, f, failure.iterations)
                break
            for point in points:
                residual = point.residual
                if residual is None:
                    residual = float(np.linalg.norm(model.closure(targets[k], point.q)))
                if not (math.isfinite(residual) and math.isfinite(point.ci)
                        and np.isfinite(point.q).all()):
                    result.failure = _failure(model, k, targets[k], "a non-finite value was "
                                              "produced", point.q, x, point.f, point.iterations)
                    break
                q, x, f = point.q, point.x, point.f
                result.q.append(q)
                result.f.append(f)
                result.ci.append(point.ci)
                result.iterations.append(point.iterations)
                result.residual.append(residual)
                k += 1
            if result.failure:
                break
            if progress is not None:
                progress(len(points))
    except KeyboardInterrupt:
        k = result.solved
        result.failure = {"point": k, "target": targets[k].tolist() if k < len(targets) else None,
                          "reason": "interrupted"}
    except Exception as exc:  # numerical trouble inside a kernel: keep what was solved
        from .errors import SpecError
        if isinstance(exc, SpecError):
            raise
        k = result.solved
        result.failure = _failure(model, k, targets[min(k, len(targets) - 1)], str(exc),
                                  q, x, f, 0)
    result.elapsed_s = time.perf_counter() - start
    return result


def _failure(model, k, target, reason, q, x, f, iterations):
    record = {"point": int(k), "target": [float(v) for v in target], "reason": reason,
              "coefficients": {c.name: float(v) for c, v in zip(model.coefficients, f)},
              "iterations": int(iterations)}
    if q is not None and np.all(np.isfinite(q)):
        record["residual"] = float(np.linalg.norm(model.closure(target, q)))
        record["joints"] = {j: float(v) for j, v in zip(model.joints, q)}
    return record
