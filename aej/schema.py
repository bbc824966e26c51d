"""Typed reading of YAML documents, with messages that point at the mistake.

``Field`` walks a ``Document`` one key at a time; each accessor checks the type
of the value and raises a ``SpecError`` naming file, line, key path, the bad
value and what is allowed. Booleans are never numbers here: ``yes`` in a YAML
1.1 file reads as ``True``, and silently taking it as ``1.0`` would be wrong.
"""

from __future__ import annotations

import keyword
import math
import re
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from .errors import SpecError
from .robot import RESERVED_NAMES
from .yamlio import Document

_IDENTIFIER = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
MAX_NAME_LENGTH = 64

_MISSING = object()


def _show(value):
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**60:
        return f"a whole number of about {int(value.bit_length() * 0.30103) + 1} digits"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class Field:
    """The value at one key path of a document."""

    def __init__(self, document: Document, keys: Iterable = (), value: object = _MISSING):
        self.document = document
        self.keys = tuple(keys)
        self.value = document.data if value is _MISSING and not keys else value

    # -- navigation -------------------------------------------------------
    def error(self, message: str) -> SpecError:
        return self.document.error(self.keys, message)

    @property
    def present(self) -> bool:
        return self.value is not _MISSING

    def mapping(self, required: Sequence[str] = (), optional: Sequence[str] = ()) -> Field:
        """Check this is a mapping with only the allowed keys and all required ones."""
        if not isinstance(self.value, dict):
            raise self.error(f"expected a mapping, got {_show(self.value)}")
        allowed = tuple(required) + tuple(optional)
        for key in self.value:
            if key not in allowed:
                raise self.document.error(self.keys + (key,),
                                          f"unknown key; allowed: {', '.join(allowed)}")
        for key in required:
            if key not in self.value:
                raise self.error(f"missing key '{key}'")
        return self

    def __getitem__(self, key: str) -> Field:
        value = self.value.get(key, _MISSING) if isinstance(self.value, dict) else _MISSING
        return Field(self.document, self.keys + (key,), value)

    def items(self) -> list[tuple[str, Field]]:
        if not isinstance(self.value, dict):
            raise self.error(f"expected a mapping, got {_show(self.value)}")
        return [(key, self[key]) for key in self.value]

    def elements(self, min_length: int = 0, max_length: int | None = None) -> list[Field]:
        if not isinstance(self.value, list):
            raise self.error(f"expected a list, got {_show(self.value)}")
        n = len(self.value)
        if n < min_length or (max_length is not None and n > max_length):
            want = (f"exactly {min_length}" if min_length == max_length
                    else f"at least {min_length}" if max_length is None
                    else f"{min_length} to {max_length}")
            raise self.error(f"expected a list of {want} items, got {n}")
        return [Field(self.document, self.keys + (i,), v) for i, v in enumerate(self.value)]

    # -- scalars ----------------------------------------------------------
    def default(self, value: object) -> Field:
        """This field, or ``value`` in its place when the key is absent."""
        return self if self.present else Field(self.document, self.keys, value)

    def number(self, minimum: float | None = None, maximum: float | None = None,
               exclusive_minimum: float | None = None) -> float:
        value = self.value
        if isinstance(value, (bool, np.bool_)) or not isinstance(
                value, (int, float, np.integer, np.floating)):
            raise self.error(f"expected a number, got {_show(value)}")
        try:
            value = float(value)
        except OverflowError:
            raise self.error(f"number too large ({_show(value)})") from None
        if not math.isfinite(value):
            raise self.error(f"expected a finite number, got {_show(self.value)}")
        if minimum is not None and value < minimum:
            raise self.error(f"must be at least {minimum}, got {_show(self.value)}")
        if exclusive_minimum is not None and value <= exclusive_minimum:
            raise self.error(f"must be greater than {exclusive_minimum}, got {_show(self.value)}")
        if maximum is not None and value > maximum:
            raise self.error(f"must be at most {maximum}, got {_show(self.value)}")
        return value

    def integer(self, minimum: int | None = None, maximum: int | None = None) -> int:
        value = self.value
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise self.error(f"expected a whole number, got {_show(value)}")
        value = int(value)
        if minimum is not None and value < minimum:
            raise self.error(f"must be at least {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise self.error(f"must be at most {maximum}, got {value}")
        return value

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            raise self.error(f"expected true or false, got {_show(self.value)}")
        return self.value

    def string(self, choices: Iterable[str] | None = None, max_length: int = 10_000) -> str:
        value = self.value
        if not isinstance(value, str):
            raise self.error(f"expected a string, got {_show(value)}")
        if len(value) > max_length:
            raise self.error(f"string of {len(value)} characters; at most {max_length} allowed")
        if choices is not None and value not in choices:
            raise self.error(f"got {_show(value)}; allowed: {', '.join(choices)}")
        return value

    def name(self) -> str:
        """An identifier usable as a symbol: letters, digits, '_', not reserved."""
        value = self.value
        if not isinstance(value, str) or not _IDENTIFIER.fullmatch(value) or len(value) > MAX_NAME_LENGTH:
            raise self.error(f"{_show(value)} is not a valid name; names start with a letter and "
                             f"hold letters, digits and '_' (at most {MAX_NAME_LENGTH} characters)")
        check_name(value, self.error)
        return value

    def number_pair(self, increasing: bool = True) -> tuple[float, float]:
        a, b = (item.number() for item in self.elements(2, 2))
        if increasing and not a < b:
            raise self.error(f"expected [low, high] with low < high, got {_show(self.value)}")
        return a, b


def check_name(value: str, error: Callable[[str], Exception]) -> None:
    """Refuse Python keywords and names the expression language reserves."""
    if keyword.iskeyword(value) or keyword.issoftkeyword(value):
        raise error(f"{value!r} is a Python keyword and cannot be a name")
    if value in RESERVED_NAMES:
        raise error(f"{value!r} is reserved (function or constant name); choose another name")
