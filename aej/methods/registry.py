"""Methods by name: a method is added in one place, by registering its class.

    @register("dls")
    class Dls(Baseline): ...

A class may declare ``Options`` (a dataclass of ``aej.options.option`` fields)
and ``options_key``: a task file's ``solver.<options_key>`` section is then
read by that declaration into ``settings.method_options[options_key]``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from collections.abc import Callable

from ..errors import SpecError

if TYPE_CHECKING:
    from ..model import Model
    from .base import Method, SolverSettings

_METHODS = {}


def register(name: str, listed: bool = True) -> Callable[[type], type]:
    """Class decorator: make the class the method called ``name``.

    Unlisted methods (reference implementations for tests) can be made by
    name but are not offered in task files or on the command line.
    """
    def decorate(cls):
        if name in _METHODS:
            raise ValueError(f"method {name!r} registered twice")
        cls.name = name
        _METHODS[name] = (cls, listed)
        return cls
    return decorate


def method_names() -> tuple[str, ...]:
    """The methods a task file or the command line may name, in registration order."""
    return tuple(name for name, (_, listed) in _METHODS.items() if listed)


def method_class(name: str) -> type[Method]:
    try:
        return _METHODS[name][0]
    except KeyError:
        raise SpecError(f"unknown method '{name}'; methods: {', '.join(method_names())}") from None


def option_sections() -> dict[str, type]:
    """{options_key: Options class} of every registered method that declares options."""
    sections = {}
    for cls, _ in _METHODS.values():
        key = getattr(cls, "options_key", None)
        if key:
            sections.setdefault(key, cls.Options)
    return sections


def make_method(name: str, model: Model, settings: SolverSettings) -> Method:
    """The method ``name`` made for ``model`` and ``settings``: by the class's ``create``
    where it has one (a name that stands for several algorithms), else the class itself."""
    cls = method_class(name)
    return getattr(cls, "create", cls)(model, settings)
