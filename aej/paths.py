"""Task paths: the sequence of targets P_k the end-effector must pass through.

A path kind is added in one place, by registering its reader:

    @path_kind("circle")
    def read_circle(field, task, base_dir) -> TaskPath

- ``raster``: zig-zag rows over a rectangle (test 1): two task coordinates take
  ``[start, end]``; the first varies along a row, the second from row to row,
  both by ``linspace`` with the ends included; odd rows run start -> end, even
  rows back. Other task coordinates take one number.
- ``circle``: ``center``, ``radius``, ``laps``, ``points``; angles
  ``linspace(0, 2 pi laps, points)`` counter-clockwise from angle 0, in the
  plane of the first two task coordinates (or the two named in ``plane``).
- ``points``: an inline list ``points: [[...], ...]`` or a CSV ``file`` (with a
  header naming the task coordinates, or m numeric columns); ``period: P`` declares
  that the targets repeat every P points (checked).

A path knows its period, the number of points after which its targets repeat
exactly (the cyclicity of a run is measured between those), and for closed
paths the length of one lap in points (a fraction where a lap is not a whole
number of points) and the phase of each point within its lap.
"""

from __future__ import annotations

import array
import csv
import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from .errors import SpecError
from .files import read_regular
from .schema import Field

MAX_POINTS = 10_000_000

_KINDS = {}


@dataclass
class TaskPath:
    """The targets of a path (N, m), and what its definition says about them.

    ``period``: the targets repeat exactly every ``period`` points (target i equals
    target i + period), or None with ``period_reason``. ``lap``: points per lap of a
    closed path (for a circle, (points - 1) / laps, not always whole), None for an
    open one; ``phase(i)`` is point i's place in its lap, in [0, 1).
    """

    targets: np.ndarray
    kind: str
    period: int | None = None
    period_reason: str | None = "the path is not a closed one"
    lap: float | None = None

    def phase(self, index: int | np.ndarray) -> np.ndarray:
        """Fraction of a lap at point ``index`` (an int or an array)."""
        if self.lap is None:
            raise ValueError("an open path has no phase")
        return np.mod(np.asarray(index, dtype=float) / self.lap, 1.0)


def path_kind(name: str) -> Callable[[Callable], Callable]:
    """Decorator: register ``reader(field, task, base_dir) -> TaskPath`` as path kind ``name``."""
    def decorate(reader):
        _KINDS[name] = reader
        return reader
    return decorate


def read_path(field: Field, task: Sequence[str], base_dir: Path) -> TaskPath:
    """The path of a task file's ``path`` section, for task coordinates ``task``."""
    if not isinstance(field.value, dict):
        raise field.error("expected a mapping with a 'kind' and its keys")
    if "kind" not in field.value:
        raise field.error(f"missing key 'kind'; kinds: {', '.join(_KINDS)}")
    kind = field["kind"].string(tuple(_KINDS))
    return _KINDS[kind](field, list(task), base_dir)


def raster(along: tuple, across: tuple, rows: int, per_row: int, constants: dict,
           task: list[str]) -> np.ndarray:
    """Targets (rows * per_row, m) of a zig-zag raster; see module docstring."""
    xs = np.linspace(along[1][0], along[1][1], per_row)
    ys = np.linspace(across[1][0], across[1][1], rows)
    out = np.zeros((rows * per_row, len(task)))
    for name, value in constants.items():
        out[:, task.index(name)] = value
    a, b = task.index(along[0]), task.index(across[0])
    for i, y in enumerate(ys):
        row = slice(i * per_row, (i + 1) * per_row)
        out[row, a] = xs if i % 2 == 0 else xs[::-1]
        out[row, b] = y
    return out


def circle(center: Sequence[float], radius: float, laps: float, points: int,
           plane: tuple[int, int]) -> np.ndarray:
    """Targets (points, m) on a circle; ``plane`` holds the two coordinate indices."""
    angles = np.linspace(0.0, 2.0 * math.pi * laps, points)
    out = np.tile(np.asarray(center, dtype=float), (points, 1))
    out[:, plane[0]] += radius * np.cos(angles)
    out[:, plane[1]] += radius * np.sin(angles)
    return out


@path_kind("raster")
def read_raster(field: Field, task: list[str], base_dir: Path) -> TaskPath:
    along, across, constants = None, None, {}
    allowed = set(task)
    # A two-coordinate task may use the keys x and y whatever its coordinates are called.
    alias = {}
    if len(task) == 2 and "x" not in task and "y" not in task:
        alias = {"x": task[0], "y": task[1]}
        allowed |= set(alias)
    for key, item in field.items():
        if key in ("kind", "rows", "points_per_row"):
            continue
        if key not in allowed:
            raise item.error(f"unknown key; a raster takes rows, points_per_row and the task "
                             f"coordinates {', '.join(task)}")
        name = alias.get(key, key)
        if isinstance(item.value, list):
            pair = (name, tuple(v.number() for v in item.elements(2, 2)))
            if along is None:
                along = pair
            elif across is None:
                across = pair
            else:
                raise item.error("a raster varies exactly two task coordinates; give the "
                                 "others one number")
        else:
            constants[name] = item.number()
    if across is None:
        raise field.error("a raster needs two task coordinates given as [start, end] "
                          "(the first varies along a row)")
    missing = [t for t in task if t not in constants and t not in (along[0], across[0])]
    if missing:
        raise field.error(f"raster: give a value for task coordinate(s) {', '.join(missing)}")
    rows = field["rows"].integer(1, MAX_POINTS)
    per_row = field["points_per_row"].integer(1, MAX_POINTS)
    if rows * per_row > MAX_POINTS:
        raise field.error(f"raster of {rows * per_row} points; at most {MAX_POINTS}")
    with np.errstate(all="ignore"):
        targets = raster(along, across, rows, per_row, constants, list(task))
    if not np.all(np.isfinite(targets)):
        raise field.error("the raster's targets overflow to infinity")
    return TaskPath(targets, "raster")


