"""aej: inverse kinematics of redundant robots with the adaptive extended Jacobian.

    import aej
    robot = aej.load_robot("planar_4p")
    task = aej.load_task("tasks/paper_test2.yaml")      # or aej.Task(robot, path=..., ...)
    result = aej.solve(task, method="adaptive")
    result.joints, result.ci, result.gci, result.summary, result.failure
    result.save("results/circle")                       # what aej-run writes

The runtime loads the models that ``aej-gen`` writes to ``generated/``, follows
task paths with the extended-Jacobian methods, and reports and plots the
results. It depends on numpy and CasADi only; symbolic work lives in
``codegen``. The names below load on first use, so that ``codegen`` can share
aej's file readers without loading CasADi.
"""

from importlib import import_module

__version__ = "0.1.0"

_PUBLIC = {
    "load_robot": "api", "solve": "api", "start_posture": "api", "Result": "result",
    "Start": "api", "Task": "tasks", "load_task": "tasks", "SolverSettings": "methods",
    "method_names": "methods", "AejError": "errors", "SpecError": "errors",
    "SolveError": "errors", "PointFailure": "errors", "plot_joints": "plots",
    "plot_ci": "plots", "plot_ci_over_targets": "plots", "plot_coefficients": "plots",
    "plot_path": "plots", "plot_compare_ci": "plots", "plot_ci_map": "plots",
    "load_result": "saved", "SavedResult": "saved", "Model": "model",
    "Method": "methods", "ChoosingMethod": "methods", "PointResult": "methods",
    "register": "methods", "AdaptiveOptions": "methods", "FixedOptions": "methods",
    "OptimalOptions": "methods", "Tracker": "tracker",
}
__all__ = sorted(_PUBLIC) + ["__version__"]


def __getattr__(name):
    if name in _PUBLIC:
        value = getattr(import_module(f".{_PUBLIC[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'aej' has no attribute {name!r}")


def __dir__():
    return __all__
