"""Reading back what a run wrote: ``aej.load_result(directory)``.

A run's folder (``aej-run``'s ``OUT/<method>/``, or ``Result.save(directory)``)
holds ``summary.json``, ``trajectory.csv`` and ``trajectory.npz``. The arrays are
read from the binary file (no pickled objects are accepted), or from the CSV
where the binary file is absent.
"""

from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import SpecError
from .files import read_regular

MAX_SUMMARY_BYTES = 64 << 20
MAX_CSV_BYTES = 4 << 30


@dataclass
class SavedResult:
    """A run read back from its folder: its summary and the arrays of its trajectory.

    The array fields have the names and shapes of ``aej.Result``'s: ``targets``
    (points, m) is every target of the path, the others have one row per solved point.
    """

    directory: Path
    summary: dict
    targets: np.ndarray
    joints: np.ndarray
    coefficients: np.ndarray | None
    ci: np.ndarray
    task_ci: np.ndarray
    iterations: np.ndarray
    residuals: np.ndarray
    joint_names: list[str] = field(default_factory=list)
    task_names: list[str] = field(default_factory=list)
    coefficient_names: list[str] = field(default_factory=list)

    @property
    def method(self) -> str:
        return self.summary.get("method", "")

    @property
    def robot(self) -> str:
        """The robot's name (``aej.load_robot`` loads its model)."""
        return self.summary.get("robot", "")

    @property
    def solved(self) -> int:
        return len(self.joints)

    @property
    def gci(self) -> float | None:
        return self.summary.get("gci")

    @property
    def failure(self) -> dict | None:
        return self.summary.get("failure")


def load_result(directory: str | os.PathLike) -> SavedResult:
    """The run written in ``directory`` (``summary.json`` with ``trajectory.npz``, or
    ``trajectory.csv`` where there is no ``.npz``); ``SpecError`` names what is missing."""
    directory = Path(directory)
    raw = read_regular(directory / "summary.json", MAX_SUMMARY_BYTES, "run summary")
    try:
        summary = json.loads(raw)
    except ValueError as exc:
        raise SpecError(f"{directory / 'summary.json'}: not JSON ({exc})") from None
    if not isinstance(summary, dict):
        raise SpecError(f"{directory / 'summary.json'}: not a run summary (a mapping)")
    binary = directory / "trajectory.npz"
    arrays = _from_npz(binary) if binary.exists() else _from_csv(directory / "trajectory.csv",
                                                                 summary)
    coefficients = arrays["coefficients"]
    uses_f = coefficients.shape[0] == arrays["joints"].shape[0] and coefficients.shape[1] > 0
    return SavedResult(
        directory=directory, summary=summary, targets=arrays["targets"],
        joints=arrays["joints"], coefficients=coefficients if uses_f else None,
        ci=arrays["ci"], task_ci=arrays["task_ci"], iterations=arrays["iterations"],
        residuals=arrays["residuals"], joint_names=[str(j) for j in arrays["joint_names"]],
        task_names=[str(t) for t in arrays["task_names"]],
        coefficient_names=[str(c) for c in arrays["coefficient_names"]])


_NPZ_KEYS = ("targets", "joints", "coefficients", "ci", "task_ci", "iterations", "residuals",
             "task_names", "joint_names", "coefficient_names")


def _from_npz(path):
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in _NPZ_KEYS if k not in data.files]
            if missing:
                raise SpecError(f"{path}: not a trajectory: no {', '.join(missing)}")
            return {k: data[k] for k in _NPZ_KEYS}
    except (OSError, ValueError) as exc:
        raise SpecError(f"{path}: cannot read the trajectory ({exc})") from None


def _from_csv(path, summary):
    """The arrays of a ``trajectory.csv`` (the targets of the solved points only)."""
    text = read_regular(path, MAX_CSV_BYTES, "trajectory").decode("utf-8")
    rows = csv.reader(io.StringIO(text))
    header = next(rows, None)
    if not header or header[0] != "index":
        raise SpecError(f"{path}: not a trajectory (no 'index' header)")
    task = [h[len("target_"):] for h in header if h.startswith("target_")]
    tail = ["ci", "task_ci", "iterations", "residual"]
    if header[-4:] != tail:
        raise SpecError(f"{path}: not a trajectory (its last columns are not {tail})")
    middle = header[1 + len(task):-4]
    n = len(summary.get("initial_posture") or {})   # the joints, named in the summary
    if not 0 < n <= len(middle):
        raise SpecError(f"{path}: the summary beside it does not name its joints")
    joints, coefficients = middle[:n], middle[n:]
    values = []
    for line, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise SpecError(f"{path}: line {line}: {len(row)} columns, the header has "
                            f"{len(header)}")
        values.append([float(v) if v else np.nan for v in row])
    table = np.array(values, dtype=float).reshape(len(values), len(header))
    m, n = len(task), len(joints)
    f = table[:, 1 + m + n:1 + m + n + len(coefficients)]
    if len(f) and np.all(np.isnan(f)):
        f = np.zeros((0, len(coefficients)))
    return {"targets": table[:, 1:1 + m], "joints": table[:, 1 + m:1 + m + n],
            "coefficients": f, "ci": table[:, -4], "task_ci": table[:, -3],
            "iterations": table[:, -2].astype(np.int64), "residuals": table[:, -1],
            "task_names": task, "joint_names": joints, "coefficient_names": coefficients}