@path_kind("circle")
def read_circle(field: Field, task: list[str], base_dir: Path) -> TaskPath:
    m = len(task)
    field.mapping(("kind", "center", "radius", "laps", "points"), ("plane",))
    center = [item.number() for item in field["center"].elements(m, m)]
    radius = field["radius"].number(exclusive_minimum=0.0)
    laps = field["laps"].number(exclusive_minimum=0.0)
    points = field["points"].integer(2, MAX_POINTS)
    plane = (0, 1)
    if field["plane"].present:
        names = [item.string(task) for item in field["plane"].elements(2, 2)]
        if names[0] == names[1]:
            raise field["plane"].error("name two different task coordinates")
        plane = (task.index(names[0]), task.index(names[1]))
    elif m < 2:
        raise field.error("a circle needs at least two task coordinates")
    period, reason = circle_period(laps, points)
    with np.errstate(all="ignore"):
        targets = circle(center, radius, laps, points, plane)
    if not np.all(np.isfinite(targets)):
        raise field.error("the circle's targets overflow to infinity; give a smaller radius "
                          "or center")
    return TaskPath(targets, "circle", period, reason, lap=(points - 1) / laps)


def circle_period(laps: float, points: int) -> tuple[int | None, str | None]:
    """(P, None): the least P with P * laps / (points - 1) a whole number of laps, when
    P < points; else (None, why). ``laps`` is read as the decimal it is written as."""
    steps = points - 1
    ratio = Fraction(repr(float(laps))) / steps       # laps per point, exactly
    period = ratio.denominator // math.gcd(ratio.numerator, ratio.denominator)
    if period <= steps:
        return period, None
    return None, (f"the circle's targets repeat only every {period} points, beyond its "
                  f"{points}" if period < 10**12 else "the circle's targets never repeat exactly")


@path_kind("points")
def read_points(field: Field, task: list[str], base_dir: Path) -> TaskPath:
    m = len(task)
    field.mapping(("kind",), ("points", "file", "period"))
    if field["points"].present == field["file"].present:
        raise field.error("give either 'points' (an inline list) or 'file' (a CSV file)")
    if field["points"].present:
        rows = [[v.number() for v in row.elements(m, m)]
                for row in field["points"].elements(1, MAX_POINTS)]
        targets = np.array(rows, dtype=float)
    else:
        targets = _read_csv(field["file"], task, base_dir)
    if not field["period"].present:
        return TaskPath(targets, "points", period_reason="the points path declares no period "
                                                         "(path.period)")
    period = field["period"].integer(1, MAX_POINTS)
    if period >= len(targets):
        raise field["period"].error(f"a period of {period} points needs more than {period} "
                                    f"points; the path has {len(targets)}")
    scale = 1.0 + float(np.max(np.abs(targets)))
    differ = np.flatnonzero(np.max(np.abs(targets[period:] - targets[:-period]), axis=1)
                            > 1e-12 * scale)
    if differ.size:
        i = int(differ[0])
        raise field["period"].error(f"targets {i} and {i + period} differ, so the path does not "
                                    f"repeat every {period} points")
    return TaskPath(targets, "points", period, None, lap=float(period))


MAX_CSV_BYTES = 256 << 20


def _read_csv(item, task, base_dir):
    """Targets from a CSV file. Its content is never quoted in a message: the file named
    may be any file, and its lines anybody's."""
    name = item.string()
    path = Path(name) if Path(name).is_absolute() else Path(base_dir) / name
    try:
        raw = read_regular(path, MAX_CSV_BYTES, "points file")
    except SpecError as exc:
        raise item.error(str(exc)) from None
    try:
        text = raw.decode("utf-8-sig")     # a spreadsheet's byte-order mark is no content
    except UnicodeDecodeError:
        raise item.error(f"{path}: not a readable CSV file of UTF-8 text") from None
    del raw
    # Read row by row, counted as read: a file of too many points is refused at the limit,
    # not after all of it is parsed.
    reader = csv.reader(io.StringIO(text))
    values, count, columns, header_done = array.array("d"), 0, None, False
    try:
        for row in reader:
            if not row or not any(c.strip() for c in row):
                continue
            line = reader.line_num
            if not header_done:
                header_done = True
                header = [c.strip() for c in row]
                if set(header) == set(task) and len(header) == len(task):
                    columns = [header.index(t) for t in task]
                    continue
                if any(_not_number(c) for c in header):
                    raise item.error(f"{path}:1: the first line is neither a header naming "
                                     f"the task coordinates {', '.join(task)} nor "
                                     f"{len(task)} numbers")
                columns = list(range(len(task)))
            count += 1
            if count > MAX_POINTS:
                raise item.error(f"{path}: more than {MAX_POINTS} points")
            if len(row) != len(task):
                raise item.error(f"{path}:{line}: expected {len(task)} columns, got {len(row)}")
            for c in columns:
                try:
                    value = float(row[c])
                except ValueError:
                    raise item.error(f"{path}:{line}: column {c + 1} is not a number") from None
                if not math.isfinite(value):
                    raise item.error(f"{path}:{line}: column {c + 1} is not a finite number")
                values.append(value)
    except csv.Error:
        raise item.error(f"{path}: not a readable CSV file of UTF-8 text") from None
    if count == 0:
        raise item.error(f"{path}: no points")
    return np.frombuffer(values, dtype=float).reshape(count, len(task)).copy()


def _not_number(text):
    try:
        float(text)
        return False
    except ValueError:
        return True
