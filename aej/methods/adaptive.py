"""The ``adaptive`` method: the coefficients maximized at every point, compiled.

Two algorithms, one name: by default (``steer: true``, at position level) the steered
method (``aej.methods.adaptive_steered``), every point a function of the posture it starts
from; with ``steer: false`` the warm-started search with global passes and lookahead
(``aej.methods.adaptive_search``). What they share is in
``aej.methods.adaptive_common``, their options in ``aej.methods.adaptive_options``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .adaptive_common import AdaptiveCommon
from .adaptive_options import (AdaptiveOptions, constant_rows, global_candidates,  # noqa: F401
                               steering, steers)
from .adaptive_search import SearchAdaptive
from .adaptive_steered import SteeredAdaptive
from .registry import register

if TYPE_CHECKING:
    from ..model import Model
    from .base import SolverSettings


@register("adaptive")
class Adaptive(AdaptiveCommon):
    """``adaptive``: the name, its options and its kernels; ``create`` makes the steered
    method or the search, as the options say (the registry's factory for this name)."""

    @classmethod
    def create(cls, model: Model, settings: SolverSettings,
               options: AdaptiveOptions | None = None) -> AdaptiveCommon:
        """The algorithm the options ask for, made for ``model`` and ``settings``."""
        o = options or settings.options_for(cls)
        return cls.algorithm(settings, o)(model, settings, o)

    @classmethod
    def algorithm(cls, settings: SolverSettings, options: AdaptiveOptions) -> type[AdaptiveCommon]:
        """The class of the algorithm the options ask for."""
        hold = cls.hold_for(settings)
        return SteeredAdaptive if steers(options, hold) else SearchAdaptive

    @classmethod
    def kernel_functions(cls, model: Model, settings: SolverSettings) -> list:
        o = settings.options_for(cls)
        return cls.algorithm(settings, o).kernel_functions(model, settings)
