"""Loading and evaluating a rendered model before it replaces the one on disk.

A model that CasADi cannot build, or whose functions give non-finite values at
the robot's ``home`` configuration, is refused at generation (exit 2), so that
``aej-run`` never meets it. This is the one place codegen runs CasADi.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import math

from aej.errors import SpecError

if TYPE_CHECKING:
    from .spec import RobotSpec


def evaluate_at_home(text: str, spec: RobotSpec, where: str) -> None:
    """Build the rendered module ``text`` and evaluate every function at ``home``."""
    import casadi as ca
    import numpy as np

    namespace = {}
    try:
        exec(compile(text, where, "exec"), namespace)  # the text codegen itself rendered
        functions = namespace["build"]()
    except Exception as exc:  # noqa: BLE001 - any failure to build is the model's
        raise SpecError(f"{where}: the generated model does not build in CasADi "
                        f"({type(exc).__name__}: {str(exc).splitlines()[0][:160]})") from None
    home = spec.configurations.get("home")
    if home is None:
        return
    q = np.array([home[j] for j in spec.joints], dtype=float)
    f = np.array([c.fixed for c in spec.coefficients], dtype=float)
    x = np.zeros(len(spec.task))
    if "forward" in functions:
        x = np.ravel(np.array(functions["forward"](q)))
    arguments = {"q": q, "x": x, "f": f}
    for key, function in functions.items():
        values = function(*[arguments[function.name_in(i)] for i in range(function.n_in())])
        values = values if isinstance(values, (list, tuple)) else [values]
        for i, value in enumerate(values):
            array = np.array(ca.DM(value))
            if not np.all(np.isfinite(array)):
                raise SpecError(f"{where}: {function.name_out(i)} of {key} is not finite at the "
                                f"'home' configuration; check the formulas and 'home'")
    if not all(math.isfinite(v) for v in x):
        raise SpecError(f"{where}: the forward map is not finite at 'home'")
