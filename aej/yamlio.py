"""Loading YAML files that may come from anyone.

PyYAML's safe loader still keeps the last of two duplicate keys, expands
aliases (so a small "billion laughs" document can fill the memory) and accepts
merge keys. This loader composes the node tree itself and refuses all of those,
plus every tag beyond plain scalars, oversized files and deep nesting. It
returns plain Python data together with the line and column of every value, so
that later validation can point at the exact place of a mistake.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field

import yaml

from .errors import SpecError
from .files import read_regular

MAX_BYTES = 1 << 20
MAX_DEPTH = 32
MAX_NODES = 100_000

_SCALAR_TAGS = {
    "tag:yaml.org,2002:str",
    "tag:yaml.org,2002:int",
    "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool",
    "tag:yaml.org,2002:null",
}


@dataclass
class Document:
    """Plain data read from a YAML file, with where each value stands in it."""

    path: str
    data: object
    marks: dict = field(default_factory=dict)

    def where(self, keys: Iterable = ()) -> str:
        """``file:line:column`` of the value at ``keys`` (or its nearest parent)."""
        keys = tuple(keys)
        while keys and keys not in self.marks:
            keys = keys[:-1]
        line, column = self.marks.get(keys, (None, None))
        if line is None:
            return self.path
        return f"{self.path}:{line}:{column}"

    def error(self, keys: Iterable, message: str) -> SpecError:
        """A ``SpecError`` pointing at ``keys``: ``file:line:col: a.b.c: message``."""
        return SpecError(f"{self.where(keys)}: {dotted(keys)}: {message}" if keys
                         else f"{self.where(keys)}: {message}")


_PLAIN_KEY = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def dotted(keys: Iterable) -> str:
    """Render a key path as ``coefficients.f4.range[1]`` (odd keys quoted, on one line)."""
    out = ""
    for key in keys:
        if isinstance(key, int):
            out += f"[{key}]"
        else:
            text = str(key)
            if not _PLAIN_KEY.fullmatch(text):
                text = repr(text[:40])
            out += ("." if out else "") + text
    return out


def _mark(node_or_event):
    mark = node_or_event.start_mark
    return mark.line + 1, mark.column + 1


class _Composer(yaml.SafeLoader):
    """Composes nodes like SafeLoader, refusing anchors, aliases and deep nesting.

    Plain scalars are typed as YAML 1.2's core schema types them, not as PyYAML's
    YAML 1.1 does: numbers are decimal (``1e-10`` is a number; ``1:30``, ``0x10``,
    ``010`` and ``1_000`` are text), booleans are ``true``/``false`` only (``yes``
    and ``on`` are text), null is ``null``, ``~`` or nothing.
    """

    yaml_implicit_resolvers = {}

    def __init__(self, stream, path):
        super().__init__(stream)
        self._path = path
        self._depth = 0
        self._nodes = 0

    def _refuse(self, event, message):
        line, column = _mark(event)
        raise SpecError(f"{self._path}:{line}:{column}: {message}")

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            self._refuse(event, "YAML aliases (*name) are not allowed; write the value out")
        if getattr(event, "anchor", None) is not None:
            self._refuse(event, "YAML anchors (&name) are not allowed; write the value out")
        self._nodes += 1
        if self._nodes > MAX_NODES:
            self._refuse(event, f"document too large (more than {MAX_NODES} values)")
        self._depth += 1
        if self._depth > MAX_DEPTH:
            self._refuse(event, f"document nested deeper than {MAX_DEPTH} levels")
        node = super().compose_node(parent, index)
        self._depth -= 1
        return node


def read_text(path: str | os.PathLike, what: str = "YAML file") -> str:
    """The UTF-8 text of the file at ``path`` (a regular file of at most MAX_BYTES)."""
    raw = read_regular(path, MAX_BYTES, what)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(f"{path}: not UTF-8 text (byte {exc.start})") from None


_Composer.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
    list("tTfF"))
_Composer.add_implicit_resolver(
    "tag:yaml.org,2002:int", re.compile(r"^[-+]?[0-9]+$"), list("-+0123456789"))
_Composer.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
               r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"), list("-+.0123456789"))
_Composer.add_implicit_resolver(
    "tag:yaml.org,2002:null", re.compile(r"^(?:~|null|Null|NULL|)$"), ["~", "n", "N", ""])
# '<<' is still recognised, to be refused by name (see _construct).
_Composer.add_implicit_resolver("tag:yaml.org,2002:merge", re.compile(r"^(?:<<)$"), ["<"])
# Integers are decimal, whatever their leading zeros (YAML 1.1 read 010 as octal 8).
_Composer.add_constructor("tag:yaml.org,2002:int",
                          lambda loader, node: int(loader.construct_scalar(node), 10))


def load_yaml(path: str | os.PathLike, text: str | None = None) -> Document:
    """Read ``path`` (or ``text``, reported as ``path``) into a ``Document``."""
    path = os.fspath(path)
    if text is None:
        text = read_text(path)
    elif len(text.encode("utf-8")) > MAX_BYTES:
        raise SpecError(f"{path}: document larger than {MAX_BYTES} bytes")

    loader = None
    try:
        loader = _Composer(text, path)
        node = loader.get_single_node()
    except SpecError:
        raise
    except yaml.reader.ReaderError as exc:
        raise SpecError(f"{path}: invalid YAML: character {exc.character!r} at position "
                        f"{exc.position} is not allowed") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else path
        raise SpecError(f"{where}: invalid YAML: {exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:
        raise SpecError(f"{path}: invalid YAML: {exc}") from None
    except RecursionError:
        raise SpecError(f"{path}: document nested too deeply") from None
    finally:
        if loader is not None:
            loader.dispose()

    document = Document(path=path, data=None)
    if node is None:
        document.data = None
        return document
    document.data = _construct(node, (), document, loader)
    return document


def _construct(node, keys, document, loader):
    document.marks[keys] = _mark(node)
    where = f"{document.path}:{_mark(node)[0]}:{_mark(node)[1]}"
    if isinstance(node, yaml.MappingNode):
        if node.tag != "tag:yaml.org,2002:map":
            raise SpecError(f"{where}: tag {node.tag} is not allowed")
        out = {}
        for key_node, value_node in node.value:
            kline, kcol = _mark(key_node)
            kwhere = f"{document.path}:{kline}:{kcol}"
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise SpecError(f"{kwhere}: YAML merge keys (<<) are not allowed")
            if not isinstance(key_node, yaml.ScalarNode) or key_node.tag != "tag:yaml.org,2002:str":
                raise SpecError(f"{kwhere}: {dotted(keys) or 'top level'}: keys must be plain "
                                f"names, got {str(key_node.value)[:40]!r}")
            key = key_node.value
            if key in out:
                first = document.marks[keys + (key,)]
                raise SpecError(f"{kwhere}: {dotted(keys + (key,))}: duplicate key "
                                f"(first given on line {first[0]})")
            out[key] = _construct(value_node, keys + (key,), document, loader)
        return out
    if isinstance(node, yaml.SequenceNode):
        if node.tag != "tag:yaml.org,2002:seq":
            raise SpecError(f"{where}: tag {node.tag} is not allowed")
        return [_construct(item, keys + (i,), document, loader) for i, item in enumerate(node.value)]
    if node.tag not in _SCALAR_TAGS:
        raise SpecError(f"{where}: {dotted(keys) or 'value'}: tag {node.tag} is not allowed "
                        f"(only plain strings, numbers, booleans and null)")
    try:
        return loader.construct_object(node, deep=True)
    except (yaml.YAMLError, ValueError, OverflowError) as exc:
        shown = (node.value if len(node.value) <= 40
                 else f"{node.value[:40]}... ({len(node.value)} characters)")
        reason = str(exc).split(";")[0][:120]
        raise SpecError(f"{where}: {dotted(keys)}: bad value {shown!r}: {reason}") from None
