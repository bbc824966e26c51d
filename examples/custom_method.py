"""Writing a method: a damped pseudoinverse with its own damping, registered under a name and
run beside the shipped ones by the same driver, outputs and measure.

    python examples/custom_method.py [--points N]
"""

import argparse

import numpy as np

import aej
from aej.methods.base import Method, PointResult
from aej.methods.registry import register

DAMPING = 0.05


@register("damped-example")
class DampedExample(Method):
    """Damped least squares in numpy, one target at a time: no constraint rows."""

    uses_coefficients = False
    default_hold = None

    @property
    def ci_matrix(self):
        return "J_q"

    def solve_points(self, q, x, k, f_previous):
        # The one required hook: solve point k from the posture q; a list of results.
        target, q = self.targets[k], np.array(q, dtype=float)
        for iteration in range(1, self.settings.max_iterations + 1):
            x = self.model.task_position(q, x)
            J_x, J_q, _ = self.model.linearize(x, q)
            error = J_x @ (target - x)
            dq = J_q.T @ np.linalg.solve(J_q @ J_q.T + DAMPING ** 2 * np.eye(len(error)), error)
            q = q + dq
            if np.max(np.abs(dq)) <= self.settings.tolerance:
                break
        else:
            raise aej.PointFailure("no convergence", q, iteration)
        x = self.model.task_position(q, x)
        _, J_q, _ = self.model.linearize(x, q)
        sigma = np.linalg.svd(J_q, compute_uv=False)
        return [PointResult(q, x, f_previous, float(sigma[-1] / sigma[0]), iteration)]


def main(points=100):
    task = aej.Task("planar_3r", path={"kind": "circle", "center": [0.9, 1.2], "radius": 0.3,
                                       "laps": 1, "points": points}, initial={"q1": 0.3})
    for method in ("pinv", "damped-example"):
        result = aej.solve(task, method)
        print(f"{method:15} {result.solved}/{len(result.targets)} points, task GCI "
              f"{result.summary['task_gci']:.4f}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=100)
    main(parser.parse_args().points)
