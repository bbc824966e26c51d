"""Options declared once, as dataclass fields, and read from task files by that declaration.

    @dataclass
    class DlsOptions:
        damping: float = option(0.01, "lambda of damped least squares", exclusive_minimum=0.0)

``read_options(cls, field)`` checks a task file's mapping against the fields of
``cls`` (unknown keys refused with the list of allowed ones, each value by its
declared kind and bounds) and returns an instance; ``describe(cls)`` lists the
options with their defaults and documentation, for the docs and ``aej-run options``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .schema import Field


@dataclass(frozen=True)
class Option:
    doc: str
    kind: str                      # number, integer, boolean, choice
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: float | None = None
    choices: tuple | None = None
    nullable: bool = False         # the default None means "not set"
    aliases: tuple = ()            # earlier names, still read


def option(default, doc, *, kind=None, minimum=None, maximum=None, exclusive_minimum=None,
           choices=None, aliases=()):
    """A dataclass field that is also a task-file option (``aliases``: its earlier names,
    read as it; a mapping may give one name of the option, not two)."""
    if kind is None:
        kind = ("boolean" if isinstance(default, bool) else "integer" if isinstance(default, int)
                else "number" if isinstance(default, float) else "choice" if choices else None)
    if kind is None:
        raise TypeError(f"option {doc!r}: give its kind")
    meta = Option(doc, kind, minimum, maximum, exclusive_minimum,
                  tuple(choices) if choices else None, default is None, tuple(aliases))
    return dataclasses.field(default=default, metadata={"option": meta})


def options_of(cls: type) -> list[tuple[str, Option, object]]:
    """(name, Option, default) of every option field of ``cls``, in declaration order."""
    return [(f.name, f.metadata["option"], f.default) for f in dataclasses.fields(cls)
            if "option" in f.metadata]


def option_keys(cls: type) -> tuple[str, ...]:
    """Every key a mapping of ``cls``'s options may hold: their names and earlier names."""
    return tuple(key for name, spec, _ in options_of(cls) for key in (name,) + spec.aliases)


def read_value(item: Field, spec: Option) -> object:
    """One option value from ``item`` (a ``schema.Field``), checked against ``spec``."""
    if spec.kind == "boolean":
        return item.boolean()
    if spec.kind == "integer":
        return item.integer(spec.minimum, spec.maximum)
    if spec.kind == "choice":
        return item.string(spec.choices)
    return item.number(spec.minimum, spec.maximum, spec.exclusive_minimum)


def read_options(cls, field, extra=(), **given):
    """An instance of ``cls`` from the mapping at ``field``; ``extra`` keys are allowed and
    left to the caller; ``given`` values are set where the mapping has no such key."""
    values = dict(given)
    if not field.present:
        return cls(**values)
    field.mapping((), option_keys(cls) + tuple(extra))
    for name, spec, default in options_of(cls):
        keys = [key for key in (name,) + spec.aliases if field[key].present]
        if len(keys) > 1:
            raise field[keys[-1]].error(f"give '{name}' or its earlier name "
                                        f"'{keys[-1]}', not both")
        if keys:
            item = field[keys[0]]
            # null is the default of an option whose default is "decided by aej" (None)
            values[name] = (None if default is None and item.value is None
                            else read_value(item, spec))
    return cls(**values)


def allowed(spec: Option, quote: Callable[[object], str] = str,
            join: str = " | ") -> list[str]:
    """What an option allows, as phrases: its bounds, and its choices (each ``quote``d)."""
    bounds = []
    if spec.minimum is not None:
        bounds.append(f">= {spec.minimum:g}")
    if spec.exclusive_minimum is not None:
        bounds.append(f"> {spec.exclusive_minimum:g}")
    if spec.maximum is not None:
        bounds.append(f"<= {spec.maximum:g}")
    if spec.choices:
        bounds.append(join.join(quote(c) for c in spec.choices))
    return bounds


def describe(cls: type) -> list[str]:
    """Lines ``name (kind, default): doc`` for every option of ``cls``."""
    lines = []
    for name, spec, default in options_of(cls):
        bounds = allowed(spec)
        shown = "unset" if default is None else repr(default)
        lines.append(f"{name} ({spec.kind}{', ' + ', '.join(bounds) if bounds else ''}; "
                     f"default {shown}): {spec.doc}")
    return lines
