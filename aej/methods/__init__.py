"""The solution methods, registered by name (``aej.methods.registry``).

Importing this package registers every method; the registration order is the
order in which they are listed in messages and on the command line.
"""

from . import fixed, adaptive_grid, adaptive, baselines, optimal  # noqa: F401  (registration)
from .adaptive import AdaptiveOptions
from .base import ChoosingMethod, Method, PointResult, SolverSettings
from .fixed import FixedOptions
from .optimal import OptimalOptions
from .registry import make_method, method_class, method_names, option_sections, register

__all__ = ["AdaptiveOptions", "ChoosingMethod", "FixedOptions", "Method", "OptimalOptions",
           "PointResult", "SolverSettings", "make_method", "method_class", "method_names",
           "option_sections", "register"]
